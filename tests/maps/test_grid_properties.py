"""Property tests of the one world <-> cell conversion (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from toponav.core.se2 import compose
from toponav.maps.grid import GridGeometry

settings.register_profile("toponav", max_examples=200, deadline=None)
settings.load_profile("toponav")

geometry = st.builds(
    lambda res, x, y, yaw, rows, cols: GridGeometry(res, (x, y, yaw), (rows, cols)),
    st.floats(0.01, 1.0),
    st.floats(-100.0, 100.0),
    st.floats(-100.0, 100.0),
    st.floats(-np.pi, np.pi),
    st.integers(1, 300),
    st.integers(1, 300),
)


@given(geometry, st.data())
def test_a_cell_centre_maps_back_to_its_cell(geo, data):
    r = data.draw(st.integers(0, geo.rows - 1))
    c = data.draw(st.integers(0, geo.cols - 1))
    centre = geo.cell_to_world([r, c])
    np.testing.assert_array_equal(geo.world_to_cell(centre), [r, c])
    assert geo.contains_world(centre)


@given(geometry, st.floats(0.0, 1.0, exclude_max=True), st.floats(0.0, 1.0, exclude_max=True), st.data())
def test_every_point_of_a_cell_maps_to_it(geo, fu, fv, data):
    r = data.draw(st.integers(0, geo.rows - 1))
    c = data.draw(st.integers(0, geo.cols - 1))
    # A point at fraction (fu, fv) across the cell, built in the grid's frame and carried to the map.
    local = np.array([(c + 0.02 + 0.96 * fu) * geo.resolution, (r + 0.02 + 0.96 * fv) * geo.resolution, 0.0])
    p = compose(np.array(geo.origin), local)[:2]
    np.testing.assert_array_equal(geo.world_to_cell(p), [r, c])
    rc = geo.world_to_cell_float(p)
    assert r <= rc[0] < r + 1 and c <= rc[1] < c + 1


@given(geometry, st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
def test_contains_and_bounds_agree(geo, x, y):
    xmin, xmax, ymin, ymax = geo.bounds()
    if geo.contains_world([x, y]):
        eps = 1e-9 * (1.0 + abs(x) + abs(y))
        assert xmin - eps <= x <= xmax + eps and ymin - eps <= y <= ymax + eps


@given(geometry, st.integers(0, 50), st.integers(0, 50))
def test_a_subgrid_keeps_cells_in_place(geo, r0, c0):
    sub = geo.subgrid(r0, c0, (5, 5))
    np.testing.assert_allclose(sub.cell_to_world([1, 2]), geo.cell_to_world([r0 + 1, c0 + 2]), atol=1e-9)


@given(geometry, st.floats(-10.0, 10.0))
def test_yaw_to_grid_subtracts_the_origin_yaw(geo, theta):
    g = float(geo.yaw_to_grid(theta))
    assert -np.pi <= g < np.pi
    assert np.isclose(np.cos(g), np.cos(theta - geo.origin[2]), atol=1e-9)
