import numpy as np
import pytest

from toponav.control.dwa import DWAConfig, DynamicWindow
from toponav.core.errors import ConfigError
from toponav.core.se2 import inverse, transform_points, wrap_angle
from toponav.core.types import Command, RobotSpec

ROBOT = RobotSpec(radius=0.25, max_speed=0.6, max_angular_speed=1.5, max_accel=1.0, max_angular_accel=3.0)


def arc_points(v, w, length, step=0.002):
    """Centre positions (K, 2) along the arc of (v, w) from the origin, densely."""
    if v <= 0:
        return np.zeros((1, 2))
    s = np.linspace(0.0, length, int(np.ceil(length / step)) + 1)
    if abs(w) < 1e-9:
        return np.stack([s, np.zeros_like(s)], axis=1)
    r = v / w
    phi = s / abs(r) * np.sign(w)
    return np.stack([r * np.sin(phi), r * (1 - np.cos(phi))], axis=1)


def min_dist(centres, pts):
    if len(pts) == 0:
        return np.inf
    d = np.hypot(centres[:, None, 0] - pts[None, :, 0], centres[:, None, 1] - pts[None, :, 1])
    return float(d.min())


def box_points(cx, cy, hw, hh, step=0.02):
    xs = np.arange(cx - hw, cx + hw + 1e-9, step)
    ys = np.arange(cy - hh, cy + hh + 1e-9, step)
    return np.concatenate(
        [
            np.stack([xs, np.full_like(xs, cy - hh)], 1),
            np.stack([xs, np.full_like(xs, cy + hh)], 1),
            np.stack([np.full_like(ys, cx - hw), ys], 1),
            np.stack([np.full_like(ys, cx + hw), ys], 1),
        ]
    )


def unicycle(pose, v, w, dt=0.1):
    x, y, th = pose
    if abs(w) < 1e-9:
        return np.array([x + v * dt * np.cos(th), y + v * dt * np.sin(th), th])
    r = v / w
    th2 = th + w * dt
    return np.array(
        [x + r * (np.sin(th2) - np.sin(th)), y - r * (np.cos(th2) - np.cos(th)), float(wrap_angle(th2))]
    )


FOV = np.deg2rad(270.0)


def visible(points_world, pose, max_range=10.0, fov=FOV):
    p = transform_points(inverse(pose), points_world)
    keep = (np.hypot(*p.T) < max_range) & (np.abs(np.arctan2(p[:, 1], p[:, 0])) <= fov / 2)
    return p[keep]


def test_follows_preferred_without_obstacles():
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    cmd = dwa.compute(0.3, 0.1, [3.0, 0.0], np.zeros((0, 2)), Command(0.35, 0.2))
    assert (cmd.v, cmd.w) == (0.35, 0.2)
    assert dwa.last.mode == "preferred"
    # Outside the window it is clipped to what the accelerations allow in one period.
    cmd = dwa.compute(0.0, 0.0, [3.0, 0.0], np.zeros((0, 2)), Command(0.6, 1.5))
    assert cmd.v == pytest.approx(0.1) and cmd.w == pytest.approx(0.3)
    # Far obstacles do not matter.
    far = box_points(6.0, 0.0, 0.5, 0.5)
    assert dwa.compute(0.3, 0.1, [3.0, 0.0], far, Command(0.35, 0.2)) == Command(0.35, 0.2)


def test_heads_for_target_without_preferred():
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    cmd = dwa.compute(0.3, 0.0, [2.0, 2.0], np.zeros((0, 2)))
    assert cmd.w > 0 and cmd.v > 0
    cmd = dwa.compute(0.3, 0.0, [2.0, -2.0], np.zeros((0, 2)))
    assert cmd.w < 0


@pytest.mark.parametrize("wall_x", [0.45, 0.6, 0.8, 1.0, 1.4])
@pytest.mark.parametrize("v_now,w_now", [(0.0, 0.0), (0.2, 0.5), (0.4, -0.3), (0.6, 0.0)])
def test_chosen_arc_never_collides_with_a_wall(wall_x, v_now, w_now):
    cfg = DWAConfig()
    dwa = DynamicWindow(cfg, ROBOT)
    ys = np.arange(-3, 3, 0.02)
    wall = np.stack([np.full_like(ys, wall_x), ys], axis=1)
    cmd = dwa.compute(v_now, w_now, [3.0, 0.0], wall, Command(0.6, 0.0))
    if dwa.last.mode == "stop":
        assert cmd.v == 0.0
        return
    length = float(dwa.required_length(np.array([cmd.v]))[0])
    clearance = min_dist(arc_points(cmd.v, cmd.w, length), wall)
    assert clearance >= ROBOT.radius + cfg.safety_margin - 1e-6


