import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.maps.grid import GridGeometry, OccupancyGrid


def test_world_cell_round_trip_and_origin():
    g = GridGeometry(0.05, (-8.0, -8.0, 0.0), (544, 576))
    assert tuple(g.world_to_cell(np.array([-8.0 + 0.026, -8.0 + 0.001]))) == (0, 0)
    rc = np.array([[10, 20], [543, 575]])
    np.testing.assert_array_equal(g.world_to_cell(g.cell_to_world(rc)), rc)
    xmin, xmax, ymin, ymax = g.bounds()
    assert (xmin, ymin) == (-8.0, -8.0)
    assert xmax == pytest.approx(-8 + 576 * 0.05) and ymax == pytest.approx(-8 + 544 * 0.05)
    assert not g.contains_world(np.array([-8.01, 0.0]))


def test_rotated_origin():
    g = GridGeometry(1.0, (1.0, 2.0, np.pi / 2), (10, 10))
    # The grid's x axis points along map +y.
    p = g.cell_to_world(np.array([0, 3]))
    np.testing.assert_allclose(p, [1.0 - 0.5, 2.0 + 3.5])
    np.testing.assert_array_equal(g.world_to_cell(p), [0, 3])


def test_occupancy_masks():
    data = np.array([[0, 100, -1], [50, 70, 10]], dtype=np.int8)
    grid = OccupancyGrid(data, GridGeometry(0.1, (0, 0, 0), (2, 3)))
    np.testing.assert_array_equal(grid.occupied, [[False, True, False], [False, True, False]])
    np.testing.assert_array_equal(grid.unknown, [[False, False, True], [False, False, False]])
    np.testing.assert_array_equal(grid.free, [[True, False, False], [False, False, True]])
    assert grid.is_free(np.array([[0.05, 0.05], [5.0, 5.0]])).tolist() == [True, False]
    with pytest.raises(ValueError):
        grid.data[0, 0] = 1


def test_geometry_validation():
    with pytest.raises(ConfigError):
        GridGeometry(0.0, (0, 0, 0), (2, 2))
    with pytest.raises(ConfigError):
        OccupancyGrid(np.zeros((3, 3)), GridGeometry(1.0, (0, 0, 0), (2, 2)))
