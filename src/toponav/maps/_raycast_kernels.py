"""Numba kernels for exact grid raycasting (Amanatides & Woo cell traversal).

Everything here works in the grid's own frame and in cell units: ``x`` runs
along columns, ``y`` along rows, cell ``[r, c]`` covers ``[c, c+1) x [r, r+1)``.
Cells are half-open, like ``floor``: a ray running exactly along a cell
boundary lies in the cell above / to the right of it, and a ray through a cell
corner goes straight to the diagonal neighbour. Outside the grid nothing is
solid. The public wrapper is :mod:`toponav.maps.raycast`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# Finite stand-in for "never crosses": fastmath-safe, unlike inf.
_FAR = 1.0e300


@njit(cache=True, inline="always")
def dda_axis(p0, d, i):
    """One axis of the Amanatides-Woo traversal: ``(step, t_max, t_delta)``.

    ``p0`` is the start coordinate in cells, ``d`` the direction component and
    ``i`` the start cell; ``t_max`` is the ray parameter of the first boundary
    crossing on this axis and ``t_delta`` that between crossings (``_FAR`` on an
    axis the ray does not move along).
    """
    if d > 0.0:
        return 1, (i + 1 - p0) / d, 1.0 / d
    if d < 0.0:
        return -1, (i - p0) / d, -1.0 / d
    return 0, _FAR, _FAR
# Crossings closer than this [cells] count as one (a ray through a cell corner).
_TIE = 1.0e-9
# nsz/arcp/contract only: no nnan/ninf, so the NaN guard below stays valid.
_FASTMATH = {"nsz", "arcp", "contract"}


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_one(solid, x0, y0, dx, dy, max_t):
    """Distance [cells] from ``(x0, y0)`` along unit ``(dx, dy)`` to the first solid cell.

    Returns ``max_t`` when nothing solid lies within ``max_t`` cells (or the ray
    leaves the grid first), ``0`` when the origin is in a solid cell and NaN
    for a non-finite input.
    """
    if not (math.isfinite(x0) and math.isfinite(y0) and math.isfinite(dx) and math.isfinite(dy)):
        return np.nan
    rows, cols = solid.shape
    w = float(cols)
    h = float(rows)

    # Entry into the grid box [0, w] x [0, h] (slab method); 0 when inside.
    t_in = 0.0
    t_out = max_t
    if dx != 0.0:
        inv = 1.0 / dx
        ta = (0.0 - x0) * inv
        tb = (w - x0) * inv
        if ta > tb:
            ta, tb = tb, ta
        t_in = max(t_in, ta)
        t_out = min(t_out, tb)
    elif x0 < 0.0 or x0 >= w:
        return max_t
    if dy != 0.0:
        inv = 1.0 / dy
        ta = (0.0 - y0) * inv
        tb = (h - y0) * inv
        if ta > tb:
            ta, tb = tb, ta
        t_in = max(t_in, ta)
        t_out = min(t_out, tb)
    elif y0 < 0.0 or y0 >= h:
        return max_t
    if t_in > t_out:
        return max_t

    if t_in > 0.0:
        ix = int(math.floor(x0 + t_in * dx))
        iy = int(math.floor(y0 + t_in * dy))
    else:
        ix = int(math.floor(x0))
        iy = int(math.floor(y0))
    # Round-off at the box entry may land one cell outside.
    ix = min(max(ix, 0), cols - 1)
    iy = min(max(iy, 0), rows - 1)

    # Next boundary crossings, measured from the true origin so that
    # entering from outside does not shift the lattice.
    step_x, t_max_x, t_dx = dda_axis(x0, dx, ix)
    step_y, t_max_y, t_dy = dda_axis(y0, dy, iy)

    t = t_in
    while True:
        if solid[iy, ix]:
            return t
        if t_max_x < t_max_y - _TIE:
            t = t_max_x
            ix += step_x
            t_max_x += t_dx
            if t > max_t or ix < 0 or ix >= cols:
                return max_t
        elif t_max_y < t_max_x - _TIE:
            t = t_max_y
            iy += step_y
            t_max_y += t_dy
            if t > max_t or iy < 0 or iy >= rows:
                return max_t
        else:  # through a corner: straight to the diagonal neighbour
            t = max(t_max_x, t_max_y)
            ix += step_x
            iy += step_y
            t_max_x += t_dx
            t_max_y += t_dy
            if t > max_t or ix < 0 or ix >= cols or iy < 0 or iy >= rows:
                return max_t


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_rays_serial(solid, x0, y0, theta, max_t, out):
    """Ray ``i`` from ``(x0[i], y0[i])`` along ``theta[i]`` (grid frame, cells, rad) -> ``out[i]`` [cells]."""
    for i in range(x0.shape[0]):
        out[i] = cast_one(solid, x0[i], y0[i], math.cos(theta[i]), math.sin(theta[i]), max_t)


@njit(cache=True, fastmath=_FASTMATH, parallel=True, nogil=True)
def cast_rays_parallel(solid, x0, y0, theta, max_t, out):
    """Threaded :func:`cast_rays_serial`."""
    for i in prange(x0.shape[0]):
        out[i] = cast_one(solid, x0[i], y0[i], math.cos(theta[i]), math.sin(theta[i]), max_t)


@njit(cache=True, fastmath=_FASTMATH, nogil=True)
def cast_fans_serial(solid, x0, y0, theta0, beams, max_t, out):
    """Fans of beams: ``out[p, b]`` [cells] from ``(x0[p], y0[p])`` [cells] along ``theta0[p] + beams[b]``.

    Angles [rad] in the grid frame.
    """
    n_beams = beams.shape[0]
    for p in range(x0.shape[0]):
        for b in range(n_beams):
            a = theta0[p] + beams[b]
            out[p, b] = cast_one(solid, x0[p], y0[p], math.cos(a), math.sin(a), max_t)


@njit(cache=True, fastmath=_FASTMATH, parallel=True, nogil=True)
def cast_fans_parallel(solid, x0, y0, theta0, beams, max_t, out):
    """Threaded :func:`cast_fans_serial`, parallel over all ``P * B`` rays."""
    n_beams = beams.shape[0]
    for k in prange(x0.shape[0] * n_beams):
        p = k // n_beams
        b = k - p * n_beams
        a = theta0[p] + beams[b]
        out[p, b] = cast_one(solid, x0[p], y0[p], math.cos(a), math.sin(a), max_t)
