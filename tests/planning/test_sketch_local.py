import numpy as np
import pytest

from toponav.core.errors import ConfigError, NoRoute
from toponav.planning.sketch_local import ScanGridConfig, ScanGridPlanner, local_target


def test_local_target_is_the_farthest_waypoint_inside_the_window():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]])
    assert local_target(path, [0.0, 0.0], 2.5) == 2
    assert local_target(path, [0.0, 0.0], 3.0) == 3  # on the circle counts as inside
    assert local_target(path, [0.0, 0.0], 10.0) == 4


def test_local_target_takes_the_first_of_equally_far_waypoints():
    # A path that leaves and comes back: waypoints 1 and 3 are both 1 m away.
    path = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [-1.0, 0.0]])
    assert local_target(path, [0.0, 0.0], 2.0) == 1


def test_local_target_uses_euclidean_distance_not_path_order():
    # A U-turn: the path's end is close to the robot again, and farther than the waypoints before.
    path = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5], [0.0, 1.5]])
    assert local_target(path, [0.0, 0.0], 2.0) == 3


def test_local_target_stops_where_the_path_first_leaves_the_window():
    # Out of a room through its door, round its wall, and back along the far side of the wall.
    path = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 2.0], [1.0, 3.5], [2.0, 2.0], [2.0, 1.0], [2.0, -0.5]])
    assert local_target(path, [0.0, 0.0], 3.0) == 2  # [1, 3.5] is outside: the wall's far side does not count
    assert local_target(path, [0.0, 0.0], 3.0, contiguous=False) == 4  # the paper's rule as written


def test_local_target_without_waypoints_in_the_window_is_the_nearest():
    path = np.array([[5.0, 0.0], [6.0, 0.0], [4.0, 2.0]])
    assert local_target(path, [0.0, 0.0], 1.0) == 2


def test_local_target_rejects_bad_input():
    with pytest.raises(ConfigError):
        local_target(np.zeros((3, 2)), [0, 0], 0.0)
    with pytest.raises(ConfigError):
        local_target(np.zeros((0, 2)), [0, 0], 1.0)


def _wall_scan(wall_x: float, gap: tuple[float, float] | None = None, n: int = 360):
    """Beams from the origin hitting a wall x = wall_x (with an optional gap in y), otherwise no return."""
    ang = np.linspace(-np.pi * 0.75, np.pi * 0.75, n)
    ends, hits = [], []
    for a in ang:
        c, s = np.cos(a), np.sin(a)
        if c > 1e-6:
            r = wall_x / c
            y = r * s
            if r < 8.0 and not (gap and gap[0] < y < gap[1]):
                ends.append((wall_x, y))
                hits.append(True)
                continue
        ends.append((8.0 * c, 8.0 * s))
        hits.append(False)
    return np.array(ends), np.array(hits)


def test_scan_planner_goes_through_the_gap_not_the_wall():
    ends, hits = _wall_scan(2.0, gap=(0.8, 1.8))
    planner = ScanGridPlanner(0.25, ScanGridConfig())
    path = planner.plan(ends, hits, np.array([3.5, 0.0]))
    assert np.allclose(path[0], 0.0) and np.hypot(*(path[-1] - [3.5, 0.0])) < 0.1
    # Where the path crosses the wall line, it is inside the gap with the robot's radius to spare.
    k = int(np.argmin(np.abs(path[:, 0] - 2.0)))
    assert 0.8 + 0.25 - 0.05 <= path[k, 1] <= 1.8 - 0.25 + 0.05
    # And every cell on it keeps the robot clear of every return.
    d = np.min(np.hypot(*(path[:, None, :] - ends[hits][None, :, :]).transpose(2, 0, 1)), axis=1)
    assert d.min() >= 0.25 - 1e-9


def test_scan_planner_snaps_a_target_inside_an_obstacle_and_fails_when_walled_in():
    ends, hits = _wall_scan(2.0)
    planner = ScanGridPlanner(0.25, ScanGridConfig(snap_radius=0.6))
    path = planner.plan(ends, hits, np.array([2.0, 0.0]))  # on the wall: snapped in front of it
    assert path[-1, 0] < 2.0 - 0.25 + 0.05
    with pytest.raises(NoRoute):
        planner.plan(ends, hits, np.array([4.0, 0.0]))  # behind an unbroken wall, beyond the snap radius


def test_scan_planner_prefers_space_it_has_seen():
    ends, hits = _wall_scan(2.0, gap=(-0.6, 0.6))
    # A 270-degree fan: the space straight behind the robot has not been seen.
    planner = ScanGridPlanner(0.25)
    cost, origin = planner.cost_grid(ends, hits, 3.0)
    res = planner.config.resolution
    rc_seen = np.floor((np.array([1.0, 0.0]) - origin) / res).astype(int)[::-1]
    rc_behind = np.floor((np.array([-2.5, 0.0]) - origin) / res).astype(int)[::-1]
    assert cost[tuple(rc_seen)] == 1.0
    assert cost[tuple(rc_behind)] == planner.config.unseen_cost


def test_scan_grid_config_validation():
    with pytest.raises(ConfigError):
        ScanGridConfig(resolution=0)
    with pytest.raises(ConfigError):
        ScanGridConfig(unseen_cost=0.5)
    with pytest.raises(ConfigError):
        ScanGridPlanner(-1.0)


def test_scan_planner_takes_the_first_candidate_the_robot_fits_on():
    ends, hits = _wall_scan(2.0, gap=(0.8, 1.8))
    planner = ScanGridPlanner(0.25)
    # The preferred target lies on the wall; the one before it along the path is free.
    cands = np.array([[2.0, -1.0], [1.2, -0.5], [0.6, 0.0]])
    path = planner.plan(ends, hits, cands)
    assert np.hypot(*(path[-1] - cands[1])) < 0.05


def test_path_cost_is_finite_on_free_space_and_infinite_through_a_wall():
    ends, hits = _wall_scan(2.0, gap=(0.8, 1.8))
    planner = ScanGridPlanner(0.25)
    path = planner.plan(ends, hits, np.array([3.5, 0.0]))
    c = planner.path_cost(path)
    assert np.isfinite(c) and c >= np.sum(np.hypot(*np.diff(path, axis=0).T)) - 1e-9  # every cell costs >= 1
    assert planner.path_cost(np.array([[0.0, 0.0], [3.5, 0.0]])) == np.inf  # straight through the wall
