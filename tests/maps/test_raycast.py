"""Raycasting: exact cell traversal checked against brute-force references."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative
from toponav.maps import _raycast_kernels as kernels
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.raycast import PARALLEL_MIN_RAYS, Raycaster, raycast

STEP = 1e-3  # brute-force step [cells]


def sampled_ranges(geometry: GridGeometry, solid, origins, angles, max_range, step=STEP):
    """Ranges [m] by stepping ``step`` cells along each ray and testing the cell of every sample."""
    res = geometry.resolution
    n_steps = int(np.ceil(max_range / res / step)) + 1
    t = np.arange(n_steps) * step * res  # [m]
    out = np.empty(len(angles))
    for i, (o, a) in enumerate(zip(origins, angles)):
        pts = o[None, :] + t[:, None] * np.array([np.cos(a), np.sin(a)])[None, :]
        rc = geometry.world_to_cell(pts)
        inside = geometry.contains(rc)
        hit = np.zeros(n_steps, dtype=bool)
        hit[inside] = solid[rc[inside, 0], rc[inside, 1]]
        # Leaving the grid ends the ray (nothing beyond can be hit from inside).
        first_out = np.argmax(~inside) if not inside.all() else n_steps
        k = np.argmax(hit) if hit.any() else n_steps
        out[i] = t[k] if k < first_out and t[k] <= max_range else max_range
    return out


def slab_ranges(geometry: GridGeometry, solid, origins, angles, max_range):
    """Exact ranges [m]: earliest entry into any solid cell's box (slab test against every solid cell)."""
    res = geometry.resolution
    x0, y0, yaw = geometry.origin
    c, s = np.cos(yaw), np.sin(yaw)
    rc = np.argwhere(solid).astype(np.float64)
    out = np.empty(len(angles))
    for i, (o, a) in enumerate(zip(origins, angles)):
        gx = (c * (o[0] - x0) + s * (o[1] - y0)) / res
        gy = (-s * (o[0] - x0) + c * (o[1] - y0)) / res
        dx, dy = np.cos(a - yaw), np.sin(a - yaw)
        with np.errstate(divide="ignore", invalid="ignore"):
            tx1 = (rc[:, 1] - gx) / dx
            tx2 = (rc[:, 1] + 1 - gx) / dx
            ty1 = (rc[:, 0] - gy) / dy
            ty2 = (rc[:, 0] + 1 - gy) / dy
        t_in = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
        t_out = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
        ok = (t_out > np.maximum(t_in, 0.0) + 1e-12) & np.isfinite(t_in)
        t = np.maximum(t_in[ok], 0.0) * res
        t = t[t <= max_range]
        out[i] = t.min() if t.size else max_range
    return out


def random_grid(seed: int, rotated: bool) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    rows, cols = 36, 44
    occ = rng.random((rows, cols)) < 0.08
    for _ in range(6):  # a few wall segments and blocks
        r, c = rng.integers(0, rows), rng.integers(0, cols)
        h, w = rng.integers(1, 8), rng.integers(1, 8)
        occ[r : r + h, c : c + w] = True
    unknown = rng.random((rows, cols)) < 0.02
    yaw = float(rng.uniform(-np.pi, np.pi)) if rotated else 0.0
    origin = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), yaw)
    return OccupancyGrid.from_masks(occ, 0.1, origin, unknown=unknown)


def random_free_origins(grid: OccupancyGrid, n: int, rng) -> np.ndarray:
    free = np.argwhere(grid.free)
    cells = free[rng.integers(0, len(free), n)]
    frac = rng.random((n, 2))
    rc = cells + frac  # continuous (row, col)
    g = grid.geometry
    gx, gy = rc[:, 1] * g.resolution, rc[:, 0] * g.resolution
    c, s = np.cos(g.origin[2]), np.sin(g.origin[2])
    return np.stack([g.origin[0] + c * gx - s * gy, g.origin[1] + s * gx + c * gy], axis=1)


