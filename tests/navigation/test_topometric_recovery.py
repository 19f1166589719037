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


def test_a_robot_against_a_post_with_the_goal_behind_it_goes_round():
    """nav2-tb3-sandbox tour 0: the robot stood with a pillar 2 cm off its front-left and its goal
    1.3 m ahead behind it. The final approach headed straight for the goal and never consulted the
    detour, and the detour's carrot (1.5 m along its path) cut the corner round the pillar: the
    dynamic window, with only turns admissible, turned toward it for 20 s (``stuck``), and the next
    task's recovery, starting from there, the same."""
    from toponav.sim.simulator import Simulator
    from toponav.sim.world import World

    res, n = 0.05, 120
    occ = np.zeros((n, n), dtype=bool)  # a 6 x 6 m room; the plan lacks the post
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    plan = OccupancyGrid.from_masks(occ.copy(), res)
    yy, xx = (np.mgrid[0:n, 0:n] + 0.5) * res
    occ[np.hypot(xx - 3.0, yy - 3.0) <= 0.2] = True
    robot = RobotSpec()
    a = np.pi + np.radians(55.0)  # the post's bearing from the robot: 55 deg to its left
    start = np.array([3.0 - 0.47 * np.cos(a), 3.0 - 0.47 * np.sin(a), np.pi])
    goal = start[:2] + 1.3 * np.array([np.cos(np.pi + 0.1), np.sin(np.pi + 0.1)])
    sim = Simulator(World(OccupancyGrid.from_masks(occ, res)), robot, start, np.random.default_rng(0))
    nav = make_navigator("topometric", robot, {}, np.random.default_rng(1))
    places = {"a": start[:2].copy(), "b": goal}
    nav.reset(Prior(kind="floorplan", grid=plan, places=places), StartHint(pose=start.copy()), Goal(goal, "b"))
    for _ in range(250):  # 25 s
        sim.step(nav.step(sim.observe()))
        if np.hypot(*(sim.truth[:2] - goal)) < 0.3 or nav.status.state is not NavState.RUNNING:
            break
    assert np.hypot(*(sim.truth[:2] - goal)) < 0.3 and sim.collision_count == 0


def test_a_line_leading_away_from_the_wall_the_robot_stands_against_is_reachable():
    nav, _, _ = _corridor_nav({})
    post = np.array([[0.24, 0.0], [0.25, 0.03], [0.25, -0.03]])  # 1 cm inside the margin, dead ahead
    assert not nav._reachable(np.array([1.0, 0.0]), post, leave=True)  # into it
    assert not nav._reachable(np.array([np.cos(1.0), np.sin(1.0)]), post, leave=True)  # past it, 57 deg off
    assert nav._reachable(np.array([-1.0, 0.3]), post, leave=True)  # away from it
    assert nav._reachable(np.array([0.0, 1.0]), post, leave=True)  # beside it, no closer
    assert not nav._reachable(np.array([-1.0, 0.3]), post)  # the exits' strict test
