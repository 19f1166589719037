"""Brute-force Hamming nearest neighbours of packed binary descriptors (numba)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _popcount64(x):
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return (x * np.uint64(0x0101010101010101)) >> np.uint64(56)


@njit(cache=True, nogil=True)
def hamming_knn(q, t):
    """For every row of ``q`` ``(N, W)`` uint64: best and second-best Hamming distance in ``t`` ``(M, W)`` and the
    best's index; for every row of ``t`` the index of its best row in ``q`` (lowest index on ties)."""
    n, m, w = q.shape[0], t.shape[0], q.shape[1]
    best = np.full(n, -1, np.int64)
    d1 = np.full(n, np.inf)
    d2 = np.full(n, np.inf)
    back = np.full(m, -1, np.int64)
    bd = np.full(m, np.inf)
    for i in range(n):
        for j in range(m):
            d = 0
            for k in range(w):
                d += _popcount64(q[i, k] ^ t[j, k])
            df = float(d)
            if df < d1[i]:
                d2[i] = d1[i]
                d1[i] = df
                best[i] = j
            elif df < d2[i]:
                d2[i] = df
            if df < bd[j]:
                bd[j] = df
                back[j] = i
    return best, d1, d2, back
