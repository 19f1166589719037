import numpy as np
import pytest

from toponav.control.follower import PurePursuit, PurePursuitConfig
from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle


def step(pose, cmd, dt=0.1):
    x, y, th = pose
    if abs(cmd.w) < 1e-9:
        return np.array([x + cmd.v * dt * np.cos(th), y + cmd.v * dt * np.sin(th), th])
    r = cmd.v / cmd.w
    th2 = th + cmd.w * dt
    return np.array(
        [x + r * (np.sin(th2) - np.sin(th)), y - r * (np.cos(th2) - np.cos(th)), float(wrap_angle(th2))]
    )


def drive(pp, pose, path, steps=600):
    poses = [pose]
    progress = [pp.progress]
    for _ in range(steps):
        cmd, reached, carrot = pp.compute(pose, path)
        assert abs(cmd.v) <= pp.config.max_speed + 1e-12
        assert abs(cmd.w) <= pp.config.max_angular_speed + 1e-12
        if reached:
            assert cmd.v == 0.0 and cmd.w == 0.0
            return np.array(poses), np.array(progress), True
        pose = step(pose, cmd)
        poses.append(pose)
        progress.append(pp.progress)
    return np.array(poses), np.array(progress), False


def dist_to_polyline(p, path):
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return np.min(np.hypot(*(a + t[:, None] * ab - p).T))


def test_converges_onto_straight_path_and_stops_at_goal():
    path = np.stack([np.linspace(0, 6, 61), np.zeros(61)], axis=1)
    pp = PurePursuit(PurePursuitConfig())
    poses, progress, reached = drive(pp, np.array([0.0, 0.8, 0.0]), path)
    assert reached
    assert np.hypot(*(poses[-1, :2] - path[-1])) <= pp.config.goal_tolerance
    cross = np.abs(poses[:, 1])
    assert cross[len(cross) // 2 :].max() < 0.1  # converged onto the line
    assert np.all(np.diff(progress) >= 0)


def test_loop_path_is_not_reached_at_its_start():
    # A closed square: it ends where it starts. Tracking progress, the robot goes all the way round.
    corners = np.array([[0, 0], [3, 0], [3, 3], [0, 3], [0, 0]], dtype=float)
    path = np.concatenate(
        [np.linspace(corners[i], corners[i + 1], 31)[:-1] for i in range(4)] + [corners[-1:]]
    )
    pp = PurePursuit()
    cmd, reached, carrot = pp.compute(np.array([0.0, 0.0, 0.0]), path)
    assert not reached and cmd.v > 0
    np.testing.assert_allclose(carrot, [0.6, 0.0], atol=1e-9)
    poses, progress, reached = drive(pp, np.array([0.0, 0.0, 0.0]), path, steps=1000)
    assert reached
    total = np.hypot(*np.diff(path, axis=0).T).sum()
    assert progress[-1] > total - 0.6
    # It visited the far corner.
    assert np.min(np.hypot(poses[:, 0] - 3, poses[:, 1] - 3)) < 0.5


def test_hairpin_never_jumps_to_the_return_leg():
    # Out along y=0, back along y=0.4: the return leg is closer than the lookahead.
    out = np.stack([np.linspace(0, 4, 41), np.zeros(41)], axis=1)
    back = np.stack([np.linspace(4, 0, 41), np.full(41, 0.4)], axis=1)
    path = np.concatenate([out, back])
    pp = PurePursuit()
    # Start nearer the return leg than the outbound one.
    poses, progress, reached = drive(pp, np.array([0.3, 0.25, 0.0]), path, steps=1000)
    assert reached
    assert poses[:, 0].max() > 3.5  # it went round the hairpin rather than cutting across
    assert np.all(np.diff(progress) >= 0)


def test_rotates_in_place_when_carrot_behind():
    path = np.array([[0.0, 0.0], [5.0, 0.0]])
    pp = PurePursuit()
    cmd, reached, _ = pp.compute(np.array([0.0, 0.0, np.pi]), path)  # facing away
    assert not reached
    assert cmd.v == 0.0 and abs(cmd.w) == pp.config.max_angular_speed
    pp.reset()
    cmd, _, _ = pp.compute(np.array([0.0, 0.0, -np.pi / 2]), path)  # carrot on the left
    assert cmd.v == 0.0 and cmd.w > 0


def test_slows_down_near_goal_and_curvature_sign():
    path = np.array([[0.0, 0.0], [10.0, 0.0]])
    pp = PurePursuit()
    far, _, _ = pp.compute(np.array([1.0, 0.0, 0.0]), path)
    pp.reset()
    near, _, _ = pp.compute(np.array([9.5, 0.0, 0.0]), path)
    assert far.v == pytest.approx(pp.config.max_speed)
    assert 0 < near.v < far.v
    pp.reset()
    left, _, _ = pp.compute(np.array([1.0, -0.3, 0.0]), path)  # path on the robot's left
    assert left.w > 0
    pp.reset()
    right, _, _ = pp.compute(np.array([1.0, 0.3, 0.0]), path)
    assert right.w < 0


def test_new_path_restarts_progress_and_reset():
    pp = PurePursuit()
    a = np.array([[0.0, 0.0], [5.0, 0.0]])
    pp.compute(np.array([2.0, 0.0, 0.0]), a)
    assert pp.progress == pytest.approx(2.0)
    pp.compute(np.array([1.0, 0.0, 0.0]), a)  # never backwards
    assert pp.progress == pytest.approx(2.0)
    b = np.array([[0.0, 1.0], [5.0, 1.0]])
    pp.compute(np.array([1.0, 1.0, 0.0]), b)
    assert pp.progress == pytest.approx(1.0)
    pp.reset()
    assert pp.progress == 0.0


def test_single_point_path_and_errors():
    pp = PurePursuit()
    cmd, reached, carrot = pp.compute(np.array([0.0, 0.0, 0.0]), np.array([[2.0, 0.0]]))
    assert not reached and cmd.v > 0 and cmd.w == pytest.approx(0.0)
    np.testing.assert_array_equal(carrot, [2.0, 0.0])
    _, reached, _ = pp.compute(np.array([1.9, 0.0, 0.0]), np.array([[2.0, 0.0]]))
    assert reached
    with pytest.raises(ConfigError):
        PurePursuitConfig(lookahead=0.0)
    with pytest.raises(ConfigError):
        pp.compute(np.zeros(2), np.zeros((2, 2)))
