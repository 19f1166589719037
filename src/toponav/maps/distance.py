"""Euclidean distance fields and the likelihood field of a grid.

:func:`distance_field` is the exact Euclidean distance transform of a mask,
in metres between cell centres. OpenCV's ``distanceTransform`` with
``DIST_L2`` / ``DIST_MASK_PRECISE`` is exact (Felzenszwalb-Huttenlocher) and
about twenty times faster than ``scipy.ndimage.distance_transform_edt``, but
returns float32; the squared distance between two cell centres is an
integer, so rounding the squared float32 result recovers the exact float64
distance wherever that integer is below 2**22 (distances under 2048 cells).
Beyond that the SciPy transform is used.

:class:`LikelihoodField` is the distance-to-nearest-obstacle map of an
:class:`~toponav.maps.grid.OccupancyGrid`, clipped at ``max_dist`` as in
AMCL's ``laser_likelihood_max_dist``: occupied cells are the obstacles,
unknown cells are not.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError
from toponav.maps._distance_kernels import clipped_sq_distance, exact_from_float32, lookup_f32
from toponav.maps.grid import GridGeometry, OccupancyGrid

# Below this distance [cells] the rounded squared float32 distance is
# unambiguous: half an ulp of a float32 d < 2048 is at most 2**-14, an error
# of at most 2 * 2048 * 2**-14 = 0.25 on d**2 (and OpenCV's d**2 itself is an
# exact float32 integer below 2**24).
_EXACT_CELLS = 2048.0

# Up to this clip radius [cells] the likelihood field uses the clipped
# transform of ``clipped_sq_distance`` (exact, small integers throughout):
# about three times faster than OpenCV's exact transform on one thread at
# AMCL's 2 m on 5 cm cells (k = 40). Beyond it (where its table of the
# k**2 + 2 possible distances grows large), OpenCV's transform.
_CLIPPED_MAX_CELLS = 256


def _check_mask(mask) -> np.ndarray:
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D (rows, cols), got shape {m.shape}")
    return m


def _distance_cells_f32(m: np.ndarray) -> np.ndarray:
    """Correctly rounded float32 distance [cells] to the nearest True cell; needs one True cell."""
    # distanceTransform measures to the nearest zero pixel.
    src = np.ascontiguousarray((~m).astype(np.uint8))
    return cv2.distanceTransform(src, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def distance_field(mask, resolution: float) -> np.ndarray:
    """Distance [m] from every cell centre to the nearest True cell centre.

    Parameters
    ----------
    mask
        ``(rows, cols)`` bool: the targets (obstacles).
    resolution
        Cell side [m].

    Returns
    -------
    numpy.ndarray
        ``(rows, cols)`` float64 [m]; 0 on True cells, ``+inf`` everywhere
        when the mask holds no True cell.
    """
    m = _check_mask(mask)
    if not (resolution > 0 and np.isfinite(resolution)):
        raise ConfigError(f"resolution must be a positive number, got {resolution!r}")
    if m.size == 0:
        return np.zeros(m.shape, dtype=np.float64)
    if not m.any():
        return np.full(m.shape, np.inf, dtype=np.float64)
    d32 = _distance_cells_f32(m)
    if float(d32.max()) < _EXACT_CELLS:
        return exact_from_float32(d32, float(resolution), np.empty(m.shape, dtype=np.float64))
    d = ndimage.distance_transform_edt(~m)
    d *= float(resolution)
    return d


def _clip_cells(max_dist: float, resolution: float) -> int:
    """Smallest ``k`` [cells] with ``k * resolution >= max_dist``."""
    k = max(1, int(np.ceil(max_dist / resolution)))
    while k * resolution < max_dist:
        k += 1
    return k


def _clipped_field(occ: np.ndarray, k: int, resolution: float, max_dist: float) -> np.ndarray:
    """float32 distance [m] to the nearest True cell of ``occ``, clipped at ``max_dist`` (``k`` cells or more)."""
    d2 = clipped_sq_distance(np.ascontiguousarray(occ), k, np.empty(occ.shape, dtype=np.int32))
    # Squared distances are integers: one table of the k**2 + 1 exact values, then max_dist.
    lut = np.minimum(np.sqrt(np.arange(k * k + 2, dtype=np.float64)) * resolution, max_dist)
    lut[-1] = max_dist
    return lookup_f32(d2, lut.astype(np.float32), np.empty(occ.shape, dtype=np.float32))


class LikelihoodField:
    """Distance from each cell to the nearest occupied cell, clipped at ``max_dist``.

    Parameters
    ----------
    grid
        The map; its occupied cells are the obstacles (unknown cells are not).
    max_dist
        Clip distance [m] (AMCL's ``laser_likelihood_max_dist``).

    Attributes
    ----------
    geometry : GridGeometry
        The grid's geometry.
    dist : numpy.ndarray
        ``(rows, cols)`` float32, C-contiguous, read-only: distance [m] in
        ``[0, max_dist]``.
    max_dist : float
        The clip distance [m]; also the distance reported off the map.
    """

    def __init__(self, grid: OccupancyGrid, max_dist: float = 2.0) -> None:
        if not (max_dist > 0 and np.isfinite(max_dist)):
            raise ConfigError(f"max_dist must be a positive number, got {max_dist!r}")
        self.geometry: GridGeometry = grid.geometry
        self.max_dist = float(max_dist)
        occ = _check_mask(grid.occupied)
        k = _clip_cells(self.max_dist, grid.resolution)
        if occ.any() and k <= _CLIPPED_MAX_CELLS:
            dist = _clipped_field(occ, k, grid.resolution, self.max_dist)
        elif occ.any():
            # float32 throughout: the correctly rounded cell distance times the
            # resolution is within one float32 ulp of the exact distance.
            d32 = _distance_cells_f32(occ)
            d32 *= np.float32(grid.resolution)
            dist = np.minimum(d32, np.float32(self.max_dist))
        else:
            dist = np.full(occ.shape, self.max_dist, dtype=np.float32)
        dist = np.ascontiguousarray(dist, dtype=np.float32)
        dist.setflags(write=False)
        self.dist: np.ndarray = dist

    @property
    def shape(self) -> tuple[int, int]:
        return self.geometry.shape

    def distance_at(self, p_map) -> np.ndarray:
        """Clipped obstacle distance [m] at map points ``(..., 2)``; ``max_dist`` off the map."""
        cells = self.geometry.world_to_cell(p_map)
        inside = self.geometry.contains(cells)
        out = np.full(inside.shape, self.max_dist, dtype=np.float64)
        rc = cells[inside]
        out[inside] = self.dist[rc[:, 0], rc[:, 1]]
        return out
