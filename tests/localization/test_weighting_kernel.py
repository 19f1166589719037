"""The one scoring kernel: a plain reference, serial == threaded, off-grid end points, any grid yaw,
per-pose matrices; and the one likelihood-table builder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.localization._field_kernels import score_parallel, score_serial
from toponav.localization.field_scoring import FieldTable, grid_metric, likelihood_table, score_field
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import GridGeometry, OccupancyGrid


def _reference(p, metric, ex, ey, table, off, ox, oy, oyaw, res):
    """End points moved into the map frame with the matrix in the *map* frame, then looked up by the
    grid geometry's own conversion."""
    rows, cols = table.shape
    geo = GridGeometry(res, (ox, oy, oyaw), (rows, cols))
    out = np.empty(p.shape[0])
    for i, (x, y, th) in enumerate(p[:, :3]):
        M = metric[0 if len(metric) == 1 else i]
        c, s = math.cos(th), math.sin(th)
        pts = np.array([x, y]) + (M @ np.array([[c, -s], [s, c]]) @ np.stack([ex, ey])).T
        uv = geo.world_to_cell_float(pts)  # (row, col), fractional
        acc = 0.0
        for (v, u) in uv:
            acc += float(table[int(v), int(u)]) if (0.0 <= u < cols and 0.0 <= v < rows) else float(off)
        out[i] = acc
    return out


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (0.4, -0.3, 0.25), (-1.0, 2.0, -2.5)])
@pytest.mark.parametrize("per_pose", [False, True])
def test_kernel_matches_reference_and_threads_agree_bit_for_bit(origin, per_pose):
    rng = np.random.default_rng(0)
    rows, cols = 37, 53
    table = rng.random((rows, cols)).astype(np.float32)
    off = np.float32(0.0123)
    flat = np.append(table.ravel(), off)
    res = 0.1
    n = 700
    # Poses inside, near and outside the grid (end points fall off it), one NaN pose.
    local = np.column_stack([rng.uniform(-1.0, 6.5, n), rng.uniform(-1.0, 4.5, n), rng.uniform(-np.pi, np.pi, n)])
    c, s = math.cos(origin[2]), math.sin(origin[2])
    p = local.copy()
    p[:, 0] = origin[0] + c * local[:, 0] - s * local[:, 1]
    p[:, 1] = origin[1] + s * local[:, 0] + c * local[:, 1]
    p[3] = (np.nan, 1.0, 0.0)
    ang = np.linspace(-2.0, 2.0, 23)
    r = rng.uniform(0.1, 3.0, ang.size)
    ex, ey = np.ascontiguousarray(r * np.cos(ang)), np.ascontiguousarray(r * np.sin(ang))
    if per_pose:
        a, b, phi = rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n), 0.6
        R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        metric = np.einsum("ij,njk,lk->nil", R, np.stack([np.diag([x, y]) for x, y in zip(a, b)]), R)
    else:
        metric = np.eye(2)[None]
    geo = GridGeometry(res, origin, (rows, cols))
    mg = grid_metric(metric, geo)
    args = (mg, ex, ey, flat, rows, cols, *origin, 1.0 / res, 0.0)
    got = score_serial(p, *args, np.empty(n))
    np.testing.assert_array_equal(got, score_parallel(p, *args, np.empty(n)))
    ref = _reference(p, metric, ex, ey, table, off, *origin, res)
    # A cell boundary may fall either side in the last bit: compare where the reference is not at one.
    close = np.isclose(got, ref, rtol=1e-12, atol=1e-9)
    assert close.mean() > 0.99
    # The NaN pose reads the off-grid value for every beam.
    assert got[3] == pytest.approx(ex.size * float(off), rel=1e-12)
    assert np.any(got < ex.size * float(table.max()))
    # The wrapper: same numbers, the offset added once.
    t = FieldTable(flat, geo)
    np.testing.assert_array_equal(score_field(p, np.column_stack([ex, ey]), t, metric=mg, offset=1.0), 1.0 + got)


def test_the_identity_matrix_is_exactly_a_rigid_transform():
    """With M = I the arithmetic is the rigid one: the same bits as rot(theta - yaw) in cells."""
    rng = np.random.default_rng(3)
    rows, cols, res, origin = 30, 40, 0.05, (0.2, 0.1, 0.3)
    flat = np.append(rng.random(rows * cols), 0.5)
    p = np.column_stack([rng.uniform(0, 2, 300), rng.uniform(0, 1.5, 300), rng.uniform(-np.pi, np.pi, 300)])
    e = rng.uniform(-1, 1, (40, 2))
    got = score_field(p, e, FieldTable(flat, GridGeometry(res, origin, (rows, cols))))
    co, so = math.cos(origin[2]), math.sin(origin[2])
    exp = np.empty(len(p))
    for i, (x, y, th) in enumerate(p):
        c, s = math.cos(th - origin[2]) * (1 / res), math.sin(th - origin[2]) * (1 / res)
        gx = (co * (x - origin[0]) + so * (y - origin[1])) * (1 / res)
        gy = (-so * (x - origin[0]) + co * (y - origin[1])) * (1 / res)
        acc = 0.0
        for a, b in e:
            u, v = gx + c * a - s * b, gy + s * a + c * b
            acc += flat[int(v) * cols + int(u)] if (0 <= u < cols and 0 <= v < rows) else flat[-1]
        exp[i] = acc
    np.testing.assert_array_equal(got, exp)


