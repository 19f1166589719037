"""Grid A* against pyastar2d on a 1000 x 1000 grid with 10 % random obstacles, 8-connected.

Both search the same grid (free cells cost 1, obstacles are impassable)
between opposite corners, both diagonals. pyastar2d charges a cell's weight
for every move into it (diagonal moves included); toponav charges the move's
length, so its paths are the euclidean-shortest 8-connected ones. The goal
asks for an equally short path: toponav's length [cells] must not exceed
pyastar2d's.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, compare, median_time, optional_import, peer_failed, threads
from toponav.eval.perf.maps import random_obstacle_grid
from toponav.planning.grid_search import astar_grid


def _length(cells: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(np.asarray(cells, dtype=np.float64), axis=0).T)))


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
        l_ours = []
        for s, g in queries:
            t_ours.append(median_time(lambda s=s, g=g: astar_grid(cost, s, g), profile.repeats))
            l_ours.append(_length(astar_grid(cost, s, g)))
    t_peer = None
    note = ""
    l_peer: list[float] = []
    if peer is not None:
        progress("grid: pyastar2d")
        w = np.where(blocked, np.inf, 1.0).astype(np.float32)
        try:
            t_p = []
            for s, g in queries:
                t_p.append(median_time(lambda s=s, g=g: peer.astar_path(w, s, g, allow_diagonal=True), profile.repeats))
                l_peer.append(_length(peer.astar_path(w, s, g, allow_diagonal=True)))
            t_peer = float(np.median(t_p))
        except Exception as exc:
            note = peer_failed(exc)
    ours = float(np.median(t_ours))
    shorter = True
    if l_peer:
        shorter = all(a <= b * (1.0 + 1e-9) for a, b in zip(l_ours, l_peer))
        note = (
            "path length [cells] toponav "
            + " / ".join(f"{v:.1f}" for v in l_ours)
            + ", pyastar2d "
            + " / ".join(f"{v:.1f}" for v in l_peer)
        )
    return [
        compare(
            f"grid A* {n}x{n}, 10 % obstacles, 8-connected, corner to corner",
            "ms",
            ours * 1e3,
            "pyastar2d",
            None if t_peer is None else t_peer * 1e3,
            higher_is_better=False,
            min_speedup=1.0,
            goal="<= 1x its time, path no longer",
            note=note,
            also=shorter,
        )
    ]
