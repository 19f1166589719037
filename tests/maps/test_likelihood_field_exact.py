"""The likelihood field's clipped transform is exact: it agrees with SciPy's EDT to float32 rounding."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from toponav.maps import distance as D
from toponav.maps._distance_kernels import clipped_sq_distance
from toponav.maps.grid import GridGeometry, OccupancyGrid


def _grid(occ: np.ndarray, res: float) -> OccupancyGrid:
    return OccupancyGrid(np.where(occ, 100, 0).astype(np.int8), GridGeometry(res, (0.0, 0.0, 0.0), occ.shape))


@pytest.mark.parametrize(
    ("shape", "density", "res", "max_dist"),
    [
        ((50, 70), 0.01, 0.05, 2.0),
        ((120, 90), 0.002, 0.05, 2.0),
        ((64, 64), 0.05, 0.1, 1.05),
        ((1, 40), 0.1, 0.05, 2.0),
        ((40, 1), 0.1, 0.05, 0.3),
        ((80, 80), 0.0005, 0.01, 0.5),
        ((60, 60), 0.001, 0.05, 20.0),  # k = 400 > the clipped path's limit: OpenCV's transform
    ],
)
def test_likelihood_field_matches_scipy(shape, density, res, max_dist):
    rng = np.random.default_rng(hash(shape) % 1000)
    occ = rng.random(shape) < density
    occ.flat[rng.integers(0, occ.size)] = True
    lf = D.LikelihoodField(_grid(occ, res), max_dist)
    ref = np.minimum(ndimage.distance_transform_edt(~occ) * res, max_dist)
    assert lf.dist.dtype == np.float32
    np.testing.assert_allclose(lf.dist, ref, rtol=0.0, atol=1e-6)
    assert lf.dist.max() <= np.float32(max_dist)


def test_clipped_squared_distances_are_exact_integers_up_to_k():
    rng = np.random.default_rng(3)
    occ = rng.random((97, 131)) < 0.003
    occ[5, 7] = True
    ref = np.round(ndimage.distance_transform_edt(~occ) ** 2).astype(np.int64)
    for k in (1, 3, 12, 40):
        d2 = clipped_sq_distance(occ, k, np.empty(occ.shape, dtype=np.int32))
        near = ref <= k * k
        np.testing.assert_array_equal(d2[near], ref[near])
        assert np.all(d2[~near] > k * k)


def test_clip_radius_covers_max_dist():
    for max_dist, res in ((2.0, 0.05), (1.0, 0.3), (0.05, 0.05), (0.7, 0.1)):
        k = D._clip_cells(max_dist, res)
        assert k * res >= max_dist and (k - 1) * res < max_dist
