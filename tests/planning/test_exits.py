"""Region exit points (Algorithm 3) and the best exit (Algorithm 4) on hand-built scans."""

import itertools

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import LaserScan
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster
from toponav.planning.exits import (
    ExitConfig,
    best_exit,
    cluster_points,
    detect_exits,
    exit_costs,
    exits_from_points,
)
from toponav.planning.regional import GuideTracker, RegionalPath
from toponav.topology.build_floorplan import guide_points

RES = 0.05
BEAMS = np.linspace(-0.75 * np.pi, 0.75 * np.pi, 541)


def _grid(free_boxes, size=(24.0, 24.0), origin=(-2.0, -12.0), solid_boxes=()):
    """Occupied everywhere except the free boxes ``(x0, y0, x1, y1)``; then solid boxes inside."""
    rows, cols = int(size[1] / RES), int(size[0] / RES)
    occ = np.ones((rows, cols), dtype=bool)
    ys = origin[1] + (np.arange(rows) + 0.5) * RES
    xs = origin[0] + (np.arange(cols) + 0.5) * RES
    X, Y = np.meshgrid(xs, ys)
    for x0, y0, x1, y1 in free_boxes:
        occ[(X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)] = False
    for x0, y0, x1, y1 in solid_boxes:
        occ[(X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)] = True
    return OccupancyGrid.from_masks(occ, RES, (origin[0], origin[1], 0.0))


def _scan(grid, pose, max_range=10.0):
    r = Raycaster(grid).cast_poses(np.asarray(pose, dtype=np.float64), BEAMS, max_range).reshape(-1)
    return LaserScan(ranges=r, angles=BEAMS.copy(), range_min=0.05, range_max=max_range)


# A corridor along x (2 m wide, 20 m long) with a branch going up (+y) at x in [9, 11].
T_JUNCTION = [(0.0, -1.0, 20.0, 1.0), (9.0, 0.0, 11.0, 10.0)]


def test_t_junction_has_one_exit_per_way_on():
    grid = _grid(T_JUNCTION)
    exits = detect_exits(_scan(grid, (6.0, 0.0, 0.0)))
    assert len(exits) == 2, [(e.point, e.direction) for e in exits]
    dirs = sorted(exits, key=lambda e: e.direction)
    ahead, branch = dirs
    # Straight on: the no-return sector down the corridor, its exit line across it.
    assert abs(ahead.direction) < 0.4 and abs(ahead.point[1]) < 0.3 and ahead.point[0] > 5.0
    assert ahead.width == pytest.approx(2.0, abs=0.2)
    assert np.all(np.abs(ahead.line[:, 1]) == pytest.approx(1.0, abs=0.05))  # wall to wall
    # The branch: the line across its mouth, from corner to corner, leading up.
    assert abs(branch.direction - np.pi / 2) < 0.1
    assert branch.point == pytest.approx([4.0, 1.0], abs=0.15)
    assert branch.width == pytest.approx(2.0, abs=0.15)


def test_dead_end_and_narrow_gap_give_no_exit():
    # A 6 m dead-end corridor, a 0.5 m slot in its side wall: nothing the robot can pass.
    grid = _grid([(0.0, -1.0, 6.0, 1.0), (3.0, 1.0, 3.5, 4.0)])
    assert detect_exits(_scan(grid, (1.0, 0.0, 0.0))) == []


