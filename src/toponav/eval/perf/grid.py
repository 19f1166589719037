"""Grid A* against pyastar2d on a 1000 x 1000 grid with 10 % random obstacles, 8-connected.

Both search the same grid (free cells cost 1, obstacles are impassable,
diagonal moves past an obstacle's corner allowed) between opposite corners,
both diagonals. The move costs differ, as each library defines them:
toponav charges a move its length (1 or sqrt(2) cells), pyastar2d charges
the weight of the cell entered (1 for a diagonal too), so each finds the
optimum of its own cost model on the same graph of 10^6 nodes and about
7 x 10^6 edges. Correctness is part of the goal: each side's path cost must
equal a Dijkstra reference under its own cost model
(``scipy.sparse.csgraph.dijkstra`` on that graph, not timed).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from toponav.eval.perf._harness import (
    PEER_MISSING,
    Profile,
    Result,
    compare,
    median_time,
    optional_import,
    peer_failed,
    threads,
)
from toponav.eval.perf.maps import random_obstacle_grid
from toponav.planning.grid_search import astar_grid, path_cost

MOVES = ((0, 1), (1, 0), (1, 1), (1, -1))


def reference_costs(blocked: np.ndarray, queries, diagonal: float) -> list[float]:
    """Dijkstra's cheapest cost between each query's cells on the 8-connected free cells.

    A straight move costs 1, a diagonal ``diagonal`` (corner cutting allowed).
    """
    rows, cols = blocked.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, wts = [], [], []
    for dr, dc in MOVES:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = idx[r0:r1, c0:c1]
        b = idx[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        ok = ~blocked[r0:r1, c0:c1] & ~blocked[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        src.append(a[ok])
        dst.append(b[ok])
        wts.append(np.full(int(ok.sum()), 1.0 if dr == 0 or dc == 0 else diagonal))
    s, d, w = np.concatenate(src), np.concatenate(dst), np.concatenate(wts)
    g = coo_matrix((w, (s, d)), shape=(rows * cols, rows * cols)).tocsr()
    starts = [int(idx[q[0]]) for q in queries]
    dist = dijkstra(g, directed=False, indices=starts)
    return [float(dist[i, int(idx[q[1]])]) for i, q in enumerate(queries)]


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    n = profile.grid_size
    blocked = random_obstacle_grid(n, 0.1, seed=3)
    blocked[0, n - 1] = blocked[n - 1, 0] = False
    cost = np.where(blocked, np.inf, 1.0)
    queries = (((0, 0), (n - 1, n - 1)), ((0, n - 1), (n - 1, 0)))
    peer = optional_import("pyastar2d")
    progress("grid: toponav astar_grid")
    with threads(1):
        t_ours = []
        c_ours = []
        for s, g in queries:
            t_ours.append(median_time(lambda s=s, g=g: astar_grid(cost, s, g), profile.repeats))
            c_ours.append(path_cost(cost, astar_grid(cost, s, g)))
    progress("grid: Dijkstra references")
    ref_ours = reference_costs(blocked, queries, float(np.sqrt(2.0)))
    ok_ours = all(abs(a - b) <= 1e-9 * b for a, b in zip(c_ours, ref_ours))
    t_peer = None
    note = (
        f"toponav cost (length) {' / '.join(f'{v:.2f}' for v in c_ours)},"
        f" Dijkstra {' / '.join(f'{v:.2f}' for v in ref_ours)}"
    )
    ok_peer = False
    if peer is None:
        note = f"{PEER_MISSING}; {note}"
    else:
        progress("grid: pyastar2d")
        w = np.where(blocked, np.inf, 1.0).astype(np.float32)
        try:
            t_p = []
            c_peer = []
            for s, g in queries:
                t_p.append(median_time(lambda s=s, g=g: peer.astar_path(w, s, g, allow_diagonal=True), profile.repeats))
                c_peer.append(float(len(peer.astar_path(w, s, g, allow_diagonal=True)) - 1))
            t_peer = float(np.median(t_p))
            ref_peer = reference_costs(blocked, queries, 1.0)
            ok_peer = all(abs(a - b) <= 1e-9 * b for a, b in zip(c_peer, ref_peer))
            note += (
                f"; pyastar2d cost (moves) {' / '.join(f'{v:.0f}' for v in c_peer)},"
                f" Dijkstra {' / '.join(f'{v:.0f}' for v in ref_peer)}"
            )
        except Exception as exc:
            note = peer_failed(exc)
    ours = float(np.median(t_ours))
    return [
        compare(
            f"grid A* {n}x{n}, 10 % obstacles, 8-connected, corner to corner",
            "ms",
            ours * 1e3,
            "pyastar2d",
            None if t_peer is None else t_peer * 1e3,
            higher_is_better=False,
            min_speedup=1.0,
            goal="<= 1x its time, both costs = Dijkstra's",
            note=note,
            also=ok_ours and ok_peer,
        )
    ]
