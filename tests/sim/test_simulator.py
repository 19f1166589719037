import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import relative
from toponav.core.types import Command, LidarSpec, RobotSpec
from toponav.sim.simulator import Simulator
from toponav.sim.world import World


@pytest.fixture
def world(make_box):
    return World(make_box(8.0, 6.0, 0.05))


def _drive(sim, n=60):
    obs = []
    for k in range(n):
        obs.append(sim.observe())
        sim.step(Command(0.5, 0.6 * np.sin(0.1 * k)))
    return obs


def test_same_seed_same_run_and_different_seed_differs(world):
    spec = RobotSpec(lidar=LidarSpec(beams=60, range_noise=0.03, dropout_prob=0.05))
    runs = []
    for seed in (4, 4, 5):
        sim = Simulator(world, spec, (2.0, 3.0, 0.0), np.random.default_rng(seed))
        obs = _drive(sim)
        runs.append((sim.trajectory, np.array([o.odom for o in obs]), np.array([o.scan.ranges for o in obs])))
    (t0, o0, s0), (t1, o1, s1), (t2, o2, s2) = runs
    assert np.array_equal(t0, t1) and np.array_equal(o0, o1) and np.array_equal(s0, s1, equal_nan=True)
    assert np.array_equal(t0, t2)  # the truth is deterministic given the commands
    assert not np.array_equal(o0, o2)
    assert not np.array_equal(s0, s2, equal_nan=True)


def test_lidar_settings_do_not_change_the_odometry_noise(world):
    odoms = []
    for beams in (30, 300):
        spec = RobotSpec(lidar=LidarSpec(beams=beams, range_noise=0.05))
        sim = Simulator(world, spec, (2.0, 3.0, 0.0), np.random.default_rng(1))
        _drive(sim, 40)
        odoms.append(sim.odom)
    assert np.array_equal(odoms[0], odoms[1])


def test_observations_time_odometry_and_scan_cadence(world):
    spec = RobotSpec(odom_alphas=(0.0, 0.0, 0.0, 0.0), lidar=LidarSpec(beams=20))
    sim = Simulator(world, spec, (2.0, 3.0, 0.5), np.random.default_rng(0), dt=0.05, scan_every=3)
    first = sim.observe()
    assert sim.observe() is first  # no new randomness drawn between steps
    obs = _drive(sim, 10)
    assert [o.scan is not None for o in obs] == [k % 3 == 0 for k in range(10)]
    assert [o.t for o in obs] == pytest.approx([0.05 * k for k in range(10)])
    assert sim.t == pytest.approx(0.5) and sim.steps == 10
    traj = sim.trajectory
    assert traj.shape == (11, 3)
    np.testing.assert_array_equal(traj[-1], sim.truth)
    # Noise-free odometry: T_odom_base is the true motion since the start.
    np.testing.assert_allclose(sim.odom, relative(traj[0], traj[-1]), atol=1e-9)
    assert sim.distance_travelled == pytest.approx(
        np.sum(np.hypot(*np.diff(traj[:, :2], axis=0).T)), rel=1e-3
    )


def test_collisions_are_logged(world):
    sim = Simulator(world, RobotSpec(), (7.0, 3.0, 0.0), np.random.default_rng(0))
    for _ in range(30):
        sim.step(Command(0.6, 0.0))
    assert sim.collision_count == 1
    assert sim.collisions[0][0] > 0.0
    assert sim.truth[0] <= 7.95 - 0.25 + 1e-9


def test_bad_configuration_raises(world):
    with pytest.raises(ConfigError):
        Simulator(world, RobotSpec(), (2.0, 3.0, 0.0), np.random.default_rng(0), dt=0.0)
    with pytest.raises(ConfigError):
        Simulator(world, RobotSpec(), (2.0, 3.0, 0.0), np.random.default_rng(0), scan_every=0)
    with pytest.raises(ConfigError):
        Simulator(world, RobotSpec(), (0.1, 3.0, 0.0), np.random.default_rng(0))
