"""A* on occupancy grids, on an inflated cost map (Nav2-style inflation).

:func:`inflate` turns an :class:`~toponav.maps.grid.OccupancyGrid` into a cost
map: cells closer than the robot radius to a blocked cell (anything not free,
so unknown space blocks) are lethal (``inf``); beyond that the cost decays
exponentially to 1 at ``inflation_radius``, which keeps paths off the walls.
:func:`astar_grid` searches any such cost grid; :class:`GridPlanner` plans
between map-frame points on one occupancy grid.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError, NoRoute
from toponav.maps.grid import OccupancyGrid
from toponav.planning import _grid_kernels as K


def clearance(grid: OccupancyGrid) -> np.ndarray:
    """Distance [m] from each cell centre to the nearest blocked cell's edge, ``(rows, cols)``.

    It is the distance between cell centres less half a cell, so a free cell
    beside a wall has clearance ``resolution / 2``; blocked cells have 0. A
    grid without blocked cells has ``inf`` everywhere.
    """
    blocked = grid.blocked
    if not blocked.any():
        return np.full(grid.shape, np.inf)
    d = ndimage.distance_transform_edt(~blocked) * grid.resolution
    return np.where(blocked, 0.0, d - 0.5 * grid.resolution)


def inflate(
    grid: OccupancyGrid,
    robot_radius: float,
    *,
    inflation_radius: float | None = None,
    cost_scaling: float = 3.0,
    weight: float = 3.0,
    narrow_margin: float = 0.0,
    narrow_cost: float = 0.0,
) -> np.ndarray:
    """Cost map ``(rows, cols)`` float64 for :func:`astar_grid`.

    Parameters
    ----------
    robot_radius
        Radius [m] of the robot: cells with clearance below it are lethal (``inf``).
    inflation_radius
        Clearance [m] beyond which a cell costs 1; defaults to ``robot_radius + 0.4``.
    cost_scaling
        Decay rate [1/m] of the extra cost, as in Nav2's inflation layer.
    weight
        Extra cost at the edge of the lethal zone: a cell with clearance
        ``d`` in ``[robot_radius, inflation_radius]`` costs
        ``1 + weight * exp(-cost_scaling * (d - robot_radius))``.
    narrow_margin, narrow_cost
        Cells with clearance below ``robot_radius + narrow_margin`` cost
        ``narrow_cost`` more: a gap barely wider than the robot, which it can
        pass only slowly and with centimetres to spare (or not at all, when
        the map is a few centimetres off), is taken only when the way round
        is that much longer.
    """
    if inflation_radius is None:
        inflation_radius = robot_radius + 0.4
    if not (robot_radius >= 0 and np.isfinite(robot_radius)):
        raise ConfigError(f"robot_radius must be >= 0, got {robot_radius!r}")
    if not (inflation_radius >= robot_radius and np.isfinite(inflation_radius)):
        raise ConfigError(
            f"inflation_radius must be >= robot_radius ({robot_radius}), got {inflation_radius!r}"
        )
    if not cost_scaling > 0:
        raise ConfigError(f"cost_scaling must be positive, got {cost_scaling!r}")
    if not (weight >= 0 and np.isfinite(weight)):
        raise ConfigError(f"weight must be >= 0, got {weight!r}")
    if not (narrow_margin >= 0 and np.isfinite(narrow_margin) and narrow_cost >= 0 and np.isfinite(narrow_cost)):
        raise ConfigError(f"narrow_margin and narrow_cost must be >= 0, got {narrow_margin!r}, {narrow_cost!r}")
    d = clearance(grid)
    cost = np.ones(grid.shape, dtype=np.float64)
    near = d <= inflation_radius
    cost[near] += weight * np.exp(-cost_scaling * (d[near] - robot_radius))
    if narrow_cost > 0.0 and narrow_margin > 0.0:
        cost[d < robot_radius + narrow_margin] += narrow_cost
    cost[(d < robot_radius) | grid.blocked] = np.inf
    return cost


def _check_cost(cost) -> tuple[np.ndarray, float]:
    c = np.ascontiguousarray(cost, dtype=np.float64)
    if c.ndim != 2 or min(c.shape) < 1:
        raise ConfigError(f"the cost grid must be 2-D (rows, cols), got shape {c.shape}")
    lo = float(c.min())  # NaN if any NaN; <= 0 if any cell is; inf only if every cell is lethal
    if not lo > 0.0:
        raise ConfigError(f"grid costs must be positive (inf for lethal cells), found {lo!r}")
    return c, lo if np.isfinite(lo) else 0.0


class _Workspace:
    """Reusable A* work arrays for one grid size (reset by each search to their initial state)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.g = np.full(n, np.inf)
        self.closed = np.zeros(n, dtype=np.bool_)
        self.touched = np.empty(n, dtype=np.int32)
        self.lock = threading.Lock()


