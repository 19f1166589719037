import networkx as nx
import numpy as np
import pytest

from toponav.core.errors import ConfigError, NoRoute
from toponav.maps.grid import OccupancyGrid
from toponav.planning.grid_search import (
    GridPlanner,
    GridPlannerConfig,
    astar_grid,
    clearance,
    inflate,
    path_cost,
)

SQ2 = np.sqrt(2.0)


def grid_graph(cost: np.ndarray, corner_cutting: bool) -> nx.Graph:
    """Reference graph with the same move model as astar_grid."""
    rows, cols = cost.shape
    G = nx.Graph()
    for r in range(rows):
        for c in range(cols):
            if np.isinf(cost[r, c]):
                continue
            G.add_node((r, c))
            for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
                rr, cc = r + dr, c + dc
                if not (0 <= rr < rows and 0 <= cc < cols) or np.isinf(cost[rr, cc]):
                    continue
                diag = dr != 0 and dc != 0
                if diag and not corner_cutting and (np.isinf(cost[r, cc]) or np.isinf(cost[rr, c])):
                    continue
                step = SQ2 if diag else 1.0
                G.add_edge((r, c), (rr, cc), weight=step * 0.5 * (cost[r, c] + cost[rr, cc]))
    return G


def check_path(cells: np.ndarray, cost: np.ndarray, start, goal, corner_cutting: bool) -> None:
    assert tuple(cells[0]) == tuple(start) and tuple(cells[-1]) == tuple(goal)
    assert np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]])), "a lethal cell is on the path"
    steps = np.diff(cells, axis=0)
    assert np.all(np.abs(steps).max(axis=1) == 1), "consecutive cells must be 8-neighbours"
    if not corner_cutting:
        for (r, c), (dr, dc) in zip(cells[:-1], steps):
            if dr and dc:
                assert np.isfinite(cost[r, c + dc]) and np.isfinite(cost[r + dr, c])


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("corner_cutting", [True, False])
@pytest.mark.parametrize("unit", [True, False])
def test_optimal_against_dijkstra(seed, corner_cutting, unit):
    rng = np.random.default_rng(seed)
    rows, cols = 18, 23
    cost = np.ones((rows, cols)) if unit else rng.uniform(0.5, 4.0, (rows, cols))
    cost[rng.random((rows, cols)) < 0.25] = np.inf
    G = grid_graph(cost, corner_cutting)
    free = np.argwhere(np.isfinite(cost))
    found = missing = 0
    for _ in range(12):
        s, g = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
        try:
            ref = nx.dijkstra_path_length(G, s, g)
        except nx.NetworkXNoPath:
            with pytest.raises(NoRoute):
                astar_grid(cost, s, g, corner_cutting=corner_cutting)
            missing += 1
            continue
        cells = astar_grid(cost, s, g, corner_cutting=corner_cutting)
        check_path(cells, cost, s, g, corner_cutting)
        assert path_cost(cost, cells) == pytest.approx(ref, rel=1e-8)
        found += 1
    assert found >= 6


def test_repeated_searches_reuse_workspace_cleanly():
    rng = np.random.default_rng(11)
    a = np.ones((40, 40))
    a[rng.random(a.shape) < 0.2] = np.inf
    a[0, 0] = a[-1, -1] = a[0, -1] = 1.0
    b = np.ones((40, 40))  # same size, different grid: stale work arrays would show here
    first = astar_grid(a, (0, 0), (39, 39))
    open_path = astar_grid(b, (0, 0), (39, 39))
    assert len(open_path) == 40  # straight diagonal
    again = astar_grid(a, (0, 0), (39, 39))
    np.testing.assert_array_equal(first, again)
    with pytest.raises(NoRoute):
        blocked = b.copy()
        blocked[:, 20] = np.inf
        astar_grid(blocked, (0, 0), (39, 39))
    np.testing.assert_array_equal(astar_grid(a, (0, 0), (39, 39)), first)


def test_astar_grid_errors():
    cost = np.ones((5, 5))
    cost[2, 2] = np.inf
    with pytest.raises(NoRoute, match="lethal"):
        astar_grid(cost, (2, 2), (0, 0))
    with pytest.raises(NoRoute, match="outside"):
        astar_grid(cost, (0, 0), (5, 0))
    bad = cost.copy()
    bad[0, 1] = np.nan
    with pytest.raises(ConfigError):
        astar_grid(bad, (0, 0), (4, 4))
    with pytest.raises(ConfigError):
        astar_grid(np.zeros((3, 3)), (0, 0), (1, 1))
    assert astar_grid(cost, (1, 1), (1, 1)).tolist() == [[1, 1]]


def test_thin_diagonal_wall_without_corner_cutting():
    cost = np.ones((8, 8))
    for i in range(8):
        cost[i, 7 - i] = np.inf  # a one-cell anti-diagonal wall
    with pytest.raises(NoRoute):
        astar_grid(cost, (0, 0), (7, 7), corner_cutting=False)
    assert len(astar_grid(cost, (0, 0), (7, 7), corner_cutting=True)) > 0


def room(res: float = 0.05, unknown_corner: bool = False) -> OccupancyGrid:
    """A 6 m x 4 m room with walls, and an inner wall with a 1 m door."""
    rows, cols = int(4.0 / res), int(6.0 / res)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    wall_c = int(3.0 / res)
    occ[:, wall_c] = True
    occ[int(1.5 / res) : int(2.5 / res), wall_c] = False
    unknown = None
    if unknown_corner:
        unknown = np.zeros_like(occ)
        unknown[: int(1.0 / res), int(4.5 / res) :] = True
    return OccupancyGrid.from_masks(occ, res, origin=(-1.0, 2.0, 0.0), unknown=unknown)


