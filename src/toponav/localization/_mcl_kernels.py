"""Numba kernels of the Monte Carlo localizer (pure functions on arrays): the odometry
motion model, the dominant cluster's mean shift and the in-obstacle test. The beam
weighting is the one scoring kernel of :mod:`toponav.localization._field_kernels`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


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


@njit(cache=True)
def _wrap(a):
    two_pi = 2.0 * math.pi
    b = a + math.pi
    return b - two_pi * math.floor(b / two_pi) - math.pi


@njit(cache=True)
def cluster_stats(particles, weights, seed, radius, angle, max_steps, mean, cov):
    """Mean-shift a cluster window from ``seed``; the window's weighted statistics.

    The window holds the particles within ``radius`` [m] and ``angle`` [rad]
    of its centre; each step moves the centre to the window's weighted mean
    (circular for theta), until it stays put or after ``max_steps`` steps.

    Parameters
    ----------
    particles
        ``(N, 3)`` poses.
    weights
        ``(N,)`` non-negative weights.
    seed
        ``(3,)`` first window centre.
    mean, cov
        ``(3,)`` and ``(3, 3)`` outputs: the last non-empty window's weighted
        mean and covariance about it (theta deviations wrapped).

    Returns
    -------
    float
        The window's total weight; 0 when the first window is empty (then
        ``mean`` and ``cov`` are untouched).
    """
    n = particles.shape[0]
    r2 = radius * radius
    cx, cy, ct = seed[0], seed[1], seed[2]
    wx, wy, wt = cx, cy, ct  # centre of the last non-empty window
    mx, my, mt = cx, cy, ct
    total = 0.0
    for _ in range(max_steps):
        sw = 0.0
        sx = 0.0
        sy = 0.0
        ss = 0.0
        sc = 0.0
        for i in range(n):
            dx = particles[i, 0] - cx
            dy = particles[i, 1] - cy
            if dx * dx + dy * dy <= r2 and abs(_wrap(particles[i, 2] - ct)) <= angle:
                w = weights[i]
                sw += w
                sx += w * particles[i, 0]
                sy += w * particles[i, 1]
                ss += w * math.sin(particles[i, 2])
                sc += w * math.cos(particles[i, 2])
        if sw <= 0.0:
            break
        total = sw
        wx, wy, wt = cx, cy, ct
        mx = sx / sw
        my = sy / sw
        mt = math.atan2(ss, sc)
        if abs(mx - cx) + abs(my - cy) + abs(_wrap(mt - ct)) < 1e-9:
            break
        cx, cy, ct = mx, my, mt
    if total <= 0.0:
        return 0.0
    for k in range(3):
        for j in range(3):
            cov[k, j] = 0.0
    d = np.empty(3)
    for i in range(n):
        dx = particles[i, 0] - wx
        dy = particles[i, 1] - wy
        if dx * dx + dy * dy <= r2 and abs(_wrap(particles[i, 2] - wt)) <= angle:
            w = weights[i]
            d[0] = particles[i, 0] - mx
            d[1] = particles[i, 1] - my
            d[2] = _wrap(particles[i, 2] - mt)
            for k in range(3):
                for j in range(3):
                    cov[k, j] += w * d[k] * d[j]
    for k in range(3):
        for j in range(3):
            cov[k, j] /= total
    mean[0] = mx
    mean[1] = my
    mean[2] = _wrap(mt)
    return total


@njit(cache=True)
def on_cells(particles, mask, ox, oy, oyaw, inv_res):
    """``(N,)`` bool: whether each particle ``(N, 3)`` stands on a True cell of ``mask`` ``(rows, cols)``
    (a grid with origin ``(ox, oy, oyaw)`` and ``inv_res`` cells per metre); off the grid: False."""
    n = particles.shape[0]
    rows, cols = mask.shape
    co = math.cos(oyaw)
    so = math.sin(oyaw)
    out = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        dx = particles[i, 0] - ox
        dy = particles[i, 1] - oy
        gx = (co * dx + so * dy) * inv_res
        gy = (-so * dx + co * dy) * inv_res
        if gx >= 0.0 and gy >= 0.0 and gx < cols and gy < rows:
            out[i] = mask[int(gy), int(gx)]
    return out
