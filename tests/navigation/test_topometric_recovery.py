"""The ``topometric`` navigator between nodes and after a failure: the wall-direction heading
correction, the detour round what blocks the way, the recovery before the next task."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import Command, LaserScan, LidarSpec, NavState, Observation, RobotSpec
from toponav.maps.grid import OccupancyGrid
from toponav.navigation import Goal, StartHint, TopometricConfig, make_navigator
from toponav.navigation.base import Prior


def _hall() -> OccupancyGrid:
    """A 20 x 12 m hall with a wall stub: the middle is beyond every node's radius."""
    res = 0.05
    occ = np.zeros((240, 400), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    return OccupancyGrid.from_masks(occ, res)


def _wall_scan(spec: LidarSpec, ahead: float) -> LaserScan:
    a = spec.beam_angles()
    r = np.full(a.shape, spec.max_range)
    c = np.cos(a)
    fwd = c > 1e-3
    r[fwd] = np.minimum(r[fwd], ahead / c[fwd])
    return LaserScan(ranges=r, angles=a, range_min=spec.min_range, range_max=spec.max_range)


@pytest.mark.parametrize("correct", [True, False])
def test_the_heading_is_corrected_by_the_walls_between_nodes(correct):
    from toponav.sim.simulator import Simulator
    from toponav.sim.world import World

    robot = RobotSpec()
    grid = _hall()
    places = {"a": np.array([2.0, 2.0]), "b": np.array([18.0, 10.0])}
    truth = np.array([10.0, 6.0, 0.3])
    sim = Simulator(World(grid), robot, truth, np.random.default_rng(0))
    nav = make_navigator("topometric", robot, {"wall_heading_correction": correct}, None)
    hint = truth + np.array([0.0, 0.0, 0.15])  # 0.15 rad off, 8 m from the nearest node
    nav.reset(Prior(kind="floorplan", grid=grid, places=places), StartHint(pose=hint), Goal(places["b"], "b"))
    for _ in range(30):  # 3 s standing
        nav.step(sim.observe())
        sim.step(Command())
    err = abs(float(np.angle(np.exp(1j * (nav.estimate()[2] - sim.truth[2])))))
    if correct:
        assert err < 0.03 and nav.figures()["heading_fixes"] >= 10
    else:
        assert err > 0.14 and nav.figures()["heading_fixes"] == 0


def _corridor_nav(params: dict):
    res = 0.05
    occ = np.zeros((60, 300), dtype=bool)  # 15 x 3 m
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    grid = OccupancyGrid.from_masks(occ, res)
    robot = RobotSpec()
    nav = make_navigator("topometric", robot, {"match_between_nodes": False, **params}, None)
    places = {"a": np.array([2.0, 1.5]), "b": np.array([13.0, 1.5])}
    nav.reset(Prior(kind="floorplan", grid=grid, places=places), StartHint(pose=np.array([2.0, 1.5, 0.0])),
              Goal(position=places["b"], name="b"))  # fmt: skip
    return nav, robot, places


def test_standing_still_starts_a_detour_planned_on_the_scans():
    nav, robot, _ = _corridor_nav({"detour_after_s": 1.0, "backoff_after_s": 30.0, "stuck_timeout_s": 60.0})
    scan = _wall_scan(robot.lidar, 0.8)  # a wall across the corridor, 0.8 m ahead: the way is shut
    for k in range(30):
        nav.step(Observation(t=0.1 * k, odom=np.zeros(3), scan=scan))
    f = nav.figures()
    assert f["detours"] >= 1 and f["detour_plans"] >= 1
    nav2, _, _ = _corridor_nav({"detour": False, "backoff_after_s": 30.0, "stuck_timeout_s": 60.0})
    for k in range(30):
        nav2.step(Observation(t=0.1 * k, odom=np.zeros(3), scan=scan))
    assert nav2.figures()["detours"] == 0


@pytest.mark.parametrize("recover", [True, False])
def test_a_failed_task_is_followed_by_a_recovery_before_the_next(recover):
    params = {"stuck_timeout_s": 1.0, "backoff_after_s": 30.0, "detour_after_s": 30.0,
              "recover_after_failure": recover}  # fmt: skip
    nav, robot, places = _corridor_nav(params)
    scan = _wall_scan(robot.lidar, 0.27)  # nose against a wall: stuck
    t = 0.0
    while nav.status.state is NavState.RUNNING and t < 5.0:
        nav.step(Observation(t=t, odom=np.zeros(3), scan=scan))
        t += 0.1
    assert nav.status.state is NavState.FAILED
    nav.set_goal(Goal(position=np.array([8.0, 1.5]), name=None))
    cmds = []
    for _ in range(10):
        cmds.append(nav.step(Observation(t=t, odom=np.zeros(3), scan=scan)))
        t += 0.1
    f = nav.figures()
    if recover:
        assert cmds[0].v < 0  # backs off first: the rear is clear
        assert f["recoveries_after_failure"] == 1
    else:
        assert all(c.v >= 0 for c in cmds) and f["recoveries_after_failure"] == 0


def test_a_task_ended_at_its_goal_needs_no_recovery():
    nav, robot, places = _corridor_nav({})
    scan = _wall_scan(robot.lidar, 5.0)
    # The runner ends a task when the robot is within its success radius, before the navigator says so:
    # 0.8 m from the goal, no recovery; 11 m from it (a time-out), a recovery.
    nav.step(Observation(t=0.0, odom=np.zeros(3), scan=scan))
    nav.set_goal(Goal(position=np.array([2.8, 1.5]), name=None))  # leaves b, 11 m away: a recovery
    assert nav.figures()["recoveries_after_failure"] == 1
    nav.step(Observation(t=0.1, odom=np.zeros(3), scan=scan))
    nav.set_goal(Goal(position=places["b"], name="b"))  # leaves (2.8, 1.5), 0.8 m away: none
    nav.step(Observation(t=0.2, odom=np.zeros(3), scan=scan))
    assert nav.figures()["recoveries_after_failure"] == 1


def test_recovery_config_is_validated():
    with pytest.raises(ConfigError, match="detour_after_s"):
        TopometricConfig(detour_after_s=0.0)
    with pytest.raises(ConfigError, match="lost_matches"):
        TopometricConfig(lost_matches=0)
    with pytest.raises(ConfigError, match="local_map"):
        TopometricConfig(local_map={"inflation": -1.0})
