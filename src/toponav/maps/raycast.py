"""Exact raycasting on occupancy grids.

A ray's range is the distance from its origin to the point where it first
enters a solid cell, found by exact cell traversal in the grid's own frame, so
grids with a rotated origin work. The traversal visits the cells an
Amanatides & Woo traversal visits, one grid line at a time on bit-packed
copies of the mask (see :mod:`toponav.maps._raycast_kernels`). Conventions:

- a ray whose origin lies in a solid cell has range 0;
- a ray that travels ``max_range`` without a hit, or leaves the grid first,
  has range ``max_range`` (outside the grid nothing is solid; an origin outside
  the grid casts into it);
- cells are half-open like ``floor``: a ray running exactly along a cell
  boundary belongs to the cell above / right of it, and a ray through a cell
  corner passes to the diagonal neighbour;
- a non-finite origin or angle gives NaN.

:class:`Raycaster` builds the mask's line tables once (bit-packed rows and
columns and their 8-line bands: about 30 % of the mask's bytes, some 4 ms per
million cells) and keeps them for repeated casts (particle filters, simulated
scans); :func:`raycast` is the one-shot form, tables included.
"""

from __future__ import annotations

import numba
import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose
from toponav.maps import _raycast_kernels as _k
from toponav.maps.grid import GridGeometry, OccupancyGrid

# Below this many rays, thread start-up costs more than it saves.
PARALLEL_MIN_RAYS = 4096


def _check_max_range(max_range) -> float:
    r = float(max_range)
    if not (r > 0.0 and np.isfinite(r)):
        raise ConfigError(f"max_range must be positive and finite [m], got {max_range!r}")
    return r


