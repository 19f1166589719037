import math

import numpy as np
import pytest

from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.sim.world import World


def _random_grid(rng, res=0.1, n=30, p=0.03, origin=(1.0, -2.0, 0.0)):
    occ = rng.random((n, n)) < p
    occ[0] = occ[-1] = occ[:, 0] = occ[:, -1] = True
    data = np.where(occ, 100, 0).astype(np.int8)
    data[rng.random((n, n)) < 0.01] = -1  # unknown counts as solid
    return OccupancyGrid(data, GridGeometry(res, origin, (n, n)))


def test_clearance_is_a_lower_bound_within_one_cell_diagonal(exact_distance):
    rng = np.random.default_rng(3)
    for _ in range(5):
        grid = _random_grid(rng)
        w = World(grid)
        p = rng.uniform([1.0, -2.0], [4.0, 1.0], (1500, 2))
        truth = exact_distance(grid, p)
        c = w.clearance(p)
        assert np.all(c <= truth + 1e-9)
        assert np.all(truth - c <= grid.resolution * math.sqrt(2) + 1e-9)
        # Most of the time it is much tighter than the worst case.
        assert np.median(truth - c) < 0.3 * grid.resolution


def test_clearance_beside_a_straight_wall_is_within_a_fifth_of_a_cell(make_box):
    grid = make_box(6.0, 4.0, 0.05)
    w = World(grid)
    x = np.linspace(1.0, 2.0, 101)
    p = np.stack([x, np.full_like(x, 2.0)], axis=1)
    truth = x - 0.05  # the west wall is the first column of cells
    c = w.clearance(p)
    assert np.all(c <= truth + 1e-12)
    assert np.all(truth - c <= 0.21 * 0.05)


def test_outside_the_grid_and_solid_cells_collide(make_box):
    w = World(make_box())
    assert w.clearance(np.array([-1.0, 1.0])) == 0.0
    assert w.clearance(np.array([0.02, 1.0])) == 0.0  # inside the border cell
    assert w.collides(np.array([7.0, 2.0]), 0.1)
    assert not w.collides(np.array([3.0, 2.0]), 0.25)
    assert w.collides(np.array([0.2, 2.0]), 0.25)
    out = w.collides(np.array([[3.0, 2.0], [0.2, 2.0]]), 0.25)
    assert out.tolist() == [False, True]


def test_rotated_grid_clearance_follows_the_geometry(make_box):
    yaw = 0.6
    grid = make_box(6.0, 4.0, 0.05, origin=(2.0, 1.0, yaw))
    w = World(grid)
    # 1.0 m along the grid's x axis from the origin, halfway up: 0.95 m from the west wall face.
    gx, gy = 1.0, 2.0
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.array([2.0 + c * gx - s * gy, 1.0 + s * gx + c * gy])
    assert w.clearance(p) == pytest.approx(0.95, abs=0.011)


def test_cell_clearance_matches_pointwise_clearance_and_free_space(make_box):
    grid = make_box(3.0, 2.0, 0.05)
    w = World(grid)
    cc = w.cell_clearance()
    assert cc.shape == grid.shape
    rc = np.array([[10, 10], [20, 30], [1, 1], [0, 0]])
    centres = grid.geometry.cell_to_world(rc)
    # The grid-wide field is the corner bound; pointwise clearance is exact near walls.
    exact = w.clearance(centres)
    assert np.all(cc[rc[:, 0], rc[:, 1]] <= exact + 1e-12)
    assert np.all(exact - cc[rc[:, 0], rc[:, 1]] <= grid.resolution * math.sqrt(2.0) + 1e-12)
    fs = w.free_space(0.25)
    assert fs[20, 30] and not fs[2, 2]
    assert not np.any(fs & grid.blocked)


def test_clearance_is_exact_beside_a_wall_corner_on_a_coarse_map():
    """On a 0.1 m map the corner bound alone read 9 cm too little near a block's corner, and the
    simulator flagged a collision the disc did not make; near walls the distance is now exact."""
    from toponav.maps.grid import OccupancyGrid

    occ = np.zeros((40, 40), dtype=bool)
    occ[10:15, 10:15] = True  # a 0.5 m block, its north-east corner at (1.5, 1.5)
    w = World(OccupancyGrid.from_masks(occ, 0.1, (0.0, 0.0, 0.0)))
    for p in ([1.73, 1.81], [1.55, 1.62], [1.62, 1.3], [1.9, 2.0]):
        p = np.asarray(p)
        d = np.hypot(max(p[0] - 1.5, 0.0), max(p[1] - 1.5, 0.0)) if p[1] > 1.5 else p[0] - 1.5
        assert w.clearance(p) == pytest.approx(d, abs=1e-9)
    assert w.clearance_xy(1.2, 1.2) == 0.0  # inside the block
