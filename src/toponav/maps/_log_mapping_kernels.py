"""Numba kernel for log-odds occupancy mapping with ray-traced free space.

Works in the grid's own frame and in cell units: ``x`` along columns, ``y``
along rows, cell ``[r, c]`` covers ``[c, c+1) x [r, r+1)``. Each beam walks
the cells from the laser to its end point (Amanatides & Woo traversal): every
cell before the end cell gets ``l_miss``; the end cell gets ``l_hit`` when
the beam hit something there, ``l_miss`` otherwise. Log-odds are clamped to
``[l_min, l_max]``. The public wrapper is :mod:`toponav.maps.log_mapping`.
"""

from __future__ import annotations

import math

from numba import njit

# Safety bound on the cells one beam may visit beyond its Manhattan length.
_EXTRA_STEPS = 4
# Boundary crossing "never" along an axis the beam does not move on.
_FAR = 1.0e300


@njit(cache=True, nogil=True)
def _update(logodds, seen, iy, ix, dl, l_min, l_max):
    rows, cols = logodds.shape
    if 0 <= iy < rows and 0 <= ix < cols:
        v = logodds[iy, ix] + dl
        if v < l_min:
            v = l_min
        elif v > l_max:
            v = l_max
        logodds[iy, ix] = v
        seen[iy, ix] = True


@njit(cache=True, nogil=True)
def integrate_beams(logodds, seen, x0, y0, x1, y1, hit, l_hit, l_miss, l_min, l_max):
    """Integrate beams ``i`` from ``(x0[i], y0[i])`` to ``(x1[i], y1[i])`` [cells] in place.

    Parameters
    ----------
    logodds
        ``(rows, cols)`` float32 log-odds, updated in place.
    seen
        ``(rows, cols)`` bool, set where a beam touched a cell.
    x0, y0, x1, y1
        ``(B,)`` float64 beam start and end in cell units (grid frame).
    hit
        ``(B,)`` bool: the end cell is an obstacle.
    l_hit, l_miss, l_min, l_max
        Log-odds increments and clamps.

    Returns
    -------
    int
        Number of cell updates.
    """
    n_updates = 0
    for i in range(x0.shape[0]):
        ax, ay, bx, by = x0[i], y0[i], x1[i], y1[i]
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(bx) and math.isfinite(by)):
            continue
        ix = int(math.floor(ax))
        iy = int(math.floor(ay))
        ex = int(math.floor(bx))
        ey = int(math.floor(by))
        dx = bx - ax
        dy = by - ay
        if dx > 0.0:
            sx = 1
            tdx = 1.0 / dx
            tmx = (ix + 1 - ax) * tdx
        elif dx < 0.0:
            sx = -1
            tdx = -1.0 / dx
            tmx = (ax - ix) * tdx
        else:
            sx = 0
            tdx = 0.0
            tmx = _FAR
        if dy > 0.0:
            sy = 1
            tdy = 1.0 / dy
            tmy = (iy + 1 - ay) * tdy
        elif dy < 0.0:
            sy = -1
            tdy = -1.0 / dy
            tmy = (ay - iy) * tdy
        else:
            sy = 0
            tdy = 0.0
            tmy = _FAR
        max_steps = abs(ex - ix) + abs(ey - iy) + _EXTRA_STEPS
        steps = 0
        while (ix != ex or iy != ey) and steps < max_steps:
            _update(logodds, seen, iy, ix, l_miss, l_min, l_max)
            n_updates += 1
            if tmx < tmy:
                ix += sx
                tmx += tdx
            else:
                iy += sy
                tmy += tdy
            steps += 1
        _update(logodds, seen, ey, ex, l_hit if hit[i] else l_miss, l_min, l_max)
        n_updates += 1
    return n_updates
