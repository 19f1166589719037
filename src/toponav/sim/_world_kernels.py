"""Kernels of the simulator's collision checks (pure functions on arrays).

The clearance field is kept on the grid's *vertices* (cell corners): the exact
distance from each corner to the nearest solid cell, taken as a closed square.
Because that distance is 1-Lipschitz, ``max_k(V_k - |p - corner_k|)`` over the
four corners of the cell holding ``p`` is a lower bound on the true distance
from ``p`` to the nearest solid square: exact at the corners, and at most twice
the distance to the nearest corner (one cell diagonal) below the truth. Where
that bound is below :data:`EXACT_WITHIN`, :func:`clearance_at` replaces it by
the exact distance to the solid squares around ``p``: on a 0.1 m map the bound
alone flagged collisions 9 cm before a disc touched a wall corner.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: [m] bounds below this are made exact (every collision radius in use is below it).
EXACT_WITHIN = 0.75


@njit(cache=True)
def _exact_near(solid, res, gx, gy, reach):
    """Exact distance [m] from grid point ``(gx, gy)`` [cells] to the nearest solid square (or the
    grid's outside) within ``reach`` [m]; ``reach`` when none is that close."""
    nr, nc = solid.shape
    k = int(math.ceil(reach / res)) + 1
    col, row = int(gx), int(gy)
    best2 = (reach / res) ** 2
    for r in range(row - k, row + k + 1):
        for cc in range(col - k, col + k + 1):
            if 0 <= r < nr and 0 <= cc < nc and not solid[r, cc]:
                continue
            # Distance from the point to the closed square [cc, cc + 1] x [r, r + 1].
            ex = 0.0
            if gx < cc:
                ex = cc - gx
            elif gx > cc + 1:
                ex = gx - cc - 1
            ey = 0.0
            if gy < r:
                ey = r - gy
            elif gy > r + 1:
                ey = gy - r - 1
            d2 = ex * ex + ey * ey
            if d2 < best2:
                best2 = d2
    return math.sqrt(best2) * res


@njit(cache=True)
def clearance_at(vertex_dist, solid, res, ox, oy, c, s, x, y):
    """Distance [m] from map point ``(x, y)`` to solid cells: exact where it is below
    :data:`EXACT_WITHIN`, a lower bound beyond.

    ``vertex_dist`` is the ``(rows + 1, cols + 1)`` corner field [m], ``solid`` the
    ``(rows, cols)`` solid cells; ``(ox, oy)`` the grid origin and ``(c, s)`` the
    cosine and sine of its yaw. Points outside the grid read 0.
    """
    dx = x - ox
    dy = y - oy
    gx = (c * dx + s * dy) / res
    gy = (-s * dx + c * dy) / res
    nr = vertex_dist.shape[0] - 1
    nc = vertex_dist.shape[1] - 1
    if not (gx >= 0.0 and gy >= 0.0 and gx < nc and gy < nr):
        return 0.0
    col = int(gx)
    row = int(gy)
    fx = gx - col
    fy = gy - row
    best = -1.0e300
    for dr in range(2):
        ey = fy - dr
        for dc in range(2):
            ex = fx - dc
            v = vertex_dist[row + dr, col + dc] - res * math.sqrt(ex * ex + ey * ey)
            if v > best:
                best = v
    if best < EXACT_WITHIN:
        if solid[row, col]:
            return 0.0
        return _exact_near(solid, res, gx, gy, min(EXACT_WITHIN, max(best, 0.0) + 1.5 * res))
    return best


@njit(cache=True)
def clearance_many(vertex_dist, solid, res, ox, oy, c, s, xy):
    """:func:`clearance_at` for points ``(N, 2)`` -> ``(N,)``."""
    n = xy.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = clearance_at(vertex_dist, solid, res, ox, oy, c, s, xy[i, 0], xy[i, 1])
    return out


@njit(cache=True)
def arc_samples(x, y, th, v, w, dt, spacing):
    """``(n, 2)`` points of the unicycle arc from ``(x, y, th)`` run for ``dt`` at ``(v, w)``.

    Its end and intermediate points at most ``spacing`` [m] apart (the start excluded).
    """
    length = abs(v) * dt
    n = int(math.ceil(length / spacing)) if length > spacing else 1
    out = np.empty((n, 2))
    for k in range(1, n + 1):
        tau = dt * k / n
        if abs(w) > 1e-9:
            out[k - 1, 0] = x + v / w * (math.sin(th + w * tau) - math.sin(th))
            out[k - 1, 1] = y - v / w * (math.cos(th + w * tau) - math.cos(th))
        else:
            out[k - 1, 0] = x + v * tau * math.cos(th)
            out[k - 1, 1] = y + v * tau * math.sin(th)
    return out


@njit(cache=True)
def arc_clear(vertex_dist, solid, res, ox, oy, c, s, x, y, th, v, w, dt, radius, spacing):
    """Whether a disc of ``radius`` stays clear along the unicycle arc (at :func:`arc_samples`)."""
    pts = arc_samples(x, y, th, v, w, dt, spacing)
    for k in range(pts.shape[0]):
        if clearance_at(vertex_dist, solid, res, ox, oy, c, s, pts[k, 0], pts[k, 1]) < radius:
            return False
    return True