@pytest.mark.parametrize(("seed", "rotated"), [(0, False), (1, False), (2, True), (3, True)])
def test_random_maps_match_brute_force(seed, rotated):
    grid = random_grid(seed, rotated)
    rng = np.random.default_rng(100 + seed)
    n = 150
    origins = random_free_origins(grid, n, rng)
    assert grid.is_free(origins).all()
    angles = rng.uniform(-np.pi, np.pi, n)
    max_range = 2.5
    r = raycast(grid, origins, angles, max_range)
    assert r.shape == (n,) and r.dtype == np.float64
    assert np.all((r > 0) & (r <= max_range))
    assert np.any(r < max_range) and np.any(r == max_range)  # both kinds of ray occur

    exact = slab_ranges(grid.geometry, grid.blocked, origins, angles, max_range)
    np.testing.assert_allclose(r, exact, atol=1e-9)

    sampled = sampled_ranges(grid.geometry, grid.blocked, origins, angles, max_range)
    tol = STEP * grid.resolution + 1e-9
    agree = np.abs(r - sampled) <= tol
    # Only a corner clipped over less than one step can escape the sampler; then the exact
    # traversal is earlier, never later.
    assert agree.mean() >= 0.97
    assert np.all(r[~agree] < sampled[~agree])


def test_origin_in_solid_cell_is_zero():
    grid = random_grid(4, rotated=True)
    rng = np.random.default_rng(7)
    occ_cells = np.argwhere(grid.occupied)[:20]
    origins = grid.geometry.cell_to_world(occ_cells + (rng.random((20, 2)) - 0.5) * 0.9)
    r = raycast(grid, origins, rng.uniform(-np.pi, np.pi, 20), 3.0)
    np.testing.assert_array_equal(r, 0.0)