def test_admissible_flags_match_geometry():
    # Every arc the window marks admissible is clear when checked point by point, and vice versa.
    rng = np.random.default_rng(3)
    cfg = DWAConfig(v_samples=6, w_samples=9)
    dwa = DynamicWindow(cfg, ROBOT)
    r_safe = ROBOT.radius + cfg.safety_margin
    for _ in range(4):
        pts = rng.uniform([-1, -2], [2.5, 2], size=(80, 2))
        pts = pts[np.hypot(*pts.T) > r_safe + 0.01]
        dwa.compute(float(rng.uniform(0, 0.6)), float(rng.uniform(-1, 1)), [2.0, 0.0], pts)
        res = dwa.last
        lengths = dwa.required_length(res.candidates[:, 0])
        for (v, w), ok, length in zip(res.candidates, res.admissible, lengths):
            d = min_dist(arc_points(v, w, length, step=0.001), pts)
            if ok:
                assert d >= r_safe - 1e-6
            else:
                assert d <= r_safe + 1e-3


def test_drives_up_to_a_wall_and_stops_or_turns_without_touching():
    cfg = DWAConfig()
    dwa = DynamicWindow(cfg, ROBOT)
    ys = np.arange(-5, 5, 0.02)
    wall = np.stack([np.full_like(ys, 3.0), ys], axis=1)
    pose = np.zeros(3)
    v = w = 0.0
    gaps = []
    for _ in range(150):
        target = transform_points(inverse(pose), np.array([[6.0, 0.0]]))[0]  # behind the wall
        cmd = dwa.compute(v, w, target, visible(wall, pose), Command(0.6, 0.0))
        v, w = cmd.v, cmd.w
        pose = unicycle(pose, v, w)
        gaps.append(min_dist(pose[None, :2], wall))
    assert min(gaps) >= ROBOT.radius + cfg.safety_margin - 1e-6, "it came closer to the wall than allowed"
    # It ends stopped, or driving along the wall rather than into it.
    assert v < 0.05 or abs(np.cos(pose[2])) < 0.2


@pytest.mark.parametrize("offset", [0.0, 0.15, -0.2])
def test_steers_around_a_box(offset):
    cfg = DWAConfig()
    dwa = DynamicWindow(cfg, ROBOT)
    box = box_points(2.5, offset, 0.4, 0.4)
    goal = np.array([5.0, 0.0])
    pose = np.zeros(3)
    v = w = 0.0
    closest = np.inf
    for _ in range(400):
        target = transform_points(inverse(pose), goal[None, :])[0]
        cmd = dwa.compute(v, w, target, visible(box, pose))
        v, w = cmd.v, cmd.w
        pose = unicycle(pose, v, w)
        closest = min(closest, min_dist(pose[None, :2], box))
        if np.hypot(*(pose[:2] - goal)) < 0.3:
            break
    assert closest >= ROBOT.radius, "collision with the box"
    assert np.hypot(*(pose[:2] - goal)) < 0.3, f"did not reach the goal, ended at {pose}"


def test_stop_when_no_arc_is_safe():
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    ys = np.arange(-2, 2, 0.02)
    wall = np.stack([np.full_like(ys, 0.45), ys], axis=1)  # too close to brake from 0.6 m/s
    cmd = dwa.compute(0.6, 0.0, [0.0, 3.0], wall, Command(0.6, 0.0))
    assert dwa.last.mode == "stop"
    assert cmd.v == 0.0 and cmd.w > 0  # stop, and turn toward the target on the left


def test_blocked_with_the_target_dead_ahead_turns_to_the_freer_side():
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    ys = np.arange(-2, 2, 0.02)
    wall = np.stack([np.full_like(ys, 0.45), ys], axis=1)
    wall = np.vstack([wall, [[0.3, -0.5], [0.2, -0.6]]])  # clutter on the right as well
    cmd = dwa.compute(0.6, 0.0, [3.0, 0.0], wall, Command(0.6, 0.0))
    assert dwa.last.mode == "stop"
    assert cmd.v == 0.0 and cmd.w > 0  # not a zero turn (which would wait for ever): left, where there is room


