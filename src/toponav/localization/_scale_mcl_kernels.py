"""Numba kernels of the scale-augmented Monte Carlo localizer (pure functions on arrays).

A particle is ``(x, y, theta, a, b)``: the pose ``T_map_base`` in the sketch
and the local scales along the sketch axes ``e_a = (cos phi, sin phi)``,
``e_b = (-sin phi, cos phi)``. The local metric is ``M = R S R^T`` with
``R = rot(phi)``, ``S = diag(a, b)``:

    M = [[a c^2 + b s^2, (a - b) c s], [(a - b) c s, a s^2 + b c^2]],  c, s = cos phi, sin phi.

The weighting kernel reads a per-cell table of ``log pz`` (see
:mod:`toponav.localization.scale_mcl`) with the same cell convention as
:mod:`toponav.localization._mcl_kernels`: nearest cell (``floor`` of the
grid-frame coordinate in cells), an endpoint off the grid reads the sentinel
entry at the end of the table.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def _wrap(a):
    two_pi = 2.0 * math.pi
    b = a + math.pi
    return b - two_pi * math.floor(b / two_pi) - math.pi


@njit(cache=True)
def scale_motion(particles, dx, dy, dth, sd_trans, sd_rot, noise, gamma, ca, sa, min_scale, max_scale, out):
    """Move particles by one noisy odometry increment through their local metric (eq. 6).

    Parameters
    ----------
    particles
        ``(N, 5)`` float64 ``(x, y, theta, a, b)`` before the motion.
    dx, dy, dth
        Odometry increment in the previous ``base_link`` [m, m, rad] (true metres).
    sd_trans, sd_rot
        Noise standard deviations of ``dx`` and ``dy`` [m] and of ``dth`` [rad].
    noise
        ``(N, 3)`` standard normal draws.
    gamma
        ``(N, 2)`` multiplicative scale noise ``(eta, zeta)``.
    ca, sa
        ``cos phi``, ``sin phi`` of the sketch axes.
    min_scale, max_scale
        Clip range of the scales after the multiplicative noise.
    out
        ``(N, 5)`` result; may be ``particles``.
    """
    for i in range(particles.shape[0]):
        x = particles[i, 0]
        y = particles[i, 1]
        th = particles[i, 2]
        a = particles[i, 3]
        b = particles[i, 4]
        ux = dx + sd_trans * noise[i, 0]
        uy = dy + sd_trans * noise[i, 1]
        ut = dth + sd_rot * noise[i, 2]
        c = math.cos(th)
        s = math.sin(th)
        mx = c * ux - s * uy
        my = s * ux + c * uy
        # On the sketch axes, scaled by the scales before this step, and back.
        pa = a * (ca * mx + sa * my)
        pb = b * (-sa * mx + ca * my)
        out[i, 0] = x + ca * pa - sa * pb
        out[i, 1] = y + sa * pa + ca * pb
        out[i, 2] = _wrap(th + ut)
        out[i, 3] = min(max(a * gamma[i, 0], min_scale), max_scale)
        out[i, 4] = min(max(b * gamma[i, 1], min_scale), max_scale)
    return out


@njit(cache=True)
def scaled_field_loglik(particles, ex, ey, table, rows, cols, ox, oy, oyaw, inv_res, ca, sa, idx, out):
    """Sum over beams of ``log pz`` of the scaled scan of every particle (eq. 7, field term).

    The endpoint of beam ``j`` for particle ``(x, y, theta, a, b)`` is
    ``z'_j = (x, y) + M rot(theta) z_j``.

    Parameters
    ----------
    particles
        ``(N, 5)`` float64 ``(x, y, theta, a, b)``.
    ex, ey
        ``(B,)`` float64 beam endpoints in ``base_link`` [true m].
    table
        ``(rows * cols + 1,)`` float64: ``log pz`` per cell in C order, then the
        value of an endpoint off the grid.
    rows, cols
        Grid shape.
    ox, oy, oyaw
        Grid origin in the map frame [m, m, rad].
    inv_res
        ``1 / resolution`` [1/m].
    ca, sa
        ``cos phi``, ``sin phi`` of the sketch axes.
    idx
        ``(B,)`` int64 scratch.
    out
        ``(N,)`` float64 result (not tempered).
    """
    co = math.cos(oyaw)
    so = math.sin(oyaw)
    fr = float(rows)
    fc = float(cols)
    m = ex.shape[0]
    for i in range(particles.shape[0]):
        x = particles[i, 0]
        y = particles[i, 1]
        th = particles[i, 2]
        a = particles[i, 3]
        b = particles[i, 4]
        m00 = a * ca * ca + b * sa * sa
        m01 = (a - b) * ca * sa
        m11 = a * sa * sa + b * ca * ca
        c = math.cos(th)
        s = math.sin(th)
        # K = M rot(theta), then into the grid frame in cells.
        k00 = m00 * c + m01 * s
        k01 = -m00 * s + m01 * c
        k10 = m01 * c + m11 * s
        k11 = -m01 * s + m11 * c
        g00 = (co * k00 + so * k10) * inv_res
        g01 = (co * k01 + so * k11) * inv_res
        g10 = (-so * k00 + co * k10) * inv_res
        g11 = (-so * k01 + co * k11) * inv_res
        gx = (co * (x - ox) + so * (y - oy)) * inv_res
        gy = (-so * (x - ox) + co * (y - oy)) * inv_res
        for j in range(m):
            u = gx + g00 * ex[j] + g01 * ey[j]
            v = gy + g10 * ex[j] + g11 * ey[j]
            ok = (u >= 0.0) & (u < fc) & (v >= 0.0) & (v < fr)
            iu = int(u) if ok else 0
            iv = int(v) if ok else rows
            idx[j] = iv * cols + iu
        acc = 0.0
        for j in range(m):
            acc += table[idx[j]]
        out[i] = acc
    return out
