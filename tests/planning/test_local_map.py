"""The obstacle memory and the detour planner of the ``topometric`` method's local level."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan, LidarSpec
from toponav.planning.local_map import LocalMapConfig, ObstacleMemory, carrot, plan_detour


def _scan_of(segments, spec: LidarSpec | None = None, pose=(0.0, 0.0, 0.0)) -> LaserScan:
    """A scan from ``pose`` of line segments ``[(x0, y0, x1, y1), ...]`` (odometry frame)."""
    spec = spec or LidarSpec()
    c, s_ = np.cos(pose[2]), np.sin(pose[2])

    def to_base(x, y):
        dx, dy = x - pose[0], y - pose[1]
        return c * dx + s_ * dy, -s_ * dx + c * dy

    segments = [(*to_base(x0, y0), *to_base(x1, y1)) for x0, y0, x1, y1 in segments]
    a = spec.beam_angles()
    r = np.full(a.shape, spec.max_range)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    for x0, y0, x1, y1 in segments:
        p, e = np.array([x0, y0]), np.array([x1 - x0, y1 - y0])
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        ok = np.abs(den) > 1e-12
        t = np.where(ok, (p[0] * (-e[1]) - p[1] * (-e[0])) / np.where(ok, den, 1), np.inf)
        u = np.where(ok, (d[:, 0] * p[1] - d[:, 1] * p[0]) / np.where(ok, den, 1), -1)
        hit = ok & (t > 0) & (u >= 0) & (u <= 1)
        r = np.where(hit, np.minimum(r, t), r)
    return LaserScan(ranges=r, angles=a, range_min=spec.min_range, range_max=spec.max_range)


def test_the_memory_marks_hits_and_clears_what_a_later_beam_passes():
    mem = ObstacleMemory((-10, 10, -10, 10))
    mem.add_scan(np.zeros(3), _scan_of([(3.0, -1.0, 3.0, 1.0)]))  # a wall 3 m ahead
    occ = mem.occupied()
    assert occ[mem.cell_of([3.02, 0.0])[0], mem.cell_of([3.02, 0.0])[1]]
    assert not occ[tuple(mem.cell_of([1.5, 0.0]))] and mem.seen[tuple(mem.cell_of([1.5, 0.0]))]
    # The "wall" was a person who walked off: beams now pass to 6 m, the cell is cleared.
    for _ in range(4):
        mem.add_scan(np.zeros(3), _scan_of([(6.0, -1.0, 6.0, 1.0)]))
    assert not mem.occupied()[tuple(mem.cell_of([3.02, 0.0]))]


def test_a_detour_goes_round_a_block_on_the_route_and_not_to_the_point_behind():
    # The route runs straight east through a 4 m block (furniture the plan lacks). The planner must pick
    # a guide point beyond it, reached round the block, not one inside it or the one the robot stands at.
    mem = ObstacleMemory((-5, 15, -8, 8))
    block = [(2.0, -2.0, 2.0, 2.0), (2.0, 2.0, 6.0, 2.0), (2.0, -2.0, 6.0, -2.0), (6.0, -2.0, 6.0, 2.0)]
    for pose in ((0.0, 0.0, 0.0), (0.0, 3.0, 0.0), (0.0, -3.0, 0.0), (8.0, 0.0, np.pi)):
        for _ in range(3):
            mem.add_scan(np.array(pose), _scan_of(block, pose=pose))
    guide = np.stack([np.arange(0.0, 10.5, 1.0), np.zeros(11)], axis=1)
    rem = 10.0 - guide[:, 0]
    res = plan_detour(mem, [0.0, 0.0], guide[3:], rem[3:])
    assert res is not None
    assert guide[3 + res.target, 0] >= 7.0  # past the block
    path = res.path
    assert np.abs(path[:, 1]).max() > 2.0  # round it
    occ = mem.occupied()
    cells = mem.cell_of(path)
    assert not occ[cells[:, 0], cells[:, 1]].any()
    # A point 1.5 m along the path is where the robot heads.
    c = carrot(path, 1.5)
    assert 1.3 <= np.hypot(*c) <= 1.6  # the path starts at the centre of the robot's cell


def test_a_gap_narrower_than_the_robot_with_margin_is_not_planned_through():
    # A wall across the way with a 0.55 m gap (a cubicle opening too narrow for a 0.25 m robot with
    # its margin): the way round the wall's end is taken.
    mem = ObstacleMemory((-5, 15, -8, 8))
    wall = [(3.0, -3.0, 3.0, -0.275), (3.0, 0.275, 3.0, 3.0)]
    for _ in range(3):
        mem.add_scan(np.zeros(3), _scan_of(wall))
    res = plan_detour(mem, [0.0, 0.0], [[6.0, 0.0]], [0.0])
    assert res is not None and np.abs(res.path[:, 1]).max() > 3.0


def test_no_reachable_target_gives_none_and_bad_inputs_are_errors():
    mem = ObstacleMemory((-5, 5, -5, 5))
    assert plan_detour(mem, [0.0, 0.0], np.zeros((0, 2)), np.zeros(0)) is None
    assert plan_detour(mem, [0.0, 0.0], [[40.0, 0.0]], [0.0]) is None  # outside the window
    with pytest.raises(ConfigError):
        plan_detour(mem, [0.0, 0.0], [[1.0, 0.0]], [0.0, 1.0])
    with pytest.raises(ConfigError):
        LocalMapConfig(inflation=0.0)
    with pytest.raises(ConfigError):
        ObstacleMemory((0, 0, 0, 1))
