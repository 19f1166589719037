"""The one scoring kernel: a per-cell table summed over transformed beam end points.

Every likelihood-field method scores a pose the same way: move the scan's end
points ``e_j`` (``base_link``) into the map, ``p_j = (x, y) + M rot(theta)
e_j`` with a ``2 x 2`` matrix ``M`` (the identity for a rigid pose, the local
scale metric ``R diag(a, b) R^T`` of
:class:`~toponav.localization.scale_mcl.ScaleMCL`), find each point's cell on
the grid, and add up a per-cell table. The kernels take ``M`` already
expressed on the grid's axes, ``M_g = rot(-yaw) M rot(yaw)`` with ``yaw`` the
grid origin's, so a grid of any yaw costs the same: ``p_j`` in cells is
``G(x, y) + M_g rot(theta - yaw) e_j / resolution``.

Cell convention (:class:`~toponav.maps.grid.GridGeometry`): the cell of a
grid-frame point ``(u, v)`` [cells] is ``(floor(v), floor(u))``; a point off
the grid (or NaN) reads the sentinel entry after the table's last cell. The
loop that computes the cells has no branch, so it vectorises with the same
arithmetic as scalar code (no FMA contraction, no reassociation), and the sum
runs in beam order: the serial and the threaded kernel agree bit for bit, and
with ``M_g = I`` the arithmetic is exactly a rigid transform's.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always")
def _score_one(x, y, th, m00, m01, m10, m11, ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, offset, idx):
    co = math.cos(oyaw)
    so = math.sin(oyaw)
    dx = x - ox
    dy = y - oy
    gx = (co * dx + so * dy) * inv_res
    gy = (-so * dx + co * dy) * inv_res
    c = math.cos(th - oyaw)
    s = math.sin(th - oyaw)
    # G = M_g rot(theta - yaw) / resolution.
    g00 = (m00 * c + m01 * s) * inv_res
    g01 = (-m00 * s + m01 * c) * inv_res
    g10 = (m10 * c + m11 * s) * inv_res
    g11 = (-m10 * s + m11 * c) * inv_res
    fr = float(rows)
    fc = float(cols)
    m = ex.shape[0]
    for j in range(m):
        u = gx + g00 * ex[j] + g01 * ey[j]
        v = gy + g10 * ex[j] + g11 * ey[j]
        ok = (u >= 0.0) & (u < fc) & (v >= 0.0) & (v < fr)
        iu = int(u) if ok else 0
        iv = int(v) if ok else rows
        idx[j] = iv * cols + iu
    acc = 0.0
    for j in range(m):
        acc += flat[idx[j]]
    return offset + acc


@njit(cache=True)
def score_serial(poses, metric, ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, offset, out):
    """``out[i] = offset + sum_j flat[cell of p_ij]`` for every pose, one thread.

    Parameters
    ----------
    poses
        ``(N, >= 3)`` float64; columns 0-2 are ``(x, y, theta)`` (``T_map_base``).
    metric
        ``(K, 2, 2)`` float64 matrices ``M_g`` on the grid's axes, one per pose
        (``K = N``) or one for all (``K = 1``).
    ex, ey
        ``(B,)`` float64 end points in ``base_link`` [m].
    flat
        ``(rows * cols + 1,)`` per-cell values in C order, then the value off the grid
        (float32 or float64; the sum is float64).
    rows, cols
        Grid shape.
    ox, oy, oyaw
        Grid origin in the map frame [m, m, rad].
    inv_res
        ``1 / resolution`` [1/m].
    offset
        Added to every sum (AMCL's ``1 + sum``).
    out
        ``(N,)`` float64 result.
    """
    idx = np.empty(ex.shape[0], dtype=np.int64)
    one = metric.shape[0] == 1
    for i in range(poses.shape[0]):
        k = 0 if one else i
        out[i] = _score_one(
            poses[i, 0], poses[i, 1], poses[i, 2], metric[k, 0, 0], metric[k, 0, 1], metric[k, 1, 0], metric[k, 1, 1],
            ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, offset, idx,
        )  # fmt: skip
    return out


@njit(cache=True, parallel=True)
def score_parallel(poses, metric, ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, offset, out):
    """Same as :func:`score_serial` (bit for bit), threads over chunks of poses."""
    n = poses.shape[0]
    m = ex.shape[0]
    one = metric.shape[0] == 1
    chunk = 256
    for b in prange((n + chunk - 1) // chunk):
        idx = np.empty(m, dtype=np.int64)
        for i in range(b * chunk, min(n, (b + 1) * chunk)):
            k = 0 if one else i
            out[i] = _score_one(
                poses[i, 0], poses[i, 1], poses[i, 2],
                metric[k, 0, 0], metric[k, 0, 1], metric[k, 1, 0], metric[k, 1, 1],
                ex, ey, flat, rows, cols, ox, oy, oyaw, inv_res, offset, idx,
            )  # fmt: skip
    return out