def box_grid(res=0.5, origin=(-1.0, -2.0, 0.0)):
    """12 x 10 grid with a solid border; exact binary coordinates."""
    occ = np.zeros((12, 10), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid.from_masks(occ, res, origin)


def cell_point(grid, col, row):
    """Map point at continuous grid coordinates (col, row) [cells] of an unrotated grid."""
    g = grid.geometry
    return np.array([g.origin[0] + col * g.resolution, g.origin[1] + row * g.resolution])


def test_axis_aligned_rays():
    grid = box_grid()
    o = cell_point(grid, 3.25, 4.5)  # inside cell (row 4, col 3)
    r = raycast(grid, o, [0.0, np.pi / 2, np.pi, -np.pi / 2], 20.0)
    # walls: col 9 starts at x=9, col 0 ends at x=1, row 11 starts at y=11, row 0 ends at y=1
    np.testing.assert_allclose(r, np.array([9 - 3.25, 11 - 4.5, 3.25 - 1, 4.5 - 1]) * 0.5, atol=1e-12)


def test_rays_along_cell_boundaries_are_half_open():
    grid = box_grid()
    occ = grid.occupied.copy()
    occ[6, 2] = True  # left of the line x = 3
    occ[8, 3] = True  # right of the line x = 3
    grid = OccupancyGrid.from_masks(occ, 0.5, grid.geometry.origin)
    # Upwards exactly along x = 3 (a column boundary): the ray belongs to column 3.
    up = raycast(grid, cell_point(grid, 3.0, 2.5), [np.pi / 2], 20.0)
    np.testing.assert_allclose(up, [(8 - 2.5) * 0.5], atol=1e-12)
    sampled = sampled_ranges(grid.geometry, grid.blocked, [cell_point(grid, 3.0, 2.5)], [np.pi / 2], 20.0)
    np.testing.assert_allclose(up, sampled, atol=STEP * 0.5)
    # Along y = 6 (a row boundary) to the left: row 6, so the cell (6, 2) stops it.
    left = raycast(grid, cell_point(grid, 7.5, 6.0), [np.pi], 20.0)
    np.testing.assert_allclose(left, [(7.5 - 3) * 0.5], atol=1e-12)
    # Along y = 7 to the left: row 7 is clear up to the border wall.
    left7 = raycast(grid, cell_point(grid, 7.5, 7.0), [np.pi], 20.0)
    np.testing.assert_allclose(left7, [(7.5 - 1) * 0.5], atol=1e-12)


def test_rays_through_cell_corners_follow_the_diagonal():
    occ = np.zeros((8, 8), dtype=bool)
    occ[0, 1] = occ[1, 0] = True  # touch the diagonal only at the corner (1, 1)
    occ[4, 4] = True
    grid = OccupancyGrid.from_masks(occ, 0.25, (2.0, 3.0, 0.0))
    o = cell_point(grid, 0.5, 0.5)
    for a in (np.pi / 4, np.arctan2(1.0, 1.0)):
        r = raycast(grid, o, [a], 10.0)
        np.testing.assert_allclose(r, [3.5 * np.sqrt(2) * 0.25], atol=1e-9)
    # Backwards along the anti-diagonal from (3.5, 3.5) through the corner (1, 1) of the blockers.
    occ2 = occ.copy()
    occ2[4, 4] = False
    grid2 = OccupancyGrid.from_masks(occ2, 0.25, (2.0, 3.0, 0.0))
    r = raycast(grid2, cell_point(grid2, 3.5, 3.5), [-3 * np.pi / 4], 10.0)
    # passes between (0, 1) and (1, 0) into cell (0, 0), then leaves the grid
    np.testing.assert_allclose(r, [10.0])
    # A diagonal blocker is hit where the ray enters it, at its corner.
    occ3 = np.zeros((8, 8), dtype=bool)
    occ3[2, 2] = True
    grid3 = OccupancyGrid.from_masks(occ3, 0.25, (0.0, 0.0, 0.0))
    r = raycast(grid3, cell_point(grid3, 0.5, 0.5), [np.pi / 4], 10.0)
    np.testing.assert_allclose(r, [1.5 * np.sqrt(2) * 0.25], atol=1e-9)


@pytest.mark.parametrize("yaw", [0.3, -2.0, np.pi / 2])
def test_rotated_grid_origin_is_a_rigid_motion(yaw):
    base = random_grid(5, rotated=False)
    T_map_grid0 = np.array(base.geometry.origin)
    T_map_grid1 = compose(T_map_grid0, np.array([1.5, -0.7, yaw]))
    rotated = OccupancyGrid(base.data, GridGeometry(0.1, tuple(T_map_grid1), base.shape))
    rng = np.random.default_rng(11)
    origins = random_free_origins(base, 100, rng)
    angles = rng.uniform(-np.pi, np.pi, 100)
    r0 = raycast(base, origins, angles, 2.0)
    assert np.any(r0 < 2.0)
    # The same rays, moved rigidly with the grid, see the same ranges.
    moved = compose(T_map_grid1, relative(T_map_grid0, np.c_[origins, angles]))
    r1 = raycast(rotated, moved[:, :2], moved[:, 2], 2.0)
    np.testing.assert_allclose(r1, r0, atol=1e-9)


def test_leaving_the_grid_returns_max_range():
    grid = OccupancyGrid.from_masks(np.zeros((20, 30), dtype=bool), 0.1, (0.0, 0.0, 0.4))
    rng = np.random.default_rng(3)
    origins = random_free_origins(grid, 200, rng)
    r = raycast(grid, origins, rng.uniform(-np.pi, np.pi, 200), 50.0)
    np.testing.assert_array_equal(r, 50.0)


def test_max_range_cuts_a_far_hit():
    grid = box_grid()
    o = cell_point(grid, 3.25, 4.5)
    assert raycast(grid, o, [0.0], 2.0)[0] == 2.0  # wall at 2.875 m
    np.testing.assert_allclose(raycast(grid, o, [0.0], 2.9), [2.875], atol=1e-12)


def test_origin_outside_the_grid_casts_into_it():
    grid = box_grid()
    o = cell_point(grid, -4.0, 4.5)
    r = raycast(grid, o, [0.0, np.pi, np.pi / 2], 20.0)
    np.testing.assert_allclose(r, [4.0 * 0.5, 20.0, 20.0], atol=1e-12)
    # too short to reach the grid
    assert raycast(grid, o, [0.0], 1.5)[0] == 1.5


def test_solid_override():
    occ = np.zeros((10, 10), dtype=bool)
    unknown = np.zeros((10, 10), dtype=bool)
    unknown[:, 4] = True
    occ[:, 8] = True
    grid = OccupancyGrid.from_masks(occ, 0.1, unknown=unknown)
    o = cell_point(grid, 1.5, 5.5)
    np.testing.assert_allclose(raycast(grid, o, [0.0], 5.0), [0.25], atol=1e-12)  # unknown blocks
    np.testing.assert_allclose(raycast(grid, o, [0.0], 5.0, solid=grid.occupied), [0.65], atol=1e-12)
    none = np.zeros((10, 10), dtype=bool)
    assert raycast(grid, o, [0.0], 5.0, solid=none)[0] == 5.0
    with pytest.raises(ConfigError):
        raycast(grid, o, [0.0], 5.0, solid=np.zeros((3, 3), dtype=bool))


def test_raycaster_copies_its_mask():
    grid = box_grid()
    solid = grid.blocked.copy()
    rc = Raycaster(grid, solid)
    solid[:] = False
    assert rc.solid.dtype == np.uint8 and rc.solid.flags.c_contiguous
    assert rc.cast(cell_point(grid, 3.25, 4.5), [0.0], 20.0)[0] < 20.0


def test_cast_poses_matches_cast():
    grid = random_grid(6, rotated=True)
    rng = np.random.default_rng(21)
    P, B = 7, 33
    xy = random_free_origins(grid, P, rng)
    poses = np.c_[xy, rng.uniform(-np.pi, np.pi, P)]
    beams = np.linspace(-2.0, 2.0, B)
    T_base_laser = np.array([0.0, 0.0, 0.3])
    rc = Raycaster(grid)
    out = rc.cast_poses(poses, beams, 2.0, T_base_laser)
    assert out.shape == (P, B)
    lasers = compose(poses, T_base_laser)
    for p in range(P):
        expect = rc.cast(lasers[p, :2], lasers[p, 2] + beams, 2.0)
        np.testing.assert_allclose(out[p], expect, atol=1e-9)
    one = rc.cast_poses(poses[0], beams, 2.0, T_base_laser)
    assert one.shape == (B,)
    np.testing.assert_allclose(one, out[0])
    # An offset laser casts from its own position.
    off = rc.cast_poses(poses, beams, 2.0, (0.05, 0.02, 0.0))
    lasers = compose(poses, np.array([0.05, 0.02, 0.0]))
    np.testing.assert_allclose(off[3], rc.cast(lasers[3, :2], lasers[3, 2] + beams, 2.0), atol=1e-9)


def test_threaded_kernels_agree_with_serial():
    grid = random_grid(8, rotated=True)
    rng = np.random.default_rng(5)
    n = PARALLEL_MIN_RAYS + 17
    origins = random_free_origins(grid, n, rng)
    angles = rng.uniform(-np.pi, np.pi, n)
    rc = Raycaster(grid)
    args = (*rc._tables(), rc._frame())
    a, b = np.empty(n), np.empty(n)
    kernels.cast_rays_serial(*args, origins, angles, 2.0, a)
    kernels.cast_rays_parallel(*args, origins, angles, 2.0, b)
    np.testing.assert_array_equal(a, b)
    assert np.any(a < 2.0) and np.any(a == 2.0)
    np.testing.assert_array_equal(rc.cast(origins, angles, 2.0), a)
    beams = np.linspace(-np.pi, np.pi, 50, endpoint=False)
    fa, fb = np.empty((100, 50)), np.empty((100, 50))
    kernels.cast_fans_serial(*args, origins[:100], angles[:100], beams, 2.0, fa)
    kernels.cast_fans_parallel(*args, origins[:100], angles[:100], beams, 2.0, fb)
    np.testing.assert_array_equal(fa, fb)


def test_pack_lines_and_bands_layout():
    rng = np.random.default_rng(12)
    solid = rng.random((19, 130)) < 0.2
    lines = kernels.pack_lines(solid)
    words = kernels.line_words(130)
    assert lines.dtype == np.uint64 and lines.shape == (19 * words,)
    bits = np.unpackbits(lines.view(np.uint8), bitorder="little").reshape(19, words * 64)
    pad = kernels.LINE_PAD
    np.testing.assert_array_equal(bits[:, pad : pad + 130], solid)
    assert not bits[:, :pad].any() and not bits[:, pad + 130 :].any()
    assert words * 64 - pad - 130 >= 64  # room for the two-word window past the last cell
    bands = kernels.pack_bands(lines, 19, 130)
    band_bits = np.unpackbits(bands.view(np.uint8), bitorder="little").reshape(-1, words * 64)
    assert band_bits.shape[0] == -(-19 // kernels.BAND)
    for j in range(band_bits.shape[0]):
        rows = solid[j * kernels.BAND : (j + 1) * kernels.BAND]
        np.testing.assert_array_equal(band_bits[j, pad : pad + 130], rows.any(axis=0))
    tab, offs = kernels.build_tables(solid.astype(np.uint8))
    col_words = kernels.line_words(19)
    assert offs == (0, 19 * words, 19 * words + 130 * col_words, 19 * words + 130 * col_words + bands.size)
    np.testing.assert_array_equal(tab[: offs[1]], lines)
    np.testing.assert_array_equal(tab[offs[1] : offs[2]], kernels.pack_lines(solid.T))
    np.testing.assert_array_equal(tab[offs[2] : offs[3]], bands)


def _line_vs_cell(solid, x, y, th, max_t):
    """Ranges [cells] of the line traversal and of the cell-by-cell reference, ray by ray."""
    tab, offs = kernels.build_tables(solid)
    rows, cols = solid.shape
    a = np.empty(len(th))
    b = np.empty(len(th))
    for i in range(len(th)):
        dx, dy = np.cos(th[i]), np.sin(th[i])
        a[i] = kernels.cast_one_lines(tab, offs, rows, cols, x[i], y[i], dx, dy, max_t)
        b[i] = kernels.cast_one(solid, x[i], y[i], dx, dy, max_t)
    return a, b


@pytest.mark.parametrize("seed", range(6))
def test_line_traversal_matches_cell_traversal(seed):
    """Random masks (up to three 64-bit words per line, several bands) and rays, exact and generic."""
    rng = np.random.default_rng(40 + seed)
    rows, cols = (int(v) for v in rng.integers(1, 160, 2))
    solid = (rng.random((rows, cols)) < rng.uniform(0.005, 0.25)).astype(np.uint8)
    n = 1500
    k = n // 3
    # generic rays, origins inside and outside the grid
    x = rng.uniform(-5, cols + 5, n)
    y = rng.uniform(-5, rows + 5, n)
    th = rng.uniform(-np.pi, np.pi, n)
    # origins on cell corners and edges; headings along the axes, the diagonals and small slopes
    x[:k] = rng.integers(-2, cols + 3, k) + rng.choice([0.0, 0.5], k)
    y[:k] = rng.integers(-2, rows + 3, k) + rng.choice([0.0, 0.5], k)
    p, q = rng.integers(-4, 5, (2, k))
    q[(p == 0) & (q == 0)] = 1
    th[:k] = np.arctan2(p, q)
    # nearly axis-aligned rays (long runs along one line, tiny steps across)
    th[k : 2 * k] = rng.integers(0, 4, k) * (np.pi / 2) + rng.normal(0.0, 1e-3, k) * rng.choice([1.0, 1e-12], k)
    for max_t in (1.0, 7.5, float(rng.uniform(10, 300))):
        a, b = _line_vs_cell(solid, x, y, th, max_t)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
        assert np.all((a >= 0) & (a <= max_t))


def test_line_traversal_edge_cases():
    # A long run over several words: one solid cell in column 150 of a 1-row grid.
    solid = np.zeros((1, 200), dtype=np.uint8)
    solid[0, 150] = 1
    a, b = _line_vs_cell(
        solid, np.array([0.5, 199.5, 150.5]), np.array([0.5, 0.5, 0.5]), np.array([0.0, np.pi, 0.0]), 400.0
    )
    np.testing.assert_allclose(a, [149.5, 48.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(a, b, atol=1e-12)
    # The same along y (the column tables).
    a, _ = _line_vs_cell(np.ascontiguousarray(solid.T), np.array([0.5]), np.array([0.5]), np.array([np.pi / 2]), 400.0)
    np.testing.assert_allclose(a, [149.5], atol=1e-12)
    # max_t ending exactly on the boundary of the solid cell, or just before it.
    a, _ = _line_vs_cell(solid, np.array([100.0, 100.0]), np.array([0.5, 0.5]), np.array([0.0, 0.0]), 50.0)
    assert a[0] == 50.0
    a, _ = _line_vs_cell(solid, np.array([100.0]), np.array([0.5]), np.array([0.0]), 49.999)
    assert a[0] == 49.999
    # Widths around one word, a diagonal ray through cell corners into a solid cell.
    for cols in (63, 64, 65, 128):
        solid = np.zeros((cols, cols), dtype=np.uint8)
        solid[cols - 1, cols - 1] = 1
        a, b = _line_vs_cell(solid, np.array([0.0]), np.array([0.0]), np.array([np.pi / 4]), 1000.0)
        np.testing.assert_allclose(a, [(cols - 1) * np.sqrt(2)], rtol=1e-12)
        np.testing.assert_allclose(a, b, rtol=1e-12)
    # No direction: only the origin's cell counts.
    solid = np.zeros((3, 3), dtype=np.uint8)
    solid[1, 1] = 1
    tab, offs = kernels.build_tables(solid)
    assert kernels.cast_one_lines(tab, offs, 3, 3, 1.5, 1.5, 0.0, 0.0, 5.0) == 0.0
    assert kernels.cast_one_lines(tab, offs, 3, 3, 0.5, 1.5, 0.0, 0.0, 5.0) == 5.0
    assert np.isnan(kernels.cast_one_lines(tab, offs, 3, 3, np.nan, 1.5, 1.0, 0.0, 5.0))


def test_batch_sincos_is_within_an_ulp_of_math():
    rng = np.random.default_rng(9)
    a = np.concatenate([rng.uniform(-4, 4, 2000), rng.uniform(-1e5, 1e5, 2000), np.arange(-8, 9) * (np.pi / 4)])
    got = np.array([kernels._sincos(float(v)) for v in a])
    np.testing.assert_allclose(got[:, 0], np.cos(a), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(got[:, 1], np.sin(a), rtol=0, atol=2.3e-16)


def test_huge_headings_fall_back_to_math():
    grid = random_grid(9, rotated=False)
    rng = np.random.default_rng(13)
    origins = random_free_origins(grid, 40, rng)
    angles = rng.uniform(-np.pi, np.pi, 40) + rng.choice([0.0, 2e5, -3e7], 40)
    r = Raycaster(grid).cast(origins, angles, 2.0)
    exact = slab_ranges(grid.geometry, grid.blocked, origins, angles, 2.0)
    np.testing.assert_allclose(r, exact, atol=1e-9)


def test_bad_input():
    grid = box_grid()
    o = cell_point(grid, 3.25, 4.5)
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ConfigError):
            raycast(grid, o, [0.0], bad)
    with pytest.raises(ConfigError):
        raycast(grid, np.zeros((3, 2)), np.zeros(4), 1.0)
    with pytest.raises(ConfigError):
        raycast(grid, np.zeros((3, 3)), np.zeros(3), 1.0)
    with pytest.raises(ConfigError):
        Raycaster(grid).cast_poses(np.zeros((2, 2)), np.zeros(3), 1.0)
    r = raycast(grid, np.array([[np.nan, 0.0], [0.5, 0.5]]), [0.0, np.nan], 1.0)
    assert np.isnan(r).all()
