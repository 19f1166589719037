"""Numba kernels of :mod:`toponav.maps.distance` (pure functions on arrays)."""

from __future__ import annotations

import math

import numpy as np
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


@njit(cache=True)
def _row_envelope(f, out_row, v, z):
    """``out_row[q] = min_p f[p] + (q - p)**2`` (Felzenszwalb and Huttenlocher's 1-D transform).

    ``f`` ``(n,)`` float64 holds integers, so every result is an exact integer.
    ``v`` ``(n,)`` int64 and ``z`` ``(n + 1,)`` float64 are work arrays.
    """
    n = f.shape[0]
    k = 0
    v[0] = 0
    z[0] = -1.0e300
    z[1] = 1.0e300
    for q in range(1, n):
        fq = f[q] + q * q
        while True:
            p = v[k]
            s = (fq - (f[p] + p * p)) / (2.0 * (q - p))
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = 1.0e300
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        out_row[q] = (q - p) * (q - p) + int(f[p])


@njit(cache=True)
def clipped_sq_distance(occ, k, out):
    """Exact squared distance [cells^2] to the nearest True cell where it is at most ``k**2``.

    Parameters
    ----------
    occ
        ``(rows, cols)`` bool / uint8 targets.
    k
        Clip radius [cells], ``>= 1``.
    out
        ``(rows, cols)`` int32 result: the exact squared distance between cell
        centres where it is ``<= k**2``, some value ``> k**2`` elsewhere.

    Notes
    -----
    Felzenszwalb and Huttenlocher's separable transform: the distance ``gv``
    to the nearest target in the same column, clipped at ``k + 1`` (two
    sweeps), then along each row the lower envelope of the parabolas
    ``gv[r, p]**2 + (c - p)**2``. A squared distance of at most ``k**2`` is
    reached through a column distance ``<= k``, which the clipping keeps
    exactly; a clipped column only contributes values above ``k**2``. The
    clipping keeps every value a small integer, so the envelope's float64
    arithmetic is exact.
    """
    rows, cols = occ.shape
    big = k + 1
    gv = np.empty((rows, cols), dtype=np.int32)
    for c in range(cols):
        gv[0, c] = 0 if occ[0, c] else big
    for r in range(1, rows):
        for c in range(cols):
            gv[r, c] = 0 if occ[r, c] else min(gv[r - 1, c] + 1, big)
    for r in range(rows - 2, -1, -1):
        for c in range(cols):
            gv[r, c] = min(gv[r, c], gv[r + 1, c] + 1)
    # One thread on purpose: maps are built in processes that later fork
    # workers, and a forked child of a process that started OpenMP threads aborts.
    f = np.empty(cols, dtype=np.float64)
    v = np.empty(cols, dtype=np.int64)
    z = np.empty(cols + 1, dtype=np.float64)
    for r in range(rows):
        for c in range(cols):
            x = gv[r, c]
            f[c] = x * x
        _row_envelope(f, out[r], v, z)
    return out


@njit(cache=True)
def lookup_f32(idx, lut, out):
    """``out[r, c] = lut[min(idx[r, c], len(lut) - 1)]`` (float32)."""
    rows, cols = idx.shape
    last = lut.shape[0] - 1
    for r in range(rows):
        for c in range(cols):
            out[r, c] = lut[min(idx[r, c], last)]
    return out
