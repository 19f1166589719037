"""The simulator's ground truth: an occupancy grid with a precomputed clearance field."""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
from scipy import ndimage

from toponav.maps.grid import OccupancyGrid
from toponav.sim import _world_kernels as K


class World:
    """Ground truth the simulated robot lives in.

    Every cell that is not free (occupied or unknown) is *solid*, and so is
    everything outside the grid. Construction precomputes a clearance field so
    that :meth:`clearance` and :meth:`collides` are O(1).

    The field holds, for each cell corner, the exact Euclidean distance [m] to
    the nearest solid cell (a closed square of side ``resolution``).
    :meth:`clearance` starts from ``max_k(V_k - |p - corner_k|)`` over the four
    corners of the cell holding ``p``. Because distance is 1-Lipschitz this is
    never above the true distance from ``p`` to solid space; it is exact at
    the corners and below the truth by at most one cell diagonal
    (``resolution * sqrt(2)``). Where it is below 0.75 m it is replaced by the
    exact distance to the solid squares nearby, so collision checks are exact
    for any disc up to that radius and never let a disc overlap a solid cell.

    Parameters
    ----------
    grid
        The ground-truth occupancy grid (world frame).
    """

    def __init__(self, grid: OccupancyGrid) -> None:
        self.grid = grid
        geom = grid.geometry
        self.resolution = geom.resolution
        solid = np.ascontiguousarray(grid.blocked)
        solid.setflags(write=False)
        self.solid = solid
        rows, cols = solid.shape
        # A corner is solid when any of its (up to four) cells is, or it lies on the border.
        vs = np.ones((rows + 1, cols + 1), dtype=bool)
        inner = solid[:-1, :-1] | solid[1:, :-1] | solid[:-1, 1:] | solid[1:, 1:]
        vs[1:-1, 1:-1] = inner
        if vs.all():
            vdist = np.zeros(vs.shape)
        else:
            vdist = ndimage.distance_transform_edt(~vs) * self.resolution
        self._vdist = np.ascontiguousarray(vdist, dtype=np.float64)
        self._vdist.setflags(write=False)
        self._ox, self._oy, yaw = geom.origin
        self._c, self._s = math.cos(yaw), math.sin(yaw)

    @property
    def vertex_distance(self) -> np.ndarray:
        """``(rows + 1, cols + 1)`` distance [m] from each cell corner to the nearest solid cell."""
        return self._vdist

    def clearance(self, xy) -> float | np.ndarray:
        """Distance [m] from world points to solid space (exact below 0.75 m, a lower bound beyond).

        Parameters
        ----------
        xy
            ``(2,)`` point or ``(N, 2)`` points in the world frame [m].

        Returns
        -------
        float or ``(N,)`` array; 0 inside solid cells and outside the grid.
        """
        p = np.asarray(xy, dtype=np.float64)
        if p.shape == (2,):
            return K.clearance_at(
                self._vdist, self.solid, self.resolution, self._ox, self._oy, self._c, self._s, float(p[0]), float(p[1])
            )
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"expected a point (2,) or points (N, 2), got shape {p.shape}")
        return K.clearance_many(
            self._vdist, self.solid, self.resolution, self._ox, self._oy, self._c, self._s, np.ascontiguousarray(p)
        )

    def clearance_xy(self, x: float, y: float) -> float:
        """:meth:`clearance` of one point given as two floats (no array overhead)."""
        return K.clearance_at(self._vdist, self.solid, self.resolution, self._ox, self._oy, self._c, self._s, x, y)

    def collides(self, xy, radius: float) -> bool | np.ndarray:
        """Whether a disc of ``radius`` [m] centred at ``xy`` may touch solid space.

        ``xy`` is ``(2,)`` (returns bool) or ``(N, 2)`` (returns ``(N,)`` bool).
        Exact for radii up to 0.75 m; see the class docstring.
        """
        c = self.clearance(xy)
        if isinstance(c, np.ndarray):
            return c < radius
        return bool(c < radius)

    def arc_clear(self, pose, v: float, w: float, dt: float, radius: float, spacing: float) -> bool:
        """Whether a disc stays clear along the unicycle arc from ``pose`` at ``(v, w)`` for ``dt``.

        Checked at the end and at intermediate points at most ``spacing`` [m] apart.
        """
        return K.arc_clear(
            self._vdist,
            self.solid,
            self.resolution,
            self._ox,
            self._oy,
            self._c,
            self._s,
            float(pose[0]),
            float(pose[1]),
            float(pose[2]),
            float(v),
            float(w),
            float(dt),
            float(radius),
            float(spacing),
        )

    def cell_clearance(self) -> np.ndarray:
        """``(rows, cols)`` clearance [m] at every cell centre (the bound of :meth:`clearance`)."""
        v = self._vdist
        corners = np.maximum(np.maximum(v[:-1, :-1], v[1:, :-1]), np.maximum(v[:-1, 1:], v[1:, 1:]))
        return np.maximum(corners - self.resolution * math.sqrt(0.5), 0.0)

    def free_space(self, radius: float) -> np.ndarray:
        """``(rows, cols)`` mask of cells whose centre a disc of ``radius`` [m] may occupy."""
        return self.cell_clearance() >= radius

    @cached_property
    def raycaster(self):
        """A :class:`toponav.maps.raycast.Raycaster` on the solid cells, built on first use."""
        from toponav.maps.raycast import Raycaster

        return Raycaster(self.grid, solid=self.solid)
