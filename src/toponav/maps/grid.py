"""Grid geometry and occupancy grids.

One :class:`GridGeometry` owns every world <-> cell conversion. Grids are
indexed ``[row, col]`` with row 0 at the origin: rows grow along the grid's y
axis, columns along its x axis (the ROS image is flipped on read, so that the
lower-left pixel of the image is cell ``[0, 0]``). ``origin`` is the ROS map
YAML origin: the pose ``(x, y, yaw)`` of the lower-left corner of cell
``[0, 0]`` in the map frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle

FREE = np.int8(0)
OCCUPIED = np.int8(100)
UNKNOWN = np.int8(-1)


@dataclass(frozen=True)
class GridGeometry:
    """Resolution, origin and shape of a grid.

    Parameters
    ----------
    resolution
        Cell side [m].
    origin
        ``(x, y, yaw)`` of the lower-left corner of cell ``[0, 0]`` in the map frame.
    shape
        ``(rows, cols)``.

    Examples
    --------
    A 5 cm grid of 20 x 40 cells whose lower-left corner sits at ``(1, 2)``:

    >>> geo = GridGeometry(0.05, (1.0, 2.0, 0.0), (20, 40))
    >>> geo.world_to_cell([1.07, 2.51])  # (row, col)
    array([10,  1])
    >>> geo.cell_to_world([10, 1]).round(3)  # the cell's centre
    array([1.075, 2.525])
    >>> bool(geo.contains_world([3.5, 2.0])), geo.bounds()
    (False, (1.0, 3.0, 2.0, 3.0))

    A rotated origin turns the whole grid about its corner:

    >>> turned = GridGeometry(1.0, (0.0, 0.0, 1.5707963267948966), (2, 3))
    >>> turned.cell_to_world([0, 2]).round(6)  # 2.5 m along the grid's x, which is the map's y
    array([-0.5,  2.5])
    """

    resolution: float
    origin: tuple[float, float, float]
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and np.isfinite(self.resolution)):
            raise ConfigError(f"grid resolution must be positive, got {self.resolution!r}")
        if len(self.origin) != 3:
            raise ConfigError(f"grid origin must be (x, y, yaw), got {self.origin!r}")
        if len(self.shape) != 2 or min(self.shape) < 1:
            raise ConfigError(f"grid shape must be (rows, cols) >= 1, got {self.shape!r}")
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))
        object.__setattr__(self, "resolution", float(self.resolution))

    @property
    def rows(self) -> int:
        return self.shape[0]

    @property
    def cols(self) -> int:
        return self.shape[1]

    @property
    def size(self) -> tuple[float, float]:
        """``(width, height)`` [m] along the grid's own x and y axes."""
        return self.cols * self.resolution, self.rows * self.resolution

    @property
    def rotated(self) -> bool:
        return self.origin[2] != 0.0

    def _to_grid_frame(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = p[..., 0] - self.origin[0]
        y = p[..., 1] - self.origin[1]
        if self.rotated:
            c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
            x, y = c * x + s * y, -s * x + c * y
        return x, y

    def world_to_cell_float(self, p_map) -> np.ndarray:
        """Continuous cell coordinates ``(..., 2)`` as ``(row, col)`` of map points ``(..., 2)``."""
        p = np.asarray(p_map, dtype=np.float64)
        x, y = self._to_grid_frame(p)
        return np.stack([y / self.resolution, x / self.resolution], axis=-1)

    def world_to_cell(self, p_map) -> np.ndarray:
        """Integer cells ``(..., 2)`` ``(row, col)`` holding map points ``(..., 2)`` [m].

        Cells outside the grid are returned as they fall; see :meth:`contains`.
        """
        return np.floor(self.world_to_cell_float(p_map)).astype(np.int64)

    def cell_to_world(self, cells) -> np.ndarray:
        """Map-frame centres ``(..., 2)`` [m] of cells ``(..., 2)`` ``(row, col)``."""
        rc = np.asarray(cells, dtype=np.float64)
        gx = (rc[..., 1] + 0.5) * self.resolution
        gy = (rc[..., 0] + 0.5) * self.resolution
        if self.rotated:
            c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
            gx, gy = c * gx - s * gy, s * gx + c * gy
        return np.stack([gx + self.origin[0], gy + self.origin[1]], axis=-1)

    def subgrid(self, r0: int, c0: int, shape: tuple[int, int]) -> GridGeometry:
        """The geometry of cells ``[r0:r0 + rows, c0:c0 + cols]`` of this grid, in the same map frame."""
        yaw = self.origin[2]
        dx, dy = c0 * self.resolution, r0 * self.resolution
        origin = (self.origin[0] + math.cos(yaw) * dx - math.sin(yaw) * dy,
                  self.origin[1] + math.sin(yaw) * dx + math.cos(yaw) * dy, yaw)  # fmt: skip
        return GridGeometry(self.resolution, origin, (int(shape[0]), int(shape[1])))

    def contains(self, cells) -> np.ndarray:
        """Mask of cells ``(..., 2)`` that lie inside the grid."""
        rc = np.asarray(cells)
        return (rc[..., 0] >= 0) & (rc[..., 0] < self.rows) & (rc[..., 1] >= 0) & (rc[..., 1] < self.cols)

    def contains_world(self, p_map) -> np.ndarray:
        """Mask of map points ``(..., 2)`` that fall inside the grid."""
        return self.contains(self.world_to_cell(p_map))

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m] of the grid's map-frame bounding box."""
        w, h = self.size
        corners = np.array([[0, 0], [w, 0], [0, h], [w, h]], dtype=np.float64)
        c, s = np.cos(self.origin[2]), np.sin(self.origin[2])
        x = self.origin[0] + c * corners[:, 0] - s * corners[:, 1]
        y = self.origin[1] + s * corners[:, 0] + c * corners[:, 1]
        return float(x.min()), float(x.max()), float(y.min()), float(y.max())

    def yaw_to_grid(self, theta_map):
        """Heading [rad] in the map frame -> heading in the grid's own frame."""
        return wrap_angle(np.asarray(theta_map) - self.origin[2])


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """An occupancy grid with ROS semantics.

    Parameters
    ----------
    data
        ``(rows, cols)`` int8: 0 free, 100 occupied, -1 unknown, values in
        between are occupancy percentages (ROS ``scale`` mode).
    geometry
        Where the grid lies in the map frame.
    occupied_thresh
        Values >= ``occupied_thresh * 100`` count as occupied.
    """

    data: np.ndarray
    geometry: GridGeometry
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        d = np.asarray(self.data)
        if d.ndim != 2:
            raise ConfigError(f"occupancy data must be 2-D, got shape {d.shape}")
        if d.shape != self.geometry.shape:
            raise ConfigError(f"occupancy data shape {d.shape} != geometry shape {self.geometry.shape}")
        if d.dtype != np.int8:
            d = d.astype(np.int8)
        d = np.ascontiguousarray(d)
        d.setflags(write=False)
        object.__setattr__(self, "data", d)

    @classmethod
    def from_masks(
        cls,
        occupied: np.ndarray,
        resolution: float,
        origin=(0.0, 0.0, 0.0),
        unknown: np.ndarray | None = None,
    ) -> OccupancyGrid:
        """Build a grid from boolean masks ``[row, col]`` (row 0 at the origin).

        Examples
        --------
        >>> import numpy as np
        >>> occ = np.zeros((3, 4), dtype=bool); occ[:, 0] = True
        >>> unk = np.zeros((3, 4), dtype=bool); unk[:, 3] = True
        >>> grid = OccupancyGrid.from_masks(occ, 0.5, unknown=unk)
        >>> grid.data[0]
        array([100,   0,   0,  -1], dtype=int8)
        >>> grid.is_free([[0.75, 0.25], [1.75, 0.25], [9.0, 9.0]])  # free, unknown, off the grid
        array([ True, False, False])
        """
        occ = np.asarray(occupied, dtype=bool)
        data = np.zeros(occ.shape, dtype=np.int8)
        if unknown is not None:
            data[np.asarray(unknown, dtype=bool)] = UNKNOWN
        data[occ] = OCCUPIED
        return cls(data, GridGeometry(resolution, tuple(origin), occ.shape))

    @property
    def resolution(self) -> float:
        return self.geometry.resolution

    @property
    def shape(self) -> tuple[int, int]:
        return self.geometry.shape

    @cached_property
    def occupied(self) -> np.ndarray:
        """Mask ``(rows, cols)`` of occupied cells."""
        return self.data >= np.int8(round(self.occupied_thresh * 100))

    @cached_property
    def unknown(self) -> np.ndarray:
        """Mask ``(rows, cols)`` of unknown cells."""
        return self.data < 0

    @cached_property
    def free(self) -> np.ndarray:
        """Mask ``(rows, cols)`` of free cells (known and below the free threshold)."""
        return (self.data >= 0) & (self.data <= np.int8(round(self.free_thresh * 100)))

    @cached_property
    def blocked(self) -> np.ndarray:
        """Mask of cells a robot cannot be in: everything not free (unknown counts as blocked)."""
        return ~self.free

    def is_free(self, p_map) -> np.ndarray:
        """Mask of map points ``(..., 2)`` that fall in free cells (outside the grid: False)."""
        cells = self.geometry.world_to_cell(p_map)
        inside = self.geometry.contains(cells)
        out = np.zeros(inside.shape, dtype=bool)
        rc = cells[inside]
        out[inside] = self.free[rc[:, 0], rc[:, 1]]
        return out

    def with_data(self, data: np.ndarray) -> OccupancyGrid:
        """A copy with new cell data on the same geometry."""
        return OccupancyGrid(data, self.geometry, self.occupied_thresh, self.free_thresh, dict(self.meta))

    def cropped(self, margin: int = 0) -> OccupancyGrid:
        """The smallest sub-grid holding every known cell, plus ``margin`` cells; the same map frame."""
        known = np.argwhere(self.data != UNKNOWN)
        if known.size == 0:
            return self
        r0, c0 = np.maximum(known.min(axis=0) - int(margin), 0)
        r1, c1 = np.minimum(known.max(axis=0) + int(margin) + 1, self.shape)
        geo = self.geometry.subgrid(int(r0), int(c0), (int(r1 - r0), int(c1 - c0)))
        return OccupancyGrid(self.data[r0:r1, c0:c1], geo, self.occupied_thresh, self.free_thresh, dict(self.meta))

    def free_cells_world(self) -> np.ndarray:
        """Centres ``(M, 2)`` [m] of every free cell."""
        rc = np.argwhere(self.free)
        return self.geometry.cell_to_world(rc)
