"""An implicit 4-ary min-heap on two parallel arrays (keys, values), for the numba searches.

Shared by the grid A* and the CSR graph searches. The caller owns the arrays
(large enough for every push) and the size; nothing allocates.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def heap_push(keys, vals, size, key, val):
    """Insert into the implicit 4-ary min-heap of ``size`` entries; returns the new size."""
    i = size
    while i > 0:
        parent = (i - 1) >> 2
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        vals[i] = vals[parent]
        i = parent
    keys[i] = key
    vals[i] = val
    return size + 1


@njit(cache=True, inline="always")
def heap_pop(keys, vals, size):
    """Remove the top (read ``vals[0]`` first); returns the new size.

    The smallest of four children is picked by a tournament of independent
    compares (selects, not mispredicted branches); a 4-ary heap has half the
    levels of a binary one, about 25 % less time per settled node on a
    10**6-node road grid.
    """
    size -= 1
    key = keys[size]
    val = vals[size]
    i = 0
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        if c + 3 < size:
            k0 = keys[c]
            k1 = keys[c + 1]
            k2 = keys[c + 2]
            k3 = keys[c + 3]
            ma = c + 1 if k1 < k0 else c
            ka = min(k0, k1)
            mb = c + 3 if k3 < k2 else c + 2
            kb = min(k2, k3)
            m = mb if kb < ka else ma
            mk = min(ka, kb)
        else:
            m = c
            mk = keys[c]
            for q in range(c + 1, size):
                if keys[q] < mk:
                    mk = keys[q]
                    m = q
        if mk >= key:
            break
        keys[i] = mk
        vals[i] = vals[m]
        i = m
    keys[i] = key
    vals[i] = val
    return size
