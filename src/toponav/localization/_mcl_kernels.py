"""Numba kernels of the Monte Carlo localizer (pure functions on arrays).

The beam-weighting kernels read a per-cell table of ``pz**3`` (see
:mod:`toponav.localization.sensor_models`), so one beam costs two rotations,
two bounds tests and one table load. Coordinates are pre-scaled to cells so
no division happens in the inner loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, fastmath=False, inline="always")
def _particle_score(x, y, th, ex, ey, table, ox, oy, oyaw, inv_res, off_value):
    co = math.cos(oyaw)
    so = math.sin(oyaw)
    dx = x - ox
    dy = y - oy
    gx = (co * dx + so * dy) * inv_res
    gy = (-so * dx + co * dy) * inv_res
    c = math.cos(th - oyaw) * inv_res
    s = math.sin(th - oyaw) * inv_res
    rows = table.shape[0]
    cols = table.shape[1]
    fr = float(rows)
    fc = float(cols)
    acc = 0.0
    for j in range(ex.shape[0]):
        u = gx + c * ex[j] - s * ey[j]
        v = gy + s * ex[j] + c * ey[j]
        if u >= 0.0 and u < fc and v >= 0.0 and v < fr:
            acc += table[int(v), int(u)]
        else:
            acc += off_value
    return 1.0 + acc


@njit(cache=True)
def likelihood_field_serial(particles, ex, ey, table, ox, oy, oyaw, inv_res, off_value, out):
    """AMCL likelihood-field score ``1 + sum_j pz_j**3`` of every particle, one thread.

    Parameters
    ----------
    particles
        ``(N, 3)`` float64 poses ``T_map_base``.
    ex, ey
        ``(M,)`` float64 beam endpoints in ``base_link`` [m].
    table
        ``(rows, cols)`` float32 ``pz**3`` per cell, C-contiguous.
    ox, oy, oyaw
        Grid origin in the map frame [m, m, rad].
    inv_res
        ``1 / resolution`` [1/m].
    off_value
        ``pz**3`` of an endpoint off the grid.
    out
        ``(N,)`` float64 result.
    """
    for i in range(particles.shape[0]):
        out[i] = _particle_score(
            particles[i, 0], particles[i, 1], particles[i, 2], ex, ey, table, ox, oy, oyaw, inv_res, off_value
        )
    return out


@njit(cache=True, parallel=True)
def likelihood_field_parallel(particles, ex, ey, table, ox, oy, oyaw, inv_res, off_value, out):
    """Same as :func:`likelihood_field_serial`, threads over particles."""
    for i in prange(particles.shape[0]):
        out[i] = _particle_score(
            particles[i, 0], particles[i, 1], particles[i, 2], ex, ey, table, ox, oy, oyaw, inv_res, off_value
        )
    return out


@njit(cache=True)
def odometry_motion(particles, rot1, trans, rot2, sd_rot1, sd_trans, sd_rot2, noise, out):
    """Apply one odometry increment with per-particle noise (AMCL ``diff`` model).

    Parameters
    ----------
    particles
        ``(N, 3)`` float64 poses ``T_map_base`` before the motion.
    rot1, trans, rot2
        The increment as rotate [rad] - translate [m] - rotate [rad].
    sd_rot1, sd_trans, sd_rot2
        Noise standard deviations of the three components.
    noise
        ``(N, 3)`` standard normal draws.
    out
        ``(N, 3)`` result; may be ``particles``.
    """
    two_pi = 2.0 * math.pi
    for i in range(particles.shape[0]):
        r1 = rot1 - sd_rot1 * noise[i, 0]
        t = trans - sd_trans * noise[i, 1]
        r2 = rot2 - sd_rot2 * noise[i, 2]
        th = particles[i, 2]
        h = th + r1
        out[i, 0] = particles[i, 0] + t * math.cos(h)
        out[i, 1] = particles[i, 1] + t * math.sin(h)
        a = th + r1 + r2 + math.pi
        out[i, 2] = a - two_pi * math.floor(a / two_pi) - math.pi
    return out
