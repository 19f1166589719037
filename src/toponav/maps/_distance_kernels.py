"""Numba kernels of :mod:`toponav.maps.distance` (pure functions on arrays)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def exact_from_float32(d32, resolution, out):
    """Exact float64 distances [m] from correctly rounded float32 ones [cells].

    The squared distance between two cell centres is an integer; rounding the
    squared float32 distance recovers it while it stays below 2**22
    (distances under 2048 cells), and its square root is the exact distance.
    """
    rows, cols = d32.shape
    for r in range(rows):
        for c in range(cols):
            v = float(d32[r, c])
            out[r, c] = math.sqrt(math.floor(v * v + 0.5)) * resolution
    return out
