"""Numba kernels of the global branch-and-bound scan matcher (pure functions on arrays).

Conventions (see :mod:`toponav.localization.global_match`): the search runs on a
lattice of ``cells`` of the search grid, in the grid's own frame. A robot at cell
``(cx, cy)`` (centre) with heading index ``a`` puts point ``j`` into cell
``(cx + ox[a, j], cy + oy[a, j])``. ``levels[h]`` holds, at ``[y + pad, x + pad]``,
the maximum of the score table over the block of cells ``[y, y + 2^h) x
[x, x + 2^h)`` (``pad = 2^H - 1``, ``H = levels.shape[0] - 1``), so that the sum
over the points of ``levels[h]`` bounds the score of every pose whose cell lies in
that block: the bound of branch and bound. ``free[h]`` is the same maximum of the
mask of cells a robot may stand on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def angle_offsets(px, py, angles, inv_res):
    """``(A, M)`` int32 cell offsets ``ox, oy`` of points ``(px, py)`` [m] for every heading of ``angles`` [rad]."""
    a_n = angles.shape[0]
    m = px.shape[0]
    ox = np.empty((a_n, m), dtype=np.int32)
    oy = np.empty((a_n, m), dtype=np.int32)
    for a in range(a_n):
        c = math.cos(angles[a]) * inv_res
        s = math.sin(angles[a]) * inv_res
        for j in range(m):
            ox[a, j] = int(math.floor(0.5 + c * px[j] - s * py[j]))
            oy[a, j] = int(math.floor(0.5 + s * px[j] + c * py[j]))
    return ox, oy


@njit(cache=True)
def _bound(level, ox_a, oy_a, cx, cy, pad):
    rows_p = level.shape[0]
    cols_p = level.shape[1]
    acc = 0.0
    for j in range(ox_a.shape[0]):
        u = cx + ox_a[j] + pad
        v = cy + oy_a[j] + pad
        if u >= 0 and u < cols_p and v >= 0 and v < rows_p:
            acc += level[v, u]
    return acc


@njit(cache=True)
def _excluded(a, cx, cy, excl, ex_r2, ex_da, n_angles):
    for k in range(excl.shape[0]):
        dx = cx - excl[k, 1]
        dy = cy - excl[k, 2]
        if dx * dx + dy * dy > ex_r2:
            continue
        da = abs(a - excl[k, 0]) % n_angles
        if min(da, n_angles - da) <= ex_da:
            return True
    return False


@njit(cache=True)
def _block_excluded(a, cx, cy, size, excl, ex_r2, ex_da, n_angles):
    """Whether every cell of the block ``[cx, cx + size) x [cy, cy + size)`` at heading ``a`` is excluded."""
    for k in range(excl.shape[0]):
        da = abs(a - excl[k, 0]) % n_angles
        if min(da, n_angles - da) > ex_da:
            continue
        fx = max(abs(cx - excl[k, 1]), abs(cx + size - 1 - excl[k, 1]))
        fy = max(abs(cy - excl[k, 2]), abs(cy + size - 1 - excl[k, 2]))
        if fx * fx + fy * fy <= ex_r2:
            return True
    return False


@njit(cache=True)
def bnb_search(levels, free, ox, oy, rows, cols, min_score, excl, ex_r2, ex_da, top):
    """Best lattice pose ``(a, cx, cy)`` and its score, or ``a = -1`` when none beats ``min_score``.

    Parameters
    ----------
    levels, free
        ``(H + 1, rows + pad, cols + pad)`` float32 score bounds and uint8 standing masks.
    ox, oy
        ``(A, M)`` int32 point offsets per heading (:func:`angle_offsets`).
    rows, cols
        Lattice shape.
    min_score
        Scores at or below this are not returned.
    top
        Level of the root blocks (``<= H``): a low one bounds tightly (a search from a low floor),
        a high one evaluates few roots (a search above a high floor, which prunes early).
    excl
        ``(K, 3)`` int64 ``(a, cx, cy)`` of poses whose neighbourhood is left out: a pose within
        ``sqrt(ex_r2)`` cells and ``ex_da`` heading steps of one of them is not a candidate.
    """
    n_h = top + 1
    pad = (1 << (levels.shape[0] - 1)) - 1
    n_angles = ox.shape[0]
    step = 1 << top
    # roots: every top-level block with somewhere to stand, for every heading
    nbx = (cols + step - 1) // step
    nby = (rows + step - 1) // step
    n_roots = 0
    root_a = np.empty(n_angles * nbx * nby, dtype=np.int64)
    root_x = np.empty(n_angles * nbx * nby, dtype=np.int64)
    root_y = np.empty(n_angles * nbx * nby, dtype=np.int64)
    root_s = np.empty(n_angles * nbx * nby, dtype=np.float64)
    for by in range(nby):
        for bx in range(nbx):
            cx = bx * step
            cy = by * step
            if free[top, cy + pad, cx + pad] == 0:
                continue
            for a in range(n_angles):
                s = _bound(levels[top], ox[a], oy[a], cx, cy, pad)
                if s > min_score:
                    root_a[n_roots] = a
                    root_x[n_roots] = cx
                    root_y[n_roots] = cy
                    root_s[n_roots] = s
                    n_roots += 1
    order = np.argsort(-root_s[:n_roots])
    best = min_score
    best_a = -1
    best_x = 0
    best_y = 0
    cap = 4 * n_h + 4
    st_x = np.empty(cap, dtype=np.int64)
    st_y = np.empty(cap, dtype=np.int64)
    st_h = np.empty(cap, dtype=np.int64)
    st_s = np.empty(cap, dtype=np.float64)
    ch_x = np.empty(4, dtype=np.int64)
    ch_y = np.empty(4, dtype=np.int64)
    ch_s = np.empty(4, dtype=np.float64)
    for r in range(n_roots):
        i = order[r]
        if root_s[i] <= best:
            break
        a = root_a[i]
        oxa = ox[a]
        oya = oy[a]
        n = 1
        st_x[0] = root_x[i]
        st_y[0] = root_y[i]
        st_h[0] = top
        st_s[0] = root_s[i]
        while n > 0:
            n -= 1
            cx = st_x[n]
            cy = st_y[n]
            h = st_h[n]
            if st_s[n] <= best:
                continue
            if h == 0:
                if excl.shape[0] > 0 and _excluded(a, cx, cy, excl, ex_r2, ex_da, n_angles):
                    continue
                best = st_s[n]
                best_a = a
                best_x = cx
                best_y = cy
                continue
            half = 1 << (h - 1)
            k = 0
            for dy in range(2):
                for dx in range(2):
                    x = cx + dx * half
                    y = cy + dy * half
                    if x >= cols or y >= rows or free[h - 1, y + pad, x + pad] == 0:
                        continue
                    if excl.shape[0] > 0 and _block_excluded(a, x, y, half, excl, ex_r2, ex_da, n_angles):
                        continue
                    s = _bound(levels[h - 1], oxa, oya, x, y, pad)
                    if s > best:
                        ch_x[k] = x
                        ch_y[k] = y
                        ch_s[k] = s
                        k += 1
            # push the most promising child last so that it is searched first
            for q in range(k):
                lo = q
                for w in range(q + 1, k):
                    if ch_s[w] < ch_s[lo]:
                        lo = w
                tx, ty, ts = ch_x[q], ch_y[q], ch_s[q]
                ch_x[q], ch_y[q], ch_s[q] = ch_x[lo], ch_y[lo], ch_s[lo]
                ch_x[lo], ch_y[lo], ch_s[lo] = tx, ty, ts
                st_x[n] = ch_x[q]
                st_y[n] = ch_y[q]
                st_h[n] = h - 1
                st_s[n] = ch_s[q]
                n += 1
    return best_a, best_x, best_y, best

