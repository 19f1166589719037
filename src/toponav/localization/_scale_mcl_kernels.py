"""Numba kernels of the scale-augmented Monte Carlo localizer (pure functions on arrays).

A particle is ``(x, y, theta, a, b)``: the pose ``T_map_base`` in the sketch
and the local scales along the sketch axes ``e_a = (cos phi, sin phi)``,
``e_b = (-sin phi, cos phi)``. The local metric is ``M = R S R^T`` with
``R = rot(phi)``, ``S = diag(a, b)``:

    M = [[a c^2 + b s^2, (a - b) c s], [(a - b) c s, a s^2 + b c^2]],  c, s = cos phi, sin phi.

The field term is the one scoring kernel (:mod:`toponav.localization._field_kernels`)
with each particle's ``M`` as its matrix.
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
