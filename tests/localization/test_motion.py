import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative, wrap_angle
from toponav.localization.motion import (
    motion_noise_std,
    odometry_delta,
    sample_motion_model_odometry,
)

ZERO = (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "increment",
    [
        (0.3, 0.1, 0.2),  # forward, drifting left, turning
        (-0.2, 0.0, 0.0),  # straight back
        (-0.004, 0.001, 0.05),  # a tiny step back while turning
        (0.0, 0.0, 1.0),  # in place
        (0.0, 0.5, -2.9),  # sideways with a large turn
    ],
)
def test_zero_noise_reproduces_the_odometry_increment(increment):
    rng = np.random.default_rng(0)
    odom_prev = np.array([1.0, -2.0, 2.5])
    odom_now = compose(odom_prev, np.array(increment))
    particles = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, -3.0], [-1.0, 2.0, 1.2]])
    out = sample_motion_model_odometry(particles, odom_prev, odom_now, ZERO, rng)
    # Each particle moved by exactly the odometry increment, in its own frame.
    inc = relative(odom_prev, odom_now)
    np.testing.assert_allclose(out, compose(particles, inc), atol=1e-12)
    np.testing.assert_allclose(relative(particles, out), np.broadcast_to(inc, (3, 3)), atol=1e-12)
    assert np.all((out[:, 2] >= -np.pi) & (out[:, 2] < np.pi))


def test_backwards_motion_is_not_a_half_turn_for_the_noise():
    fwd = motion_noise_std(*odometry_delta([0, 0, 0], [0.3, 0, 0]), (0.2, 0.2, 0.2, 0.2))
    back = motion_noise_std(*odometry_delta([0, 0, 0], [-0.3, 0, 0]), (0.2, 0.2, 0.2, 0.2))
    np.testing.assert_allclose(fwd, back, atol=1e-12)
    # A tiny step back while turning: rot1 ~ pi must not feed the noise.
    rot1, trans, rot2 = odometry_delta([0, 0, 0], [-0.004, 0.0, 0.1])
    assert abs(abs(rot1) - np.pi) < 1e-9 and trans < 0.01
    sd = motion_noise_std(rot1, trans, rot2, (0.2, 0.2, 0.2, 0.2))
    assert sd[0] < 0.01 and sd[2] == pytest.approx(np.sqrt(0.2 * 0.1**2 + 0.2 * 0.004**2))


def test_noise_statistics_match_the_model():
    alphas = (0.1, 0.05, 0.08, 0.02)
    rng = np.random.default_rng(42)
    n = 40_000
    odom_prev = np.zeros(3)
    odom_now = np.array([0.8, 0.3, 0.6])
    rot1, trans, rot2 = odometry_delta(odom_prev, odom_now)
    sd_r1, sd_t, sd_r2 = motion_noise_std(rot1, trans, rot2, alphas)
    # Thrun / AMCL: the alphas scale variances.
    assert sd_r1 == pytest.approx(np.sqrt(alphas[0] * rot1**2 + alphas[1] * trans**2))
    assert sd_t == pytest.approx(np.sqrt(alphas[2] * trans**2 + alphas[3] * (rot1**2 + rot2**2)))
    out = sample_motion_model_odometry(np.zeros((n, 3)), odom_prev, odom_now, alphas, rng)
    # Recover the sampled (rot1, trans, rot2) of every particle from its end pose.
    t_hat = np.hypot(out[:, 0], out[:, 1])
    r1_hat = np.arctan2(out[:, 1], out[:, 0])
    r2_hat = wrap_angle(out[:, 2] - r1_hat)
    tol = 4.0 / np.sqrt(n)  # a few standard errors, relative
    assert np.mean(t_hat) == pytest.approx(trans, abs=4 * sd_t / np.sqrt(n))
    assert np.mean(r1_hat) == pytest.approx(rot1, abs=4 * sd_r1 / np.sqrt(n))
    assert np.mean(r2_hat) == pytest.approx(rot2, abs=4 * sd_r2 / np.sqrt(n))
    assert np.std(t_hat) == pytest.approx(sd_t, rel=3 * tol)
    assert np.std(r1_hat) == pytest.approx(sd_r1, rel=3 * tol)
    assert np.std(r2_hat) == pytest.approx(sd_r2, rel=3 * tol)
    # Heading noise is the sum of the two independent rotation noises.
    assert np.var(out[:, 2] - odom_now[2]) == pytest.approx(sd_r1**2 + sd_r2**2, rel=6 * tol)


def test_deterministic_for_a_seed_and_validated():
    p = np.random.default_rng(1).normal(size=(50, 3))
    a = sample_motion_model_odometry(p, [0, 0, 0], [0.5, 0.1, 0.2], (0.2,) * 4, np.random.default_rng(7))
    b = sample_motion_model_odometry(p, [0, 0, 0], [0.5, 0.1, 0.2], (0.2,) * 4, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, compose(p, np.array([0.5, 0.1, 0.2])))
    with pytest.raises(ConfigError):
        sample_motion_model_odometry(p, [0, 0, 0], [1, 0, 0], (0.1, -0.1, 0, 0), np.random.default_rng(0))
    with pytest.raises(ValueError):
        sample_motion_model_odometry(p[:, :2], [0, 0, 0], [1, 0, 0], ZERO, np.random.default_rng(0))