_local = threading.local()


def _workspace(n: int) -> _Workspace:
    # One per thread, for the most recent grid size only (bounds the memory held).
    ws = getattr(_local, "ws", None)
    if ws is None or ws.n != n:
        ws = _local.ws = _Workspace(n)
    return ws


def _search(
    cost: np.ndarray, hmin: float, start, goal, corner_cutting: bool, ws: _Workspace | None = None
) -> np.ndarray:
    rows, cols = cost.shape
    cells = []
    for name, rc in (("start", start), ("goal", goal)):
        r, c = (int(v) for v in np.asarray(rc).reshape(-1)[:2])
        if not (0 <= r < rows and 0 <= c < cols):
            raise NoRoute(f"{name} cell ({r}, {c}) is outside the {rows} x {cols} grid")
        if cost[r, c] == np.inf:
            raise NoRoute(f"{name} cell ({r}, {c}) is lethal")
        cells.append((r, c))
    (sr, sc), (gr, gc) = cells
    if cost.size >= np.iinfo(np.int32).max:
        raise ConfigError(f"the grid is too large ({cost.size} cells)")
    ws = ws or _workspace(cost.size)
    with ws.lock:
        path, _expanded = K.astar_flat(
            cost.reshape(-1), rows, cols, sr * cols + sc, gr * cols + gc, hmin, corner_cutting,
            ws.g, ws.closed, ws.touched,
        )  # fmt: skip
    if len(path) == 0:
        raise NoRoute(
            f"no path from cell ({sr}, {sc}) to cell ({gr}, {gc}):"
            " they are not connected through non-lethal cells"
        )
    return path


def astar_grid(passable_cost, start, goal, *, corner_cutting: bool = True) -> np.ndarray:
    """Cheapest 8-connected path on a cost grid.

    Parameters
    ----------
    passable_cost
        ``(rows, cols)`` positive cell costs, ``inf`` for lethal cells. A move
        between neighbours costs its length in cells (1 or sqrt(2)) times the
        mean of the two cells' costs.
    start, goal
        ``(2,)`` ``(row, col)`` cells.
    corner_cutting
        Allow a diagonal move when one of the two cells beside it is lethal
        (as pyastar2d and Nav2's planners do). On an inflated cost map this
        is harmless; on a raw grid with one-cell diagonal walls pass False,
        or the path slips through the wall's staircase.

    Returns
    -------
    np.ndarray
        ``(K, 2)`` int64 ``(row, col)`` cells from ``start`` to ``goal``, both
        included; its cost (:func:`path_cost`) is optimal to within a
        relative ``1e-9`` (the search's tie-breaking, see ``_grid_kernels``).

    Raises
    ------
    NoRoute
        When start or goal is lethal or outside the grid, or they are not connected.
    ConfigError
        When the grid is not 2-D or holds NaN or non-positive costs.
    """
    cost, hmin = _check_cost(passable_cost)
    return _search(cost, hmin, start, goal, corner_cutting)


def path_cost(passable_cost, cells) -> float:
    """Cost of a cell path ``(K, 2)`` under the move model of :func:`astar_grid`."""
    c = np.asarray(passable_cost, dtype=np.float64)
    p = np.asarray(cells, dtype=np.int64)
    if len(p) < 2:
        return 0.0
    cc = c[p[:, 0], p[:, 1]]
    step = np.hypot(*np.diff(p, axis=0).T)
    return float(np.sum(step * 0.5 * (cc[:-1] + cc[1:])))


