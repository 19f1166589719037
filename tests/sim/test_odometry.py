import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative, wrap_angle
from toponav.sim.odometry import WheelOdometry, decompose_increment


def _random_walk(rng, n=200):
    """True poses with forward, backward, turning and in-place motion."""
    poses = [np.array([1.0, -2.0, 0.4])]
    for k in range(n):
        v = rng.uniform(-0.3, 0.6) if k % 7 else 0.0
        w = rng.uniform(-1.5, 1.5)
        p = poses[-1]
        d = compose(p, np.array([v * 0.1, 0.0, w * 0.1]))
        poses.append(d)
    return np.array(poses)


def test_noise_free_odometry_is_exact():
    rng = np.random.default_rng(0)
    poses = _random_walk(rng)
    start = np.array([0.5, 0.5, -1.0])
    odom = WheelOdometry((0.0, 0.0, 0.0, 0.0), np.random.default_rng(1), start=start)
    odom.update(poses[0])
    for p in poses[1:]:
        odom.update(p)
    expected = compose(start, relative(poses[0], poses[-1]))
    np.testing.assert_allclose(odom.pose[:2], expected[:2], atol=1e-9)
    assert wrap_angle(odom.pose[2] - expected[2]) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    "prev,curr,want",
    [
        ((0, 0, 0), (1, 0, 0), (0.0, 1.0, 0.0)),
        ((0, 0, 0), (-1, 0, 0), (0.0, -1.0, 0.0)),  # backwards: negative trans, no half-turn
        ((0, 0, 0), (0, 0, 1.0), (0.0, 0.0, 1.0)),  # in place: all in rot2
        ((1, 1, math.pi / 2), (1, 2, math.pi), (0.0, 1.0, math.pi / 2)),
        ((0, 0, 0), (1, 1, math.pi / 2), (math.pi / 4, math.sqrt(2), math.pi / 4)),
    ],
)
def test_decompose_increment(prev, curr, want):
    assert decompose_increment(prev, curr) == pytest.approx(want, abs=1e-12)


def test_noise_statistics_follow_the_four_alphas():
    a1, a2, a3, a4 = 0.02, 0.01, 0.04, 0.03
    n = 4000
    rng = np.random.default_rng(7)
    # One straight 1 m increment: rot1, rot2 var = a2, trans var = a3.
    ends = np.empty((n, 3))
    for i in range(n):
        o = WheelOdometry((a1, a2, a3, a4), rng)
        o.apply(0.0, 1.0, 0.0)
        ends[i] = o.pose
    assert np.var(ends[:, 2]) == pytest.approx(2 * a2, rel=0.1)
    along = np.hypot(ends[:, 0], ends[:, 1])
    assert np.mean(along) == pytest.approx(1.0, abs=0.01)
    assert np.var(along) == pytest.approx(a3, rel=0.1)
    # A pure rotation of pi/2: heading var = a1 * rot2^2, translation var = a4 * rot2^2.
    rot = math.pi / 2
    for i in range(n):
        o = WheelOdometry((a1, a2, a3, a4), rng)
        o.apply(0.0, 0.0, rot)
        ends[i] = o.pose
    assert np.var(ends[:, 2]) == pytest.approx(a1 * rot**2, rel=0.1)
    assert np.var(np.hypot(ends[:, 0], ends[:, 1]) * np.sign(ends[:, 0])) == pytest.approx(
        a4 * rot**2, rel=0.1
    )


def test_zero_motion_adds_no_noise_and_seed_repeats():
    o = WheelOdometry((0.1, 0.1, 0.1, 0.1), np.random.default_rng(0))
    o.update((1.0, 1.0, 0.0))
    o.update((1.0, 1.0, 0.0))
    assert np.all(o.pose == 0.0)
    poses = _random_walk(np.random.default_rng(2), 50)
    runs = []
    for _ in range(2):
        o = WheelOdometry((0.05, 0.01, 0.05, 0.01), np.random.default_rng(11))
        for p in poses:
            o.update(p)
        runs.append(o.pose)
    assert np.array_equal(runs[0], runs[1])
    truth = relative(poses[0], poses[-1])
    assert not np.allclose(runs[0], truth, atol=1e-6)  # the noise is there


def test_bad_alphas_raise():
    with pytest.raises(ConfigError):
        WheelOdometry((0.1, 0.1, 0.1), np.random.default_rng(0))
    with pytest.raises(ConfigError):
        WheelOdometry((0.1, -0.1, 0.1, 0.1), np.random.default_rng(0))