def test_escapes_when_already_inside_the_margin():
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    side = np.array([[0.0, 0.27], [-0.1, 0.28], [-0.2, 0.28]])  # beside and behind, inside the margin
    cmd = dwa.compute(0.0, 0.0, [3.0, 0.0], side, Command(0.3, 0.0))
    assert cmd.v > 0  # not frozen
    length = float(dwa.required_length(np.array([cmd.v]))[0])
    d = min_dist(arc_points(cmd.v, cmd.w, length), side)
    assert d >= 0.27 - 1e-6  # it does not get closer


def test_config_validation():
    with pytest.raises(ConfigError):
        DWAConfig(sim_time=0.0)
    with pytest.raises(ConfigError):
        DWAConfig(safety_margin=1.0, clearance_cap=0.5)
    with pytest.raises(ConfigError):
        DWAConfig(v_samples=1)


def slot_walls(half_width, x0=0.3, x1=2.0, step=0.005):
    """Two walls along x from x0 to x1 at y = +-half_width: a door the robot faces."""
    xs = np.arange(x0, x1, step)
    left = np.stack([xs, np.full_like(xs, half_width)], 1)
    return np.concatenate([left, left * [1.0, -1.0]])


def test_squeeze_lets_the_robot_creep_into_a_door_barely_wider_than_it():
    """A 0.56 m door for a 0.5 m robot: with the 5 cm safety margin no forward arc is admissible;
    squeezing admits slow ones that keep 1 cm, and never faster than squeeze_speed."""
    pts = slot_walls(0.28, x0=0.15)
    plain = DynamicWindow(DWAConfig(), ROBOT)
    v = 0.0
    for _ in range(5):
        cmd = plain.compute(v, 0.0, np.array([2.0, 0.0]), pts, Command(0.3, 0.0))
        v = cmd.v
    assert cmd.v < 0.03  # creeps at two or three centimetres a second at most
    sq = DynamicWindow(DWAConfig(squeeze_margin=0.01, squeeze_speed=0.15), ROBOT)
    v = 0.0
    for _ in range(5):
        cmd = sq.compute(v, 0.0, np.array([2.0, 0.0]), pts, Command(0.3, 0.0))
        v = cmd.v
    assert sq.last.mode == "squeeze"
    assert 0.01 < cmd.v <= 0.15 + 1e-12
    # The chosen arc keeps at least the squeeze margin over its required length.
    centres = arc_points(cmd.v, cmd.w, float(sq.required_length(np.array([cmd.v]))[0]))
    assert min_dist(centres, pts) >= ROBOT.radius + 0.01 - 1e-6


def test_squeeze_margin_is_validated():
    with pytest.raises(ConfigError, match="squeeze_margin"):
        DWAConfig(squeeze_margin=0.2)
    with pytest.raises(ConfigError, match="clear_time"):
        DWAConfig(clear_time=-1.0)


def test_clear_time_shortens_the_admissibility_length_but_not_below_braking():
    d = DynamicWindow(DWAConfig(clear_time=0.5), ROBOT)
    full = DynamicWindow(DWAConfig(), ROBOT)
    v = np.array([0.0, 0.2, 0.6])
    assert np.all(d.required_length(v) <= full.required_length(v))
    braking = v * 0.1 + v * v / (2.0 * ROBOT.max_accel)
    assert np.all(d.required_length(v) >= braking - 1e-12)
    assert d.required_length(v)[2] == pytest.approx(0.6 * 0.5)


def test_only_spins_admissible_and_target_ahead_turns_instead_of_standing_still():
    """Wedged with a wall ahead inside the safety distance: the best-scored turn would be no turn;
    the window turns toward the freer side instead."""
    ys = np.arange(-1.0, 1.0, 0.01)
    wall = np.stack([np.full_like(ys, 0.27), ys], 1)
    xs = np.arange(-0.3, 0.27, 0.01)
    side = np.stack([xs, np.full_like(xs, 0.3)], 1)  # a wall on the left
    dwa = DynamicWindow(DWAConfig(), ROBOT)
    cmd = dwa.compute(0.0, 0.0, np.array([2.0, 0.0]), np.concatenate([wall, side]), None)
    assert cmd.v == 0.0
    assert abs(cmd.w) >= 0.05