@dataclass(frozen=True)
class GridPlannerConfig:
    """Parameters of :class:`GridPlanner`.

    Parameters
    ----------
    inflation_radius
        Clearance [m] beyond which cells cost 1; None means ``robot_radius + 0.4``.
    cost_scaling
        Decay rate [1/m] of the inflation cost (Nav2 ``cost_scaling_factor``).
    weight
        Extra cost at the edge of the lethal zone (see :func:`inflate`).
    snap_radius
        A start or goal in a lethal cell moves to the nearest non-lethal cell
        within this distance [m].
    narrow_margin, narrow_cost
        Extra cost of cells with clearance below the robot radius plus
        ``narrow_margin`` [m] (see :func:`inflate`); 0 adds none.
    corner_cutting
        Allow diagonal moves past a lethal edge neighbour (see :func:`astar_grid`);
        safe here because lethal zones are inflated by the robot radius.
    """

    inflation_radius: float | None = None
    cost_scaling: float = 3.0
    weight: float = 3.0
    snap_radius: float = 0.5
    corner_cutting: bool = True
    narrow_margin: float = 0.0
    narrow_cost: float = 0.0

    def __post_init__(self) -> None:
        if self.inflation_radius is not None and not (
            self.inflation_radius >= 0 and np.isfinite(self.inflation_radius)
        ):
            raise ConfigError(f"inflation_radius must be >= 0, got {self.inflation_radius!r}")
        if not self.cost_scaling > 0:
            raise ConfigError(f"cost_scaling must be positive, got {self.cost_scaling!r}")
        if not (self.weight >= 0 and np.isfinite(self.weight)):
            raise ConfigError(f"weight must be >= 0, got {self.weight!r}")
        if not (self.snap_radius >= 0 and np.isfinite(self.snap_radius)):
            raise ConfigError(f"snap_radius must be >= 0, got {self.snap_radius!r}")


