"""Exact raycasting on occupancy grids.

A ray's range is the distance from its origin to the point where it first
enters a solid cell, found by exact cell traversal (Amanatides & Woo) in the
grid's own frame, so grids with a rotated origin work. Conventions:

- a ray whose origin lies in a solid cell has range 0;
- a ray that travels ``max_range`` without a hit, or leaves the grid first,
  has range ``max_range`` (outside the grid nothing is solid; an origin outside
  the grid casts into it);
- cells are half-open like ``floor``: a ray running exactly along a cell
  boundary belongs to the cell above / right of it, and a ray through a cell
  corner passes to the diagonal neighbour;
- a non-finite origin or angle gives NaN.

:class:`Raycaster` keeps the prepared mask for repeated casts (particle
filters, simulated scans); :func:`raycast` is the one-shot form.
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
        self.geometry: GridGeometry = geometry
        x, y, yaw = geometry.origin
        self._ox, self._oy, self._yaw = x, y, yaw
        self._c, self._s = np.cos(yaw), np.sin(yaw)
        self._inv_res = 1.0 / geometry.resolution

    def _to_cells(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map-frame points ``(N, 2)`` [m] -> grid-frame ``(x, y)`` [cells], contiguous."""
        dx = p[:, 0] - self._ox
        dy = p[:, 1] - self._oy
        if self._yaw != 0.0:
            dx, dy = self._c * dx + self._s * dy, -self._s * dx + self._c * dy
        return (
            np.ascontiguousarray(dx * self._inv_res),
            np.ascontiguousarray(dy * self._inv_res),
        )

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
        x, y = self._to_cells(o)
        th = np.ascontiguousarray(a - self._yaw)
        out = np.empty(a.shape[0], dtype=np.float64)
        max_t = r * self._inv_res
        kernel = _k.cast_rays_parallel if _use_threads(out.shape[0]) else _k.cast_rays_serial
        kernel(self.solid, x, y, th, max_t, out)
        return self._to_metres(out, max_t, r)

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
        x, y = self._to_cells(xy)
        th = np.ascontiguousarray(theta - self._yaw)
        if not (beams.flags.c_contiguous and beams.flags.writeable):
            beams = np.array(beams, dtype=np.float64)  # one kernel signature: writable C arrays
        out = np.empty((xy.shape[0], beams.shape[0]), dtype=np.float64)
        max_t = r * self._inv_res
        kernel = _k.cast_fans_parallel if _use_threads(out.size) else _k.cast_fans_serial
        kernel(self.solid, x, y, th, beams, max_t, out)
        return self._to_metres(out, max_t, r)

    def _to_metres(self, t: np.ndarray, max_t: float, r: float) -> np.ndarray:
        no_hit = t >= max_t
        t *= self.geometry.resolution
        t[no_hit] = r  # exactly max_range, untouched by the cell-unit round trip
        return t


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
