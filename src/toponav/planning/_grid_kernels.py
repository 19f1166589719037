"""Numba kernels for A* on an 8-connected cost grid.

The grid is flat and padded: a border of ``inf`` cells around the
``(rows, cols)`` grid removes every bounds check from the inner loop. A move
from cell ``a`` to its neighbour ``b`` costs ``step * (cost[a] + cost[b]) / 2``
with ``step`` 1 (edge) or sqrt(2) (diagonal), in cells. The heuristic is the
octile distance times the smallest cell cost, which is consistent, so the
first time the goal is popped its path is optimal. Among equal ``f`` the
deeper node (larger ``g``) is expanded first, which keeps the search narrow
on open ground.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SQRT2 = np.sqrt(2.0)


@njit(cache=True, inline="always")
def _less(fa, ga, fb, gb):
    return fa < fb or (fa == fb and ga > gb)


@njit(cache=True)
def trace(pred, goal, pcols):
    """Cells ``(K, 2)`` ``(row, col)`` of the unpadded grid from the start to ``goal``."""
    k = 0
    v = goal
    while v >= 0:
        k += 1
        v = pred[v]
    out = np.empty((k, 2), dtype=np.int64)
    v = goal
    for i in range(k - 1, -1, -1):
        r = v // pcols
        out[i, 0] = r - 1
        out[i, 1] = v - r * pcols - 1
        v = pred[v]
    return out


@njit(cache=True)
def astar_padded(cost, pcols, start, goal, hmin, corner_cutting):
    """A* from flat padded cell ``start`` to ``goal``.

    Parameters
    ----------
    cost
        ``((rows + 2) * (cols + 2),)`` float64 cell costs, ``inf`` = lethal;
        the border is ``inf``.
    pcols
        Padded row length ``cols + 2``.
    hmin
        Smallest finite cell cost (heuristic scale).
    corner_cutting
        Allow a diagonal move past a lethal edge neighbour.

    Returns
    -------
    cells, expanded
        ``(K, 2)`` ``(row, col)`` cells of the unpadded grid from start to
        goal (``K = 0`` when the goal cannot be reached), and the number of
        expanded cells.
    """
    n = cost.shape[0]
    g = np.full(n, np.inf)
    pred = np.empty(n, dtype=np.int32)
    closed = np.zeros(n, dtype=np.bool_)
    cap = max(1024, n // 8)
    hf = np.empty(cap)
    hg = np.empty(cap)
    hv = np.empty(cap, dtype=np.int32)
    gr = goal // pcols
    gc = goal - gr * pcols
    k_diag = SQRT2 - 1.0
    d_r = np.array([0, 0, 1, -1, 1, 1, -1, -1])
    d_c = np.array([1, -1, 0, 0, 1, -1, 1, -1])
    offs = d_r * pcols + d_c

    g[start] = 0.0
    pred[start] = -1
    sr = start // pcols
    sc = start - sr * pcols
    dx = abs(sr - gr)
    dy = abs(sc - gc)
    h0 = hmin * (max(dx, dy) + k_diag * min(dx, dy))
    hf[0] = h0
    hg[0] = 0.0
    hv[0] = start
    size = 1
    expanded = 0
    while size > 0:
        u = hv[0]
        # pop
        size -= 1
        lf = hf[size]
        lg = hg[size]
        lv = hv[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and _less(hf[c + 1], hg[c + 1], hf[c], hg[c]):
                c += 1
            if not _less(hf[c], hg[c], lf, lg):
                break
            hf[i] = hf[c]
            hg[i] = hg[c]
            hv[i] = hv[c]
            i = c
        hf[i] = lf
        hg[i] = lg
        hv[i] = lv

        if closed[u]:
            continue
        closed[u] = True
        expanded += 1
        if u == goal:
            return trace(pred, goal, pcols), expanded
        gu = g[u]
        cu = cost[u]
        ur = u // pcols
        uc = u - ur * pcols
        for k in range(8):
            v = u + offs[k]
            cv = cost[v]
            if cv == np.inf or closed[v]:
                continue
            if k < 4:
                nd = gu + 0.5 * (cu + cv)
            else:
                if not corner_cutting and (cost[u + d_r[k] * pcols] == np.inf or cost[u + d_c[k]] == np.inf):
                    continue
                nd = gu + (0.5 * SQRT2) * (cu + cv)
            if nd >= g[v]:
                continue
            g[v] = nd
            pred[v] = u
            dx = abs(ur + d_r[k] - gr)
            dy = abs(uc + d_c[k] - gc)
            if dx > dy:
                f = nd + hmin * (dx + k_diag * dy)
            else:
                f = nd + hmin * (dy + k_diag * dx)
            if size == cap:
                cap *= 2
                hf2 = np.empty(cap)
                hg2 = np.empty(cap)
                hv2 = np.empty(cap, dtype=np.int32)
                hf2[:size] = hf[:size]
                hg2[:size] = hg[:size]
                hv2[:size] = hv[:size]
                hf, hg, hv = hf2, hg2, hv2
            # push
            j = size
            while j > 0:
                p = (j - 1) >> 1
                if not _less(f, nd, hf[p], hg[p]):
                    break
                hf[j] = hf[p]
                hg[j] = hg[p]
                hv[j] = hv[p]
                j = p
            hf[j] = f
            hg[j] = nd
            hv[j] = v
            size += 1
    return np.empty((0, 2), dtype=np.int64), expanded