def _c_array(a: np.ndarray) -> np.ndarray:
    """``a`` as a writable C-contiguous float64 array (one kernel signature), copied only if needed."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


def _use_threads(n_rays: int) -> bool:
    return n_rays >= PARALLEL_MIN_RAYS and numba.get_num_threads() > 1


class Raycaster:
    """Raycasting against a fixed solid mask.

    Parameters
    ----------
    grid
        The occupancy grid; its geometry places the mask in the map frame.
    solid
        Optional ``(rows, cols)`` bool mask ``[row, col]`` of cells that stop a
        ray; default ``grid.blocked`` (occupied or unknown).
    """

    def __init__(self, grid: OccupancyGrid, solid: np.ndarray | None = None) -> None:
        mask = grid.blocked if solid is None else solid
        self._init(mask, grid.geometry)

    @classmethod
    def from_mask(cls, solid: np.ndarray, geometry: GridGeometry) -> Raycaster:
        """A raycaster for a bool mask ``solid`` ``(rows, cols)`` placed by ``geometry``."""
        self = cls.__new__(cls)
        self._init(solid, geometry)
        return self

    def _init(self, solid, geometry: GridGeometry) -> None:
        m = np.asarray(solid)
        if m.shape != geometry.shape:
            raise ConfigError(f"solid mask shape {m.shape} != grid shape {geometry.shape}")
        # A private copy: later edits of the caller's mask must not leak in.
        m = np.array(m != 0, dtype=np.uint8, order="C")
        self.solid: np.ndarray = m
        """``(rows, cols)`` C-contiguous uint8, 1 where a cell stops a ray."""
        # Bit-packed rows (for rays running mostly along x), columns (along y), their bands.
        self._tab, self._offs = _k.build_tables(m)
        self.geometry: GridGeometry = geometry
        x, y, yaw = geometry.origin
        self._ox, self._oy, self._yaw = x, y, yaw
        self._c, self._s = np.cos(yaw), np.sin(yaw)

    def _frame(self) -> tuple[float, ...]:
        """The grid origin as the kernels take it (see :mod:`toponav.maps._raycast_kernels`)."""
        res = float(self.geometry.resolution)
        return (float(self._ox), float(self._oy), float(self._c), float(self._s), float(self._yaw), res, 1.0 / res)

    def cast(self, origins, angles, max_range: float) -> np.ndarray:
        """Ranges of rays from map-frame origins along map-frame headings.

        Parameters
        ----------
        origins
            ``(N, 2)`` ray origins [m] in the map frame, or ``(2,)`` for one origin
            shared by every angle.
        angles
            ``(N,)`` ray headings [rad] in the map frame.
        max_range
            Longest range [m]; rays without a hit return it.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` float64 ranges [m] in ``[0, max_range]``.
        """
        r = _check_max_range(max_range)
        o = np.asarray(origins, dtype=np.float64)
        a = np.asarray(angles, dtype=np.float64)
        if a.ndim == 0:
            a = a.reshape(1)
        if a.ndim != 1:
            raise ConfigError(f"angles must be (N,), got shape {a.shape}")
        if o.shape == (2,):
            return self._fans(o.reshape(1, 2), np.zeros(1), a, r).reshape(-1)
        if o.ndim != 2 or o.shape[1] != 2 or o.shape[0] != a.shape[0]:
            raise ConfigError(f"origins must be (2,) or (N, 2) with N = {a.shape[0]}, got shape {o.shape}")
        out = np.empty(a.shape[0], dtype=np.float64)
        kernel = _k.cast_rays_parallel if _use_threads(out.shape[0]) else _k.cast_rays_serial
        kernel(*self._tables(), self._frame(), _c_array(o), _c_array(a), r, out)
        return out

    def cast_poses(self, poses, beam_angles, max_range: float, T_base_laser=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Simulated scans: every beam from every pose.

        Parameters
        ----------
        poses
            ``(P, 3)`` (or ``(3,)``) robot poses ``T_map_base`` ``(x, y, theta)`` [m, rad].
        beam_angles
            ``(B,)`` beam headings [rad] in the laser frame.
        max_range
            Longest range [m]; beams without a hit return it.
        T_base_laser
            ``(3,)`` pose of the laser in ``base_link``.

        Returns
        -------
        numpy.ndarray
            ``(P, B)`` float64 ranges [m] (``(B,)`` for one pose ``(3,)``).
        """
        r = _check_max_range(max_range)
        p = np.asarray(poses, dtype=np.float64)
        single = p.ndim == 1
        p = np.atleast_2d(p)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ConfigError(f"poses must be (3,) or (P, 3), got shape {np.shape(poses)}")
        b = np.asarray(beam_angles, dtype=np.float64)
        if b.ndim != 1:
            raise ConfigError(f"beam_angles must be (B,), got shape {b.shape}")
        t_bl = np.asarray(T_base_laser, dtype=np.float64)
        if t_bl.shape != (3,):
            raise ConfigError(f"T_base_laser must be (3,), got shape {t_bl.shape}")
        if np.any(t_bl != 0.0):
            p = compose(p, t_bl)
        out = self._fans(p[:, :2], p[:, 2], b, r)
        return out[0] if single else out

    def _fans(self, xy: np.ndarray, theta: np.ndarray, beams: np.ndarray, r: float) -> np.ndarray:
        out = np.empty((xy.shape[0], beams.shape[0]), dtype=np.float64)
        kernel = _k.cast_fans_parallel if _use_threads(out.size) else _k.cast_fans_serial
        kernel(*self._tables(), self._frame(), _c_array(xy), _c_array(theta), _c_array(beams), r, out)
        return out

    def _tables(self) -> tuple:
        """``(tab, offs, rows, cols)``: the line tables and the mask's shape, as the kernels take them."""
        return self._tab, self._offs, *self.solid.shape


def raycast(grid: OccupancyGrid, origins, angles, max_range: float, *, solid: np.ndarray | None = None):
    """Ranges [m] of rays cast on ``grid``.

    Parameters
    ----------
    grid
        The occupancy grid.
    origins
        ``(N, 2)`` ray origins [m] in the map frame, or ``(2,)`` for one origin.
    angles
        ``(N,)`` ray headings [rad] in the map frame.
    max_range
        Longest range [m]; rays without a hit (or leaving the grid) return it.
    solid
        ``(rows, cols)`` bool mask ``[row, col]`` of cells that stop a ray;
        default ``grid.blocked`` (occupied or unknown).

    Returns
    -------
    numpy.ndarray
        ``(N,)`` float64 ranges [m]; 0 for a ray starting in a solid cell.
    """
    return Raycaster(grid, solid).cast(origins, angles, max_range)
