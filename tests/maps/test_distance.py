import numpy as np
import pytest
from scipy import ndimage

from toponav.core.errors import ConfigError
from toponav.maps.distance import LikelihoodField, distance_field
from toponav.maps.grid import GridGeometry, OccupancyGrid


def _brute_force(mask: np.ndarray, res: float) -> np.ndarray:
    targets = np.argwhere(mask).astype(np.float64)
    rc = np.argwhere(np.ones(mask.shape, bool)).astype(np.float64)
    d2 = ((rc[:, None, :] - targets[None, :, :]) ** 2).sum(-1).min(1)
    return np.sqrt(d2).reshape(mask.shape) * res


def test_distance_field_matches_brute_force_and_scipy():
    rng = np.random.default_rng(3)
    mask = rng.random((37, 53)) < 0.02
    mask[5, 7] = True
    d = distance_field(mask, 0.05)
    assert d.dtype == np.float64 and d.shape == mask.shape
    np.testing.assert_allclose(d, _brute_force(mask, 0.05), rtol=0, atol=1e-12)
    np.testing.assert_allclose(d, ndimage.distance_transform_edt(~mask) * 0.05, rtol=0, atol=1e-12)
    assert np.all(d[mask] == 0.0)


def test_distance_field_exact_over_long_distances():
    # One target in a corner: distances up to ~1400 cells, where a float32
    # transform alone would be off by more than 1e-6 m at 1 m cells.
    mask = np.zeros((1000, 1000), bool)
    mask[0, 0] = True
    d = distance_field(mask, 1.0)
    r, c = np.mgrid[0:1000, 0:1000]
    np.testing.assert_allclose(d, np.hypot(r, c), rtol=0, atol=1e-9)


def test_distance_field_agrees_with_scipy_beyond_the_float32_range():
    mask = np.zeros((3, 2600), bool)
    mask[1, 0] = True
    d = distance_field(mask, 0.1)
    ref = ndimage.distance_transform_edt(~mask) * 0.1
    assert np.abs(d - ref).max() < 1e-6


def test_distance_field_edge_cases():
    assert np.all(np.isinf(distance_field(np.zeros((4, 5), bool), 0.1)))
    assert np.all(distance_field(np.ones((4, 5), bool), 0.1) == 0.0)
    with pytest.raises(ConfigError):
        distance_field(np.zeros((4, 5), bool), 0.0)
    with pytest.raises(ValueError):
        distance_field(np.zeros(5, bool), 0.1)


def test_likelihood_field_clips_and_ignores_unknown():
    occ = np.zeros((40, 60), bool)
    occ[20, 30] = True
    unknown = np.zeros_like(occ)
    unknown[:, :5] = True
    grid = OccupancyGrid.from_masks(occ, 0.1, origin=(1.0, -2.0, 0.0), unknown=unknown)
    lf = LikelihoodField(grid, max_dist=1.5)
    assert lf.dist.dtype == np.float32 and lf.dist.flags.c_contiguous and not lf.dist.flags.writeable
    assert lf.geometry is grid.geometry
    ref = np.minimum(distance_field(occ, 0.1), 1.5)
    np.testing.assert_allclose(lf.dist, ref, rtol=1e-6, atol=1e-6)
    assert lf.dist.max() == pytest.approx(1.5)
    # Unknown cells are not obstacles: the left columns are far from the single obstacle.
    assert np.all(lf.dist[:, :5] == np.float32(1.5))
    # Point queries: the obstacle's centre reads 0, off the map reads max_dist.
    centre = grid.geometry.cell_to_world(np.array([20, 30]))
    q = lf.distance_at(np.array([centre, centre + [0.5, 0.0], [-100.0, 0.0]]))
    np.testing.assert_allclose(q, [0.0, 0.5, 1.5], atol=1e-6)


def test_likelihood_field_without_obstacles_and_rotated_grid():
    grid = OccupancyGrid(np.zeros((10, 12), np.int8), GridGeometry(0.2, (0.0, 0.0, 0.7), (10, 12)))
    lf = LikelihoodField(grid)
    assert np.all(lf.dist == np.float32(2.0))
    with pytest.raises(ConfigError):
        LikelihoodField(grid, max_dist=-1.0)