def test_wrapper_rejects_bad_shapes():
    t = FieldTable(np.zeros(13), GridGeometry(0.1, (0, 0, 0), (3, 4)))
    with pytest.raises(ValueError, match="poses"):
        score_field(np.zeros((5, 2)), np.zeros((3, 2)), t)
    with pytest.raises(ValueError, match="metric"):
        score_field(np.zeros((5, 3)), np.zeros((3, 2)), t, metric=np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="rows"):
        score_field(np.zeros((5, 3)), np.zeros((3, 2)), FieldTable(np.zeros(12), t.geometry))


def _grid_with_unknown():
    occ = np.zeros((20, 30), dtype=bool)
    occ[:, 10] = True
    unknown = np.zeros_like(occ)
    unknown[:, 11:20] = True  # the unmapped side of the wall
    return OccupancyGrid.from_masks(occ, 0.1, unknown=unknown)


@pytest.mark.parametrize("form", ["cube", "log", "gain"])
def test_one_table_rule_for_unknown_cells_and_the_grid_edge(form):
    grid = _grid_with_unknown()
    field = LikelihoodField(grid, 1.0)
    z_hit, z_rand, sigma, rmax = 0.8, 0.2, 0.2, 10.0
    t = likelihood_table(field, z_hit=z_hit, z_rand=z_rand, sigma_hit=sigma, range_max=rmax, form=form)
    d = field.dist.astype(np.float64)
    pz = z_hit * np.exp(-(d**2) / (2 * sigma**2)) + z_rand / rmax
    expect = {"cube": pz**3, "log": np.log(pz), "gain": np.log(pz) - math.log(z_rand / rmax)}[form]
    np.testing.assert_allclose(t.cells(), expect, rtol=1e-5)
    # Unknown cells read their own distance: one cell behind the wall reads as one cell in front.
    assert t.cells()[5, 11] == t.cells()[5, 9]
    # Off the grid: as a cell max_dist from every wall.
    far = z_hit * math.exp(-1.0 / (2 * sigma**2)) + z_rand / rmax
    expect_off = {"cube": far**3, "log": math.log(far), "gain": math.log(far / (z_rand / rmax))}[form]
    assert t.off_grid == pytest.approx(expect_off, rel=1e-5)
    assert t.flat.dtype == (np.float32 if form == "cube" else np.float64)


def test_table_validation():
    field = LikelihoodField(_grid_with_unknown(), 1.0)
    with pytest.raises(ConfigError, match="form"):
        likelihood_table(field, z_hit=0.5, z_rand=0.5, sigma_hit=0.2, form="square")
    with pytest.raises(ConfigError, match="range_max"):
        likelihood_table(field, z_hit=0.5, z_rand=0.5, sigma_hit=0.2, range_max=0.0)
    with pytest.raises(ConfigError, match="z_rand > 0"):
        likelihood_table(field, z_hit=0.5, z_rand=0.0, sigma_hit=0.2)


def test_the_random_rule_for_drawings():
    grid = _grid_with_unknown()
    field = LikelihoodField(grid, 1.0)
    kw = {"z_hit": 0.8, "z_rand": 0.2, "sigma_hit": 0.2, "range_max": 10.0}
    plain = likelihood_table(field, **kw)
    drawn = likelihood_table(field, **kw, unknown="random", unknown_mask=grid.unknown)
    rand = math.log(0.2 / 10.0)
    # Unknown cells and the grid's edge read the random term alone; known cells are as before.
    assert np.all(drawn.cells()[grid.unknown] == rand) and drawn.off_grid == rand
    np.testing.assert_array_equal(drawn.cells()[~grid.unknown], plain.cells()[~grid.unknown])
    assert np.all(plain.cells()[grid.unknown] >= rand) and np.any(plain.cells()[grid.unknown] > rand + 1.0)
    with pytest.raises(ConfigError, match="mask"):
        likelihood_table(field, **kw, unknown="random")
    with pytest.raises(ConfigError, match="log form"):
        likelihood_table(field, **kw, form="cube", unknown="random", unknown_mask=grid.unknown)
    with pytest.raises(ConfigError, match="unknown must be"):
        likelihood_table(field, **kw, unknown="maybe")
