import math

import numpy as np
import pytest

from toponav.core.types import LidarSpec
from toponav.sim.lidar import LidarSim
from toponav.sim.world import World


@pytest.fixture
def world(make_box):
    # Free interior: x in [0.05, 5.95], y in [0.05, 3.95] (one-cell walls of 0.05 m).
    return World(make_box(6.0, 4.0, 0.05))


def test_noise_free_ranges_match_the_walls(world):
    spec = LidarSpec(beams=4, fov_deg=360.0, max_range=10.0, range_noise=0.0)
    lidar = LidarSim(spec, world, np.random.default_rng(0))
    scan = lidar.scan(np.array([2.0, 1.0, 0.0]))
    # Beams at -pi, -pi/2, 0, pi/2 in the laser frame.
    np.testing.assert_allclose(scan.angles, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    np.testing.assert_allclose(scan.ranges, [1.95, 0.95, 3.95, 2.95], atol=1e-9)
    # Facing the east wall at a known distance, with the laser 0.2 m ahead of the base.
    spec = LidarSpec(beams=1, fov_deg=10.0, range_noise=0.0, T_base_laser=(0.2, 0.0, 0.0))
    scan = LidarSim(spec, world, np.random.default_rng(0)).scan((3.0, 2.0, 0.0))
    assert scan.ranges[0] == pytest.approx(5.95 - 3.2, abs=1e-9)
    assert np.array_equal(scan.T_base_laser, [0.2, 0.0, 0.0])
    # The scan's endpoints in base_link land on the walls.
    full = LidarSim(LidarSpec(beams=90, range_noise=0.0), world, np.random.default_rng(0))
    pose = np.array([2.5, 1.5, 0.3])
    s = full.scan(pose)
    pts = s.points_base()
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    xw = pose[0] + c * pts[:, 0] - sn * pts[:, 1]
    yw = pose[1] + sn * pts[:, 0] + c * pts[:, 1]
    on_wall = np.minimum.reduce([np.abs(xw - 0.05), np.abs(xw - 5.95), np.abs(yw - 0.05), np.abs(yw - 3.95)])
    assert np.all(on_wall < 1e-6)


def test_max_range_when_nothing_is_hit(world):
    spec = LidarSpec(beams=1, fov_deg=10.0, max_range=1.0, range_noise=0.05)
    scan = LidarSim(spec, world, np.random.default_rng(0)).scan((3.0, 2.0, 0.0))
    assert scan.ranges[0] == 1.0
    assert not scan.valid()[0]


def test_noise_dropouts_and_spurious_returns(world):
    spec = LidarSpec(beams=360, fov_deg=360.0, range_noise=0.02, dropout_prob=0.2, max_range_prob=0.1)
    lidar = LidarSim(spec, world, np.random.default_rng(5))
    clean = lidar.true_ranges((3.0, 2.0, 0.1))
    scans = np.array([lidar.scan((3.0, 2.0, 0.1)).ranges for _ in range(30)])
    nan = np.isnan(scans)
    assert nan.mean() == pytest.approx(0.2, abs=0.02)
    finite = scans[~nan]
    assert np.all((finite >= spec.min_range) & (finite <= spec.max_range))
    spurious = ~nan & (scans == spec.max_range)
    assert spurious.mean() == pytest.approx(0.1 * 0.8, abs=0.015)
    hits = ~nan & ~spurious
    err = (scans - clean[None, :])[hits]
    assert np.mean(err) == pytest.approx(0.0, abs=0.002)
    assert np.std(err) == pytest.approx(0.02, rel=0.1)


def test_clipped_to_min_range(make_box):
    world = World(make_box(6.0, 4.0, 0.05))
    spec = LidarSpec(beams=1, fov_deg=10.0, min_range=0.3, range_noise=0.0)
    scan = LidarSim(spec, world, np.random.default_rng(0)).scan((5.8, 2.0, 0.0))  # wall 0.15 m ahead
    assert scan.ranges[0] == pytest.approx(0.3)


def test_same_seed_same_scans(world):
    spec = LidarSpec(beams=50, range_noise=0.05, dropout_prob=0.1)
    a = LidarSim(spec, world, np.random.default_rng(9)).scan((2.0, 2.0, 1.0)).ranges
    b = LidarSim(spec, world, np.random.default_rng(9)).scan((2.0, 2.0, 1.0)).ranges
    c = LidarSim(spec, world, np.random.default_rng(10)).scan((2.0, 2.0, 1.0)).ranges
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, c, equal_nan=True)
