"""The ``topometric`` navigator's recoveries: backing out of a wedge only where nothing is behind it, trying
the ways it has not tried."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan, LidarSpec, Observation, RobotSpec
from toponav.maps.grid import OccupancyGrid
from toponav.navigation import Goal, StartHint, TopometricConfig, make_navigator
from toponav.navigation.base import Prior


def _corridor() -> OccupancyGrid:
    res = 0.05
    occ = np.zeros((60, 300), dtype=bool)  # 15 x 3 m
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    return OccupancyGrid.from_masks(occ, res)


def _scan(spec: LidarSpec, wall_ahead: float, wall_behind: float | None) -> LaserScan:
    """A wall across the robot's way ``wall_ahead`` [m] ahead (and optionally one behind)."""
    a = spec.beam_angles()
    r = np.full(a.shape, spec.max_range)
    c = np.cos(a)
    ahead = c > 1e-3
    r[ahead] = np.minimum(r[ahead], wall_ahead / c[ahead])
    if wall_behind is not None:
        back = c < -1e-3
        r[back] = np.minimum(r[back], wall_behind / -c[back])
    return LaserScan(ranges=r, angles=a, range_min=spec.min_range, range_max=spec.max_range)


@pytest.mark.parametrize("behind", [None, 0.4])
def test_a_wedged_robot_backs_up_only_when_the_rear_is_clear(behind):
    robot = RobotSpec()
    nav = make_navigator("topometric", robot, {"backoff_after_s": 2.0, "match_between_nodes": False}, None)
    prior = Prior(kind="floorplan", grid=_corridor(), places={"a": np.array([2.0, 1.5]), "b": np.array([13.0, 1.5])})
    nav.reset(prior, StartHint(pose=np.array([2.0, 1.5, 0.0])), Goal(position=np.array([13.0, 1.5]), name="b"))
    scan = _scan(robot.lidar, 0.27, behind)  # the robot's nose against a wall: no forward arc is admissible
    cmds = []
    for k in range(60):  # 6 s standing still: the odometry does not move
        cmds.append(nav.step(Observation(t=0.1 * k, odom=np.zeros(3), scan=scan)))
    v = np.array([c.v for c in cmds])
    assert np.all(v[:20] >= 0.0)  # no reversing before backoff_after_s
    if behind is None:
        assert (v < 0).sum() >= 10 and v.min() == pytest.approx(-0.15)
        assert nav.figures()["backoffs"] >= 1
    else:
        assert np.all(v >= 0.0) and nav.figures()["backoffs"] == 0


def test_a_wall_seen_behind_in_the_last_second_still_blocks_the_backoff():
    # The robot stands wedged; a wall 0.4 m behind shows in its scans until t = 1.5 s and then leaves the
    # field of view (as when turning on the spot carries it into the blind sector). The back-off, due
    # after 2 s of standing, waits until that wall has left the last second's scans too.
    robot = RobotSpec()
    first_reverse = {}
    for seen_until in (None, 1.5):
        nav = make_navigator("topometric", robot, {"backoff_after_s": 2.0, "match_between_nodes": False}, None)
        prior = Prior(kind="floorplan", grid=_corridor(), places={"b": np.array([13.0, 1.5])})
        nav.reset(prior, StartHint(pose=np.array([2.0, 1.5, 0.0])), Goal(position=np.array([13.0, 1.5]), name="b"))
        ts = []
        for k in range(40):
            t = 0.1 * k
            behind = 0.4 if seen_until is not None and t <= seen_until else None
            cmd = nav.step(Observation(t=t, odom=np.zeros(3), scan=_scan(robot.lidar, 0.27, behind)))
            if cmd.v < 0:
                ts.append(t)
        first_reverse[seen_until] = ts[0]
    assert first_reverse[None] == pytest.approx(2.1)
    assert 2.3 <= first_reverse[1.5] <= 2.6


def test_backoff_config_is_validated():
    with pytest.raises(ConfigError, match="max_backoffs"):
        TopometricConfig(max_backoffs=-1)
    with pytest.raises(ConfigError, match="backoff_speed"):
        TopometricConfig(backoff_speed=0.0)


def test_recovery_prefers_the_ways_not_yet_tried():
    from toponav.navigation.topometric import dwell_penalty, visit_cell

    assert visit_cell((2.4, -0.1), 1.0) == (2, -1)
    visits = {visit_cell((2.5, 3.5), 1.0): 10.0, visit_cell((5.5, 3.5), 1.0): 2.5}
    pen = dwell_penalty(np.array([[2.2, 3.9], [5.1, 3.2], [8.0, 8.0]]), visits, 1.0, 3.0, 5.0)
    np.testing.assert_allclose(pen, [3.0, 1.5, 0.0])  # capped at the weight, in proportion, untouched
    assert dwell_penalty(np.zeros((0, 2)), visits, 1.0, 3.0, 5.0).shape == (0,)
    with pytest.raises(ConfigError, match="visit_weight"):
        TopometricConfig(visit_weight=-1.0)
    with pytest.raises(ConfigError, match="visit_cell"):
        TopometricConfig(visit_cell=0.0)
