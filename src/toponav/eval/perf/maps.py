"""Synthetic inputs of the performance suite: office and corridor grids, road graphs.

Everything is generated from a seed, so every run (and every peer) sees the
same inputs. Grids are 0.05 m per cell, like the bundled worlds.
"""

from __future__ import annotations

import numpy as np

from toponav.maps.grid import FREE, OCCUPIED, GridGeometry, OccupancyGrid

RESOLUTION = 0.05
"""Cell side [m] of the benchmark grids."""

WALL = 3
"""Wall thickness [cells]."""


def _grid(data: np.ndarray) -> OccupancyGrid:
    return OccupancyGrid(data, GridGeometry(RESOLUTION, (0.0, 0.0, 0.0), data.shape))


def _split_rooms(rng: np.random.Generator, r0: int, c0: int, r1: int, c1: int, out: list, min_side: int) -> None:
    h, w = r1 - r0, c1 - c0
    if max(h, w) < 2 * min_side or (max(h, w) < 5 * min_side and rng.random() < 0.25):
        out.append((r0, c0, r1, c1))
        return
    if h >= w:
        cut = int(rng.integers(r0 + min_side, r1 - min_side + 1))
        _split_rooms(rng, r0, c0, cut, c1, out, min_side)
        _split_rooms(rng, cut, c0, r1, c1, out, min_side)
    else:
        cut = int(rng.integers(c0 + min_side, c1 - min_side + 1))
        _split_rooms(rng, r0, c0, r1, cut, out, min_side)
        _split_rooms(rng, r0, cut, r1, c1, out, min_side)