def test_cluttered_room_exits_are_the_passable_openings():
    # 10 x 10 m room; a 1.2 m door in its east wall at y in [-0.6, 0.6] to a corridor;
    # boxes (furniture) with 0.4 m gaps between them along the north side, and one
    # box in the middle the robot can go around.
    room = (0.0, -5.0, 10.0, 5.0)
    door = (10.0, -0.6, 10.5, 0.6)
    corridor = (10.5, -8.0, 12.5, 8.0)
    boxes = [(1.0, 3.0, 3.0, 4.0), (3.4, 3.0, 5.4, 4.0), (5.8, 3.0, 7.8, 4.0), (6.0, -1.5, 7.0, -0.8)]
    grid = _grid([room, door, corridor], solid_boxes=boxes)
    exits = detect_exits(_scan(grid, (3.0, 0.0, 0.0)))
    assert all(e.width >= ExitConfig().min_width for e in exits)
    near_door = [e for e in exits if np.hypot(*(e.point - [7.25, 0.0])) < 1.0]
    assert len(near_door) == 1, [(e.point, e.width) for e in exits]
    d = near_door[0]
    assert d.width == pytest.approx(1.2, abs=0.15)
    assert abs(d.direction) < 0.15
    # No exit through the 0.4 m gaps between the boxes (x in [3, 3.4] and [5.4, 5.8], y in [3, 4]).
    for e in exits:
        x, y = e.point + [3.0, 0.0]
        assert not (2.9 <= y <= 4.1 and (2.9 <= x <= 3.5 or 5.3 <= x <= 5.9)), (e.point, e.width)
    # The box in the middle leaves passages on both sides of it: exits toward them.
    assert any(e.line[:, 1].max() <= -0.7 and e.direction < -1.0 for e in exits)


def test_clustering_splits_on_gaps_and_no_returns():
    pts = np.array([[1.0, 0.0], [1.0, 0.1], [1.0, 0.2], [1.0, 1.5], [1.0, 1.6], [0.0, 0.0], [1.0, 1.8]])
    hit = np.array([True, True, True, True, True, False, True])
    assert cluster_points(pts, hit, 0.5) == [(0, 2), (3, 4), (6, 6)]
    with pytest.raises(ConfigError):
        cluster_points(pts, hit[:3], 0.5)
    assert exits_from_points(pts[:3], hit[:3]) == []


def _t_route(turn: bool) -> RegionalPath:
    pts = np.array([[6.0, 0.0], [10.0, 0.0], [10.0, 6.0]]) if turn else np.array([[6.0, 0.0], [18.0, 0.0]])
    g = guide_points(pts, 1.0)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(g[:, :2], axis=0).T))])
    return RegionalPath(["a", "b"], g, np.array([0, len(g) - 1]), s)


@pytest.mark.parametrize("turn", [True, False])
def test_best_exit_under_pose_error(turn):
    """The robot truly at (9, 0) facing +x; its estimate off by +-0.5 m and +-15 deg."""
    grid = _grid(T_JUNCTION)
    true_pose = np.array([9.0, 0.0, 0.0])
    exits = detect_exits(_scan(grid, true_pose))
    kinds = {("branch" if abs(wrap_angle(e.direction - np.pi / 2)) < 0.5 else "ahead"): i for i, e in enumerate(exits)}
    assert set(kinds) == {"branch", "ahead"}
    want = kinds["branch" if turn else "ahead"]
    for dx, dy, dth in itertools.product((-0.5, 0.5), (-0.5, 0.5), np.radians([-15.0, 15.0])):
        est = true_pose + [dx, dy, dth]
        tracker = GuideTracker(_t_route(turn), lookahead=1.0)
        g = tracker.path.guide[tracker.update(est[:2])]
        assert best_exit(exits, float(est[2]), g) == want, (dx, dy, dth, exit_costs(exits, float(est[2]), g))


def test_exit_costs_follow_algorithm_4():
    grid = _grid(T_JUNCTION)
    exits = detect_exits(_scan(grid, (6.0, 0.0, 0.0)))
    g = np.array([10.0, 1.0, np.pi / 2, -np.pi / 2])  # arrives going +y, leaves going +y
    c = exit_costs(exits, 0.0, g)
    for e, ci in zip(exits, c):
        want = abs(wrap_angle(e.bearing - np.pi / 2)) + abs(wrap_angle(e.direction - np.pi / 2))
        assert ci == pytest.approx(want)
    with pytest.raises(ConfigError):
        best_exit([], 0.0, g)
    with pytest.raises(ConfigError):
        exit_costs(exits, 0.0, g[:3])
