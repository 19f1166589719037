"""Numba kernel of the correlative scan matcher (pure functions on arrays)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def score_poses(poses, ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, out):
    """Sum of the per-cell table over the points of every candidate pose.

    Parameters
    ----------
    poses
        ``(K, 3)`` float64 candidate poses ``T_map_base``.
    ex, ey
        ``(M,)`` float64 points in ``base_link`` [m].
    flat
        ``(rows * cols + 1,)`` float64 table, row-major, last entry for points off the grid.
    rows, cols, ox, oy, oyaw, inv_res
        Grid shape, origin ``(x, y, yaw)`` [m, m, rad] and ``1 / resolution`` [1/m].
    out
        ``(K,)`` float64, filled with the scores.
    """
    co = math.cos(oyaw)
    so = math.sin(oyaw)
    fr = float(rows)
    fc = float(cols)
    m = ex.shape[0]
    for k in range(poses.shape[0]):
        dx = poses[k, 0] - ox
        dy = poses[k, 1] - oy
        gx = (co * dx + so * dy) * inv_res
        gy = (-so * dx + co * dy) * inv_res
        c = math.cos(poses[k, 2] - oyaw) * inv_res
        s = math.sin(poses[k, 2] - oyaw) * inv_res
        acc = 0.0
        for j in range(m):
            u = gx + c * ex[j] - s * ey[j]
            v = gy + s * ex[j] + c * ey[j]
            if u >= 0.0 and u < fc and v >= 0.0 and v < fr:
                acc += flat[int(v) * cols + int(u)]
            else:
                acc += flat[rows * cols]
        out[k] = acc
    return out