def office_grid(size: int = 2000, seed: int = 0) -> OccupancyGrid:
    """A cluttered office ``size x size`` cells: rooms with doors, desks, shelves and small clutter.

    Rooms come from a random binary split of the floor (sides 80 to ~400
    cells, 4 to 20 m); every wall has a door of 18 cells (0.9 m) and long
    walls a second one. Each room gets desks and shelves along its walls and
    a scatter of 2 x 2 to 4 x 4 cell objects (chair legs, bins, boxes) away
    from its doors.
    """
    rng = np.random.default_rng(seed)
    n = int(size)
    occ = np.zeros((n, n), dtype=bool)
    rooms: list[tuple[int, int, int, int]] = []
    _split_rooms(rng, 0, 0, n, n, rooms, max(8, min(80, n // 6)))
    door = max(4, min(18, n // 20))
    for r0, c0, r1, c1 in rooms:
        # Walls on the low sides of each room (the outer border is added below).
        occ[r0 : r0 + WALL, c0:c1] = True
        occ[r0:r1, c0 : c0 + WALL] = True
    for r0, c0, r1, c1 in rooms:
        for horizontal in (True, False):
            lo, hi = (c0, c1) if horizontal else (r0, r1)
            span = hi - lo
            for _ in range(1 if span < 250 else 2):
                if span <= door + 2 * WALL + 2:
                    continue
                p = int(rng.integers(lo + WALL + 1, hi - door))
                if horizontal:
                    occ[r0 : r0 + WALL, p : p + door] = False
                else:
                    occ[p : p + door, c0 : c0 + WALL] = False
        h, w = r1 - r0, c1 - c0
        inner = (r0 + WALL + 10, c0 + WALL + 10, r1 - 10, c1 - 10)
        if inner[2] - inner[0] < 20 or inner[3] - inner[1] < 20:
            continue
        # Desks and shelves (0.6-0.8 m deep, 1.2-2.4 m long) against the walls.
        for _ in range(int(rng.integers(1, 4 + (h * w) // 20000))):
            deep, long = int(rng.integers(12, 17)), int(rng.integers(24, 49))
            if rng.random() < 0.5:
                dh, dw = deep, min(long, inner[3] - inner[1])
            else:
                dh, dw = min(long, inner[2] - inner[0]), deep
            rr = int(rng.integers(inner[0], max(inner[0] + 1, inner[2] - dh)))
            cc = int(rng.integers(inner[1], max(inner[1] + 1, inner[3] - dw)))
            occ[rr : rr + dh, cc : cc + dw] = True
        # Small clutter.
        k = int(rng.integers(3, 6 + (h * w) // 4000))
        sr = rng.integers(inner[0], inner[2], size=k)
        sc = rng.integers(inner[1], inner[3], size=k)
        ss = rng.integers(2, 5, size=k)
        for a, b, s in zip(sr, sc, ss):
            occ[a : a + s, b : b + s] = True
    occ[:WALL, :] = occ[-WALL:, :] = True
    occ[:, :WALL] = occ[:, -WALL:] = True
    data = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    return _grid(data)


def corridor_grid(size: int = 1200, seed: int = 0) -> OccupancyGrid:
    """Long corridors ``size x size`` cells: a lattice of 1.5-2.5 m wide hallways in solid rock.

    Hallways run the full width or height of the map, about every 8-15 m,
    with a few alcoves and pillars, so that many rays run the full 400 cells.
    """
    rng = np.random.default_rng(seed)
    n = int(size)
    occ = np.ones((n, n), dtype=bool)
    gap = max(20, n // 8)
    for horizontal in (True, False):
        p = int(rng.integers(WALL + 5, WALL + 5 + gap // 2))
        while p < n - WALL - 10:
            width = int(rng.integers(30, 51)) if n >= 400 else max(4, n // 40)
            q = min(p + width, n - WALL)
            if horizontal:
                occ[p:q, WALL:-WALL] = False
            else:
                occ[WALL:-WALL, p:q] = False
            p = q + int(rng.integers(gap, 2 * gap))
    # Pillars and alcoves.
    free_r, free_c = np.nonzero(~occ)
    k = max(1, n // 10)
    pick = rng.integers(0, len(free_r), size=k)
    for i in pick:
        s = int(rng.integers(3, 9))
        occ[free_r[i] : free_r[i] + s, free_c[i] : free_c[i] + s] = True
    data = np.where(occ, OCCUPIED, FREE).astype(np.int8)
    return _grid(data)


def random_obstacle_grid(size: int = 1000, density: float = 0.1, seed: int = 0) -> np.ndarray:
    """``(size, size)`` bool mask with a share ``density`` of single blocked cells; corners kept free."""
    rng = np.random.default_rng(seed)
    m = rng.random((size, size)) < density
    m[0, 0] = m[-1, -1] = False
    return m


def road_graph(n_nodes: int, seed: int = 0) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A grid-like road network of about ``n_nodes`` nodes.

    A square lattice of side ``round(sqrt(n_nodes))`` with 10 m blocks, node
    positions jittered by up to 2 m, 5 % of the streets removed and one
    diagonal shortcut per 20 blocks; each edge weighs its length times a
    factor in ``[1, 1.3]`` (slower streets).

    Returns
    -------
    n, sources, targets, weights, xy
        Node count, ``(E,)`` int64 endpoints, ``(E,)`` float64 weights [m],
        ``(n, 2)`` positions [m]. Undirected.
    """
    rng = np.random.default_rng(seed)
    side = int(round(np.sqrt(n_nodes)))
    n = side * side
    idx = np.arange(n, dtype=np.int64).reshape(side, side)
    gy, gx = np.divmod(np.arange(n), side)
    xy = np.column_stack([gx * 10.0, gy * 10.0]) + rng.uniform(-2.0, 2.0, size=(n, 2))
    s = [idx[:, :-1].ravel(), idx[:-1, :].ravel()]
    t = [idx[:, 1:].ravel(), idx[1:, :].ravel()]
    k = max(1, (side - 1) ** 2 // 20)
    r = rng.integers(0, side - 1, size=k)
    c = rng.integers(0, side - 1, size=k)
    s.append(idx[r, c])
    t.append(idx[r + 1, c + 1])
    # Each street once (a shortcut may be drawn twice): every library sees the same simple graph.
    src, dst = np.unique(np.column_stack([np.concatenate(s), np.concatenate(t)]), axis=0).T
    keep = rng.random(src.size) >= 0.05
    src, dst = src[keep], dst[keep]
    length = np.hypot(*(xy[src] - xy[dst]).T)
    w = length * rng.uniform(1.0, 1.3, size=src.size)
    return n, src, dst, w, xy


def largest_component(n: int, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Node indices of the largest connected component of an undirected edge list."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    a = coo_matrix((np.ones(sources.size), (sources, targets)), shape=(n, n))
    _, labels = connected_components(a, directed=False)
    big = np.argmax(np.bincount(labels))
    return np.flatnonzero(labels == big)
