"""Numba kernel of the scan grid: cells crossed by each beam, cells where beams end on an obstacle."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def mark_beams(ends, hits, ox, oy, res, n, seen, occupied):  # pragma: no cover - compiled
    """Mark, on an ``(n, n)`` grid with corner ``(ox, oy)`` and cell ``res``, what each beam from (0, 0) saw.

    ``seen`` gets every cell a beam crosses up to its end (or the grid's edge);
    ``occupied`` the end cell of each beam with ``hits`` set. Rows are y, columns x.
    """
    step = 0.5 * res
    for i in range(ends.shape[0]):
        ex, ey = ends[i, 0], ends[i, 1]
        if not (np.isfinite(ex) and np.isfinite(ey)):
            continue
        length = np.hypot(ex, ey)
        k = int(np.ceil(length / step))
        if k < 1:
            k = 1
        dx, dy = ex / k, ey / k
        for j in range(k + 1):
            c = int(np.floor((j * dx - ox) / res))
            r = int(np.floor((j * dy - oy) / res))
            if r < 0 or r >= n or c < 0 or c >= n:
                break
            seen[r, c] = True
        if hits[i]:
            c = int(np.floor((ex - ox) / res))
            r = int(np.floor((ey - oy) / res))
            if 0 <= r < n and 0 <= c < n:
                occupied[r, c] = True
