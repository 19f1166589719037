import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import Command, RobotSpec
from toponav.sim.robot import DiffDriveRobot
from toponav.sim.world import World


@pytest.fixture
def world(make_box):
    return World(make_box(6.0, 4.0, 0.05))


def test_driving_into_a_wall_stops_records_and_never_overlaps(world, exact_distance):
    spec = RobotSpec(radius=0.25, max_speed=0.6)
    robot = DiffDriveRobot(spec, world, (4.0, 2.0, 0.0))
    poses = []
    collided = []
    for _ in range(60):  # 6 s at 0.6 m/s would be 3.6 m; the east wall is ~1.7 m away
        collided.append(robot.step(Command(0.6, 0.0), 0.1))
        poses.append(robot.pose)
    poses = np.array(poses)
    assert any(collided)
    first = collided.index(True)
    assert not any(collided[:first])
    assert collided[-1] and robot.v == 0.0 and robot.w == 0.0  # still pushing: still stuck
    # After the contact it may only creep (accelerating again from rest), never back off.
    assert np.all(np.diff(poses[first:, 0]) >= 0.0)
    assert poses[-1, 0] - poses[first, 0] < 0.06 + 1e-9  # less than the step that collided
    assert np.all(poses[:, 1:] == poses[0, 1:])
    assert robot.collision_count == 1  # one contact ...
    assert robot.collision_steps == sum(collided) > 3  # ... of many colliding steps
    t, x, y = robot.collisions[0]
    assert t == pytest.approx(0.1 * (first + 1))
    assert (x, y) == pytest.approx(tuple(poses[first, :2]))
    # Never overlapping a solid cell, and stopped close to the wall (east wall face at x = 5.95).
    assert np.all(exact_distance(world.grid, poses[:, :2]) >= spec.radius)
    assert 5.95 - spec.radius - 0.02 < poses[-1, 0] <= 5.95 - spec.radius + 1e-9


def test_turning_in_place_and_backing_away_work_after_a_collision(world):
    def pushed():
        r = DiffDriveRobot(RobotSpec(), world, (5.0, 2.0, 0.0))
        for _ in range(40):
            r.step(Command(0.5, 0.0), 0.1)
        assert r.in_contact and r.collision_count == 1
        return r

    robot = pushed()
    x_stuck = robot.pose[0]
    for _ in range(10):
        assert not robot.step(Command(0.0, 1.0), 0.1)
    assert robot.pose[0] == pytest.approx(x_stuck)
    assert robot.pose[2] > 0.5
    robot2 = pushed()
    for _ in range(10):
        assert not robot2.step(Command(-0.5, 0.0), 0.1)
    assert robot2.pose[0] < x_stuck - 0.1
    assert robot2.collision_count == 1 and not robot2.in_contact
    for _ in range(30):  # a second run into the wall is a second contact
        robot2.step(Command(0.5, 0.0), 0.1)
    assert robot2.collision_count == 2


def test_speed_and_acceleration_limits(world):
    spec = RobotSpec(max_speed=0.6, max_angular_speed=1.0, max_accel=0.5, max_angular_accel=2.0)
    robot = DiffDriveRobot(spec, world, (1.0, 2.0, 0.0))
    robot.step(Command(5.0, 9.0), 0.1)
    assert robot.v == pytest.approx(0.05)
    assert robot.w == pytest.approx(0.2)
    vs, ws = [], []
    for _ in range(30):
        robot.step(Command(5.0, 9.0), 0.1)
        vs.append(robot.v)
        ws.append(robot.w)
    assert max(vs) == pytest.approx(0.6) and max(ws) == pytest.approx(1.0)
    assert np.all(np.diff([0.05, *vs]) <= 0.05 + 1e-12)
    robot.step(Command(-5.0, -9.0), 0.1)  # braking is limited too
    assert robot.v == pytest.approx(0.55) and robot.w == pytest.approx(0.8)


def test_exact_arc_integration(world):
    spec = RobotSpec(max_accel=1e3, max_angular_accel=1e3)
    robot = DiffDriveRobot(spec, world, (2.0, 1.0, 0.3))
    v, w, dt, n = 0.4, 0.5, 0.1, 20
    for _ in range(n):
        robot.step(Command(v, w), dt)
    T = n * dt
    th = 0.3 + w * T
    x = 2.0 + v / w * (math.sin(th) - math.sin(0.3))
    y = 1.0 - v / w * (math.cos(th) - math.cos(0.3))
    np.testing.assert_allclose(robot.pose, [x, y, th], atol=1e-12)
    assert robot.distance_travelled == pytest.approx(v * T)
    assert robot.t == pytest.approx(T)


def test_start_in_collision_or_bad_dt_raises(world):
    with pytest.raises(ConfigError):
        DiffDriveRobot(RobotSpec(radius=0.25), world, (0.2, 2.0, 0.0))
    robot = DiffDriveRobot(RobotSpec(), world, (3.0, 2.0, 0.0))
    with pytest.raises(ConfigError):
        robot.step(Command(0.1, 0.0), 0.0)


def test_a_long_step_cannot_tunnel_through_a_thin_wall(make_box):
    grid = make_box(6.0, 4.0, 0.05)
    data = grid.data.copy()
    data[:, 60] = 100  # a one-cell wall at x = 3.0 .. 3.05
    w = World(grid.with_data(data))
    spec = RobotSpec(radius=0.2, max_speed=20.0, max_accel=1e3)
    robot = DiffDriveRobot(spec, w, (2.0, 2.0, 0.0))
    assert robot.step(Command(20.0, 0.0), 0.1)  # would land at x = 4.0, beyond the wall
    assert robot.pose[0] == pytest.approx(2.0)
