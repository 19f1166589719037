"""Numba kernels of :class:`~toponav.localization.sensor_models.ProductFieldModel` (pure functions on arrays)."""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, inline="always")
def _sum_lookups(x, y, th, ex, ey, table, ox, oy, inv_res, off_value):
    gx = (x - ox) * inv_res
    gy = (y - oy) * inv_res
    c = math.cos(th) * inv_res
    s = math.sin(th) * inv_res
    fr = float(table.shape[0])
    fc = float(table.shape[1])
    acc = 0.0
    for j in range(ex.shape[0]):
        u = gx + c * ex[j] - s * ey[j]
        v = gy + s * ex[j] + c * ey[j]
        if u >= 0.0 and u < fc and v >= 0.0 and v < fr:
            acc += table[int(v), int(u)]
        else:
            acc += off_value
    return acc


@njit(cache=True)
def sum_lookups_serial(particles, ex, ey, table, ox, oy, inv_res, off_value, out):
    """``out[i] = sum_j table[cell of beam end j seen from particle i]`` (axis-aligned grid).

    Parameters
    ----------
    particles
        ``(N, 3)`` float64 poses ``T_map_base``.
    ex, ey
        ``(M,)`` float64 beam end points in ``base_link`` [m].
    table
        ``(rows, cols)`` float32 per-cell values, C-contiguous.
    ox, oy
        Grid origin [m] (yaw 0).
    inv_res
        ``1 / resolution`` [1/m].
    off_value
        Value of an end point off the grid.
    out
        ``(N,)`` float64 result.
    """
    for i in range(particles.shape[0]):
        out[i] = _sum_lookups(
            particles[i, 0], particles[i, 1], particles[i, 2], ex, ey, table, ox, oy, inv_res, off_value
        )
    return out


@njit(cache=True, parallel=True)
def sum_lookups_parallel(particles, ex, ey, table, ox, oy, inv_res, off_value, out):
    """Threaded :func:`sum_lookups_serial`."""
    for i in prange(particles.shape[0]):
        out[i] = _sum_lookups(
            particles[i, 0], particles[i, 1], particles[i, 2], ex, ey, table, ox, oy, inv_res, off_value
        )
    return out