class GridPlanner:
    """A* between map-frame points on an inflated occupancy grid.

    Parameters
    ----------
    grid
        The occupancy grid (map frame).
    robot_radius
        Robot radius [m]: cells closer than this to a blocked cell are lethal.
    config
        Inflation and snapping parameters.

    The cost map is built once, in the constructor (:attr:`costmap`).
    """

    def __init__(
        self, grid: OccupancyGrid, robot_radius: float, config: GridPlannerConfig | None = None
    ) -> None:
        self.grid = grid
        self.robot_radius = float(robot_radius)
        self.config = config or GridPlannerConfig()
        infl = self.config.inflation_radius
        if infl is None:
            infl = self.robot_radius + 0.4
        self._inflation = max(infl, self.robot_radius)
        self._marked = np.zeros(grid.shape, dtype=bool)
        self._penalties: list[tuple[np.ndarray, float, float]] = []
        self._build_costmap(grid)
        self._prior_lethal = np.isinf(self.costmap)
        self._prior_lethal.setflags(write=False)
        self._components: np.ndarray | None = None
        self._hmin = _check_cost(self.costmap)[1]
        self._ws = _Workspace(self.costmap.size)

    def _build_costmap(self, grid: OccupancyGrid) -> None:
        self.costmap = inflate(
            grid, self.robot_radius, inflation_radius=self._inflation,
            cost_scaling=self.config.cost_scaling, weight=self.config.weight,
            narrow_margin=self.config.narrow_margin, narrow_cost=self.config.narrow_cost,
        )  # fmt: skip
        self.costmap.setflags(write=False)
        self._base_costmap = self.costmap
        for xy, radius, extra in self._penalties:
            self._apply_penalty(xy, radius, extra)

    def mark_obstacles(self, points_xy) -> int:
        """Add obstacles the robot has seen and the map lacks: the cells holding the map points
        ``(K, 2)`` [m] become occupied for planning (inflated like the map's own), so that the
        next plans go round furniture the map does not show (the cost map is rebuilt, penalties
        kept); :meth:`clear_marks` forgets the marks. Returns the number of new cells."""
        geo = self.grid.geometry
        p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        rc = geo.world_to_cell(p[np.all(np.isfinite(p), axis=1)])
        rc = rc[geo.contains(rc)]
        new = rc[~self._marked[rc[:, 0], rc[:, 1]]] if len(rc) else rc
        if len(new) == 0:
            return 0
        self._marked[new[:, 0], new[:, 1]] = True
        self._rebuild()
        return int(len(np.unique(new, axis=0)))

    def clear_marks(self) -> None:
        """Forget every obstacle of :meth:`mark_obstacles`."""
        if self._marked.any():
            self._marked[:] = False
            self._rebuild()

    def _rebuild(self) -> None:
        data = self.grid.data.copy()
        data[self._marked] = 100
        self._build_costmap(self.grid.with_data(data))

    def add_penalty(self, xy, radius: float, extra: float) -> None:
        """Make the passable cells within ``radius`` [m] of map point ``xy`` cost ``extra`` more.

        A navigator marks a place it could not get through (a gap the map shows
        wider than it is, furniture on the way) so that its next plans take
        another way if one exists; the cells stay passable, so a route that
        has no other way still goes there. :meth:`clear_penalties` undoes it.
        """
        if not (radius > 0 and np.isfinite(radius) and extra >= 0 and np.isfinite(extra)):
            raise ConfigError(f"a penalty needs radius > 0 and extra >= 0, got {radius!r}, {extra!r}")
        p = np.asarray(xy, dtype=np.float64).reshape(-1)[:2].copy()
        self._penalties.append((p, float(radius), float(extra)))
        self._apply_penalty(p, float(radius), float(extra))

    def _apply_penalty(self, p: np.ndarray, radius: float, extra: float) -> None:
        geo = self.grid.geometry
        rc = geo.world_to_cell(p)
        k = int(np.ceil(radius / geo.resolution)) + 1
        r0, r1 = max(int(rc[0]) - k, 0), min(int(rc[0]) + k + 1, geo.rows)
        c0, c1 = max(int(rc[1]) - k, 0), min(int(rc[1]) + k + 1, geo.cols)
        if r0 >= r1 or c0 >= c1:
            return
        rr, cc = np.mgrid[r0:r1, c0:c1]
        centres = geo.cell_to_world(np.stack([rr.ravel(), cc.ravel()], axis=-1)).reshape(rr.shape + (2,))
        inside = np.hypot(*(centres - p).transpose(2, 0, 1)) <= radius
        cost = self.costmap.copy()
        window = cost[r0:r1, c0:c1]
        window[inside & np.isfinite(window)] += extra
        cost.setflags(write=False)
        self.costmap = cost

    def clear_penalties(self) -> None:
        """Drop every penalty of :meth:`add_penalty`."""
        self._penalties.clear()
        self.costmap = self._base_costmap

    @property
    def has_marks(self) -> bool:
        """Whether obstacles of :meth:`mark_obstacles` are in the cost map."""
        return bool(self._marked.any())

    def connected(self, a_xy, b_xy) -> bool:
        """Whether the map itself (without marks or penalties) connects two map points: they snap
        to cells of one connected region of non-lethal cells."""
        if self._components is None:
            # 8-connected, as the search moves.
            self._components = ndimage.label(~self._prior_lethal, structure=np.ones((3, 3), dtype=bool))[0]
        try:
            a, b = self.snap(a_xy), self.snap(b_xy)
        except NoRoute:
            return False
        return bool(self._components[a] == self._components[b])

    @property
    def lethal(self) -> np.ndarray:
        """Mask ``(rows, cols)`` of cells the robot's centre may not enter."""
        return np.isinf(self.costmap)

    def snap(self, xy, what: str = "point", radius: float | None = None) -> tuple[int, int]:
        """The cell for map point ``xy``: its own, or the nearest non-lethal cell within ``radius``
        [m] (default ``snap_radius``).

        Raises
        ------
        NoRoute
            When no non-lethal cell lies within ``snap_radius``.
        """
        geo = self.grid.geometry
        p = np.asarray(xy, dtype=np.float64).reshape(-1)[:2]
        rc = geo.world_to_cell(p)
        r, c = int(rc[0]), int(rc[1])
        if geo.contains(rc) and np.isfinite(self.costmap[r, c]):
            return r, c
        snap_radius = self.config.snap_radius if radius is None else float(radius)
        k = int(np.ceil(snap_radius / geo.resolution)) + 1
        r0, r1 = max(r - k, 0), min(r + k + 1, geo.rows)
        c0, c1 = max(c - k, 0), min(c + k + 1, geo.cols)
        if r0 < r1 and c0 < c1:
            rr, cc = np.mgrid[r0:r1, c0:c1]
            cand = np.stack([rr.ravel(), cc.ravel()], axis=-1)
            ok = np.isfinite(self.costmap[cand[:, 0], cand[:, 1]])
            cand = cand[ok]
            if len(cand):
                d = np.hypot(*(geo.cell_to_world(cand) - p).T)
                i = int(np.argmin(d))
                if d[i] <= snap_radius:
                    return int(cand[i, 0]), int(cand[i, 1])
        where = "outside the map" if not geo.contains(rc) else "in an obstacle or too close to one"
        raise NoRoute(
            f"{what} ({p[0]:.2f}, {p[1]:.2f}) is {where}, and no cell the robot (radius "
            f"{self.robot_radius:.2f} m) fits in lies within {snap_radius:.2f} m of it"
        )

    def plan_cells(self, start_xy, goal_xy, start_snap: float | None = None) -> np.ndarray:
        """Cells ``(K, 2)`` ``(row, col)`` of the cheapest path between two map points; the start
        snaps within ``start_snap`` [m] (default ``snap_radius``)."""
        s = self.snap(start_xy, "start", start_snap)
        g = self.snap(goal_xy, "goal")
        try:
            return _search(self.costmap, self._hmin, s, g, self.config.corner_cutting, self._ws)
        except NoRoute:
            sp = np.asarray(start_xy, dtype=np.float64).reshape(-1)
            gp = np.asarray(goal_xy, dtype=np.float64).reshape(-1)
            raise NoRoute(
                f"no path from ({sp[0]:.2f}, {sp[1]:.2f}) to ({gp[0]:.2f}, {gp[1]:.2f}): no corridor wide"
                f" enough for the robot (radius {self.robot_radius:.2f} m) connects them"
            ) from None

    def plan(self, start_xy, goal_xy, start_snap: float | None = None) -> np.ndarray:
        """Cheapest path between two map-frame points.

        Parameters
        ----------
        start_xy, goal_xy
            ``(2,)`` points [m] in the map frame.
        start_snap
            How far [m] the start may move to a cell the robot fits in (default
            ``snap_radius``): a robot whose estimate sits in inflated space
            beside a wall is still somewhere it fits.

        Returns
        -------
        np.ndarray
            ``(M, 2)`` path [m] in the map frame, ``M >= 2``: ``start_xy``,
            the centres of the cells in between, and ``goal_xy`` (or the
            centre of the cell the goal was snapped to).

        Raises
        ------
        NoRoute
            When start or goal cannot be snapped to a non-lethal cell, or no
            path connects them.
        """
        sp = np.asarray(start_xy, dtype=np.float64).reshape(-1)[:2]
        gp = np.asarray(goal_xy, dtype=np.float64).reshape(-1)[:2]
        cells = self.plan_cells(sp, gp, start_snap)
        pts = self.grid.geometry.cell_to_world(cells)
        geo = self.grid.geometry
        # Where start or goal was snapped, the snapped cell's centre stays on the path.
        seq = [sp[None, :]]
        if not np.array_equal(geo.world_to_cell(sp), cells[0]):
            seq.append(pts[:1])
        seq.append(pts[1:-1])
        seq.append(gp[None, :] if np.array_equal(geo.world_to_cell(gp), cells[-1]) else pts[-1:])
        path = np.vstack(seq)
        keep = np.ones(len(path), dtype=bool)
        keep[1:] = np.any(path[1:] != path[:-1], axis=1)
        path = path[keep]
        return path if len(path) >= 2 else np.vstack([path, path])
