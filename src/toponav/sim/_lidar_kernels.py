"""Kernel of the simulated lidar's measurement corruption (pure function on arrays)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def corrupt(ranges, noise, u_max, u_drop, sigma, r_min, r_max, p_max, p_drop):
    """Corrupt true ranges ``(N,)`` [m] in place.

    A beam that hit something (``range < r_max``) gets ``sigma * noise`` and is
    clipped to ``[r_min, r_max]``; then it reads ``r_max`` when
    ``u_max < p_max`` and NaN when ``u_drop < p_drop``. ``noise`` are standard
    normal draws, ``u_max`` and ``u_drop`` uniform draws in ``[0, 1)``, all ``(N,)``.
    """
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if r < r_max:
            r += sigma * noise[i]
        if r < r_min:
            r = r_min
        elif r > r_max:
            r = r_max
        if u_max[i] < p_max:
            r = r_max
        if u_drop[i] < p_drop:
            r = np.nan
        ranges[i] = r
