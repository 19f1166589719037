import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose
from toponav.core.types import LaserScan
from toponav.localization.sensor_models import (
    SENSOR_MODELS,
    LikelihoodFieldConfig,
    LikelihoodFieldModel,
    subsample_beams,
)
from toponav.maps.distance import LikelihoodField, distance_field
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.raycast import Raycaster


def _reference_score(grid, cfg, particles, scan):
    """AMCL's likelihood_field model written plainly, beam by beam."""
    dist = np.minimum(distance_field(grid.occupied, grid.resolution), cfg.max_dist)
    n = scan.ranges.size
    if n > cfg.max_beams:
        idx = np.unique(np.round(np.linspace(0, n - 1, cfg.max_beams)).astype(int))
    else:
        idx = np.arange(n)
    out = np.empty(len(particles))
    for i, pose in enumerate(particles):
        T_map_laser = compose(pose, scan.T_base_laser)
        p = 1.0
        for j in idx:
            r, a = scan.ranges[j], scan.angles[j]
            if not np.isfinite(r) or r >= scan.range_max or r <= scan.range_min:
                continue
            hit = T_map_laser[:2] + r * np.array([np.cos(T_map_laser[2] + a), np.sin(T_map_laser[2] + a)])
            cell = grid.geometry.world_to_cell(hit)
            z = dist[cell[0], cell[1]] if grid.geometry.contains(cell) else cfg.max_dist
            pz = cfg.z_hit * np.exp(-(z**2) / (2 * cfg.sigma_hit**2)) + cfg.z_rand / scan.range_max
            p += pz**3
        out[i] = p
    return out


@pytest.fixture(scope="module")
def rotated_world():
    rng = np.random.default_rng(2)
    occ = np.zeros((60, 80), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[rng.integers(0, 60, 25), rng.integers(0, 80, 25)] = True
    return OccupancyGrid(np.where(occ, 100, 0).astype(np.int8), GridGeometry(0.1, (-1.0, 2.0, 0.4), (60, 80)))


def test_kernel_matches_the_plain_reference(rotated_world):
    grid = rotated_world
    rng = np.random.default_rng(8)
    cfg = LikelihoodFieldConfig(max_beams=25, sigma_hit=0.15, z_hit=0.7, z_rand=0.3, max_dist=1.0)
    model = LikelihoodFieldModel(LikelihoodField(grid, cfg.max_dist), cfg)
    angles = np.linspace(-2.0, 2.0, 97)
    ranges = rng.uniform(0.0, 7.0, angles.size)
    ranges[::5] = 6.0  # no return
    ranges[1::11] = np.nan  # invalid
    ranges[2::13] = 0.01  # below range_min
    scan = LaserScan(ranges, angles, range_min=0.05, range_max=6.0, T_base_laser=np.array([0.2, -0.1, 0.3]))
    xmin, xmax, ymin, ymax = grid.geometry.bounds()
    # Particles over (and beyond) the map, so many endpoints fall off it.
    particles = np.column_stack(
        [
            rng.uniform(xmin - 1, xmax + 1, 60),
            rng.uniform(ymin - 1, ymax + 1, 60),
            rng.uniform(-np.pi, np.pi, 60),
        ]
    )
    ref = _reference_score(grid, cfg, particles, scan)
    serial = model.score(particles, scan, parallel=False)
    threaded = model.score(particles, scan, parallel=True)
    np.testing.assert_allclose(serial, ref, rtol=2e-6)
    np.testing.assert_array_equal(serial, threaded)
    assert np.all(serial >= 1.0)
    assert np.ptp(serial) > 0.5  # the scores really differ between particles


def test_endpoints_and_subsampling():
    idx = subsample_beams(360, 60)
    assert idx.size == 60 and idx[0] == 0 and idx[-1] == 359 and np.all(np.diff(idx) > 0)
    np.testing.assert_array_equal(subsample_beams(40, 60), np.arange(40))
    scan = LaserScan(
        np.array([1.0, 10.0, np.nan, 2.0]),
        np.array([0.0, 0.5, 1.0, np.pi / 2]),
        range_min=0.1,
        range_max=10.0,
        T_base_laser=np.array([0.5, 0.0, 0.0]),
    )
    model = LikelihoodFieldModel(
        LikelihoodField(OccupancyGrid.from_masks(np.zeros((4, 4), bool), 1.0)), LikelihoodFieldConfig()
    )
    np.testing.assert_allclose(model.endpoints(scan), [[1.5, 0.0], [0.5, 2.0]], atol=1e-12)
    # No usable beam: every particle scores exactly 1.
    empty = LaserScan(np.full(4, 10.0), scan.angles, 0.1, 10.0)
    np.testing.assert_array_equal(model.score(np.zeros((3, 3)), empty), np.ones(3))


def test_true_pose_scores_best(rooms):
    model = LikelihoodFieldModel(LikelihoodField(rooms), LikelihoodFieldConfig())
    truth = np.array([2.0, 1.5, 0.4])
    beams = np.linspace(-np.pi, np.pi, 360, endpoint=False)
    ranges = Raycaster(rooms).cast_poses(truth, beams, 8.0)
    scan = LaserScan(ranges, beams, 0.05, 8.0)
    offsets = np.array([[0, 0, 0], [0.3, 0, 0], [0, -0.3, 0], [0, 0, 0.2], [0.5, 0.5, -0.3]])
    s = model.score(truth + offsets, scan)
    assert np.argmax(s) == 0 and s[0] > 1.0 + 0.5 * 60 * 0.55**3


def test_config_validation_and_registry(rooms):
    with pytest.raises(ConfigError):
        LikelihoodFieldConfig(sigma_hit=0.0)
    with pytest.raises(ConfigError):
        LikelihoodFieldConfig(max_beams=0)
    with pytest.raises(ConfigError):
        LikelihoodFieldConfig(z_hit=0.0, z_rand=0.0)
    with pytest.raises(ConfigError):
        LikelihoodFieldModel(LikelihoodField(rooms, 1.0), LikelihoodFieldConfig(max_dist=2.0))
    assert SENSOR_MODELS.get("likelihood_field") is LikelihoodFieldModel