def test_inflate_layers():
    grid = room(unknown_corner=True)
    r = 0.25
    cost = inflate(grid, r, inflation_radius=0.65, cost_scaling=3.0)
    d = clearance(grid)
    assert np.all(np.isinf(cost[d < r]))
    assert np.all(np.isinf(cost[grid.unknown]))  # unknown space blocks
    ok = np.isfinite(cost)
    assert np.all(cost[ok] >= 1.0)
    assert np.all(cost[ok & (d > 0.65)] == 1.0)
    band = ok & (d <= 0.65)
    assert np.all(cost[band] > 1.0)
    # Monotone: farther from obstacles is never more expensive.
    order = np.argsort(d[band])
    assert np.all(np.diff(cost[band][order]) <= 1e-12)
    with pytest.raises(ConfigError):
        inflate(grid, 0.3, inflation_radius=0.2)


def test_planner_path_stays_clear_and_goes_through_door():
    grid = room()
    robot_radius = 0.25
    planner = GridPlanner(grid, robot_radius, GridPlannerConfig())
    start, goal = np.array([-0.2, 3.0]), np.array([4.2, 5.0])
    path = planner.plan(start, goal)
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)
    # Densely resample the polyline: every point keeps the robot off the walls.
    seg = np.diff(path, axis=0)
    pts = np.concatenate([path[:-1] + t * seg for t in np.linspace(0, 1, 6)])
    cells = grid.geometry.world_to_cell(pts)
    d = clearance(grid)[cells[:, 0], cells[:, 1]]
    assert d.min() >= robot_radius - grid.resolution
    # It crosses the inner wall (x = 2.0 m in the map frame) through the door (y in [3.5, 4.5]).
    i = np.argmax(path[:, 0] >= 2.0)
    assert 3.5 < path[i, 1] < 4.5
    # The inflation keeps it near the door's middle, not along its jamb.
    assert abs(path[i, 1] - 4.0) < 0.15


def test_inflation_pushes_path_off_walls():
    res = 0.05
    occ = np.zeros((40, 100), dtype=bool)  # 2 m x 5 m corridor
    occ[0, :] = occ[-1, :] = True
    grid = OccupancyGrid.from_masks(occ, res)
    start, goal = np.array([0.3, 0.4]), np.array([4.7, 0.4])  # both near the lower wall
    plain = GridPlanner(grid, 0.2, GridPlannerConfig(inflation_radius=0.2)).plan(start, goal)
    inflated = GridPlanner(grid, 0.2, GridPlannerConfig(inflation_radius=1.0, cost_scaling=2.0)).plan(
        start, goal
    )
    mid = slice(len(inflated) // 3, 2 * len(inflated) // 3)
    assert inflated[mid, 1].mean() > plain[len(plain) // 3 : 2 * len(plain) // 3, 1].mean() + 0.2


def test_snapping_start_and_goal():
    grid = room()
    planner = GridPlanner(grid, 0.25, GridPlannerConfig(snap_radius=0.5))
    start = np.array([-0.85, 3.0])  # 0.1 m from the left wall: lethal
    goal = np.array([1.85, 3.0])  # 0.1 m from the inner wall: lethal
    assert planner.lethal[tuple(grid.geometry.world_to_cell(start))]
    path = planner.plan(start, goal)
    np.testing.assert_array_equal(path[0], start)
    cells = grid.geometry.world_to_cell(path[1:])
    assert not planner.lethal[cells[:, 0], cells[:, 1]].any()
    assert np.hypot(*(path[-1] - goal)) <= 0.5
    assert np.hypot(*(path[1] - start)) <= 0.5


def test_no_route_messages():
    grid = room()
    planner = GridPlanner(grid, 0.25, GridPlannerConfig(snap_radius=0.1))
    with pytest.raises(NoRoute, match="goal .* within 0.10 m"):
        planner.plan([-0.2, 3.0], [1.92, 3.0])
    with pytest.raises(NoRoute, match="start .*outside the map"):
        planner.plan([-5.0, 3.0], [0.0, 3.0])
    # Door narrower than the robot: disconnected for it.
    wide = GridPlanner(grid, 0.6, GridPlannerConfig(snap_radius=0.1))
    with pytest.raises(NoRoute, match="no path from"):
        wide.plan([0.0, 4.0], [4.0, 4.0])


def test_rotated_grid_path_in_map_frame():
    occ = np.zeros((40, 60), dtype=bool)
    occ[:, 30] = True
    occ[15:25, 30] = False
    grid = OccupancyGrid.from_masks(occ, 0.05, origin=(1.0, 2.0, np.pi / 2))
    planner = GridPlanner(grid, 0.1, GridPlannerConfig(inflation_radius=0.2))
    a = grid.geometry.cell_to_world(np.array([20, 5]))
    b = grid.geometry.cell_to_world(np.array([20, 55]))
    path = planner.plan(a, b)
    assert grid.is_free(path).all()
    assert path_len(path) == pytest.approx(2.5, abs=0.1)


def path_len(p):
    return float(np.hypot(*np.diff(p, axis=0).T).sum())
