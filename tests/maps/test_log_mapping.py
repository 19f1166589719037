"""Log-odds mapping with known poses: ray-traced free space, hits, no-return beams, clamps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan
from toponav.maps._log_mapping_kernels import integrate_beams
from toponav.maps.distance import distance_field
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.log_mapping import LogMapper, LogMappingConfig, build_map, map_from_log, map_geometry
from toponav.maps.raycast import Raycaster

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data is absent")
RES = 0.05
BEAMS = np.deg2rad(np.arange(-135.0, 135.5, 1.0))


def room() -> OccupancyGrid:
    """6 m x 4 m room, 10 cm walls, a 0.4 m pillar, off the origin."""
    occ = np.zeros((int(4.0 / RES), int(6.0 / RES)), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[30:38, 70:78] = True  # pillar at x 3.5..3.9, y 1.5..1.9 (grid frame)
    return OccupancyGrid.from_masks(occ, RES, origin=(-1.0, 2.0, 0.0))


def scans_along(world: OccupancyGrid, poses, max_range=8.0, T_base_laser=(0.0, 0.0, 0.0)):
    caster = Raycaster(world)
    out = []
    for p in poses:
        r = caster.cast_poses(np.asarray(p, dtype=float), BEAMS, max_range, T_base_laser)
        out.append(LaserScan(r, BEAMS.copy(), 0.01, max_range, np.asarray(T_base_laser, dtype=float)))
    return out


POSES = np.array([[0.0, 3.0, 0.0], [1.0, 3.2, 0.8], [2.0, 2.6, 2.0], [3.8, 4.8, -2.5], [0.5, 5.0, -1.0],
                  [4.0, 3.0, 3.1]])  # fmt: skip


def test_map_recovers_the_walls_and_the_free_space():
    world = room()
    scans = scans_along(world, POSES)
    grid = build_map(scans, POSES, LogMappingConfig(resolution=RES))
    # occupied cells lie on true walls (within one cell)
    d_true = distance_field(world.occupied, RES)
    occ_world = grid.geometry.cell_to_world(np.argwhere(grid.occupied))
    wc = world.geometry.world_to_cell(occ_world)
    inside = world.geometry.contains(wc)
    assert inside.all()
    assert np.mean(d_true[wc[:, 0], wc[:, 1]] <= 1.01 * RES) > 0.97
    # most of the inner wall surface is found: every true wall cell next to free space
    surface = world.occupied & (distance_field(world.free, RES) <= 1.01 * RES)
    surf_xy = world.geometry.cell_to_world(np.argwhere(surface))
    d_map = distance_field(grid.occupied, RES)
    gc = grid.geometry.world_to_cell(surf_xy)
    assert np.mean(d_map[gc[:, 0], gc[:, 1]] <= 1.01 * RES) > 0.9
    # the room's interior is free, the pillar is not
    interior = world.geometry.cell_to_world(np.argwhere(world.free))
    interior = interior[distance_field(world.occupied, RES)[world.free] > 0.15]
    assert grid.is_free(interior).mean() > 0.97
    assert not grid.is_free(np.array([[2.7, 3.7]]))[0]
    # outside the walls nothing was seen
    out_cell = grid.geometry.world_to_cell(np.array([[-1.4, 1.6]]))[0]
    assert grid.geometry.contains(out_cell) and grid.data[out_cell[0], out_cell[1]] == -1
    assert grid.meta["scans"] == len(POSES) and grid.meta["hits"] > 0


def test_no_return_beams_clear_up_to_the_cap_and_add_no_hit():
    empty = OccupancyGrid.from_masks(np.zeros((400, 400), dtype=bool), RES, origin=(-10.0, -10.0, 0.0))
    scans = scans_along(empty, [[0.0, 0.0, 0.0]] * 5, max_range=20.0)
    assert np.all(scans[0].ranges == 20.0)
    cfg = LogMappingConfig(resolution=RES, free_cap=3.0, margin=0.5)
    grid = build_map(scans, np.zeros((5, 3)), cfg)
    assert not grid.occupied.any()
    assert grid.is_free(np.array([[2.8, 0.0], [0.0, 2.5], [-1.0, -2.0]])).all()
    assert not grid.is_free(np.array([[3.3, 0.0]]))[0]
    # the grid holds the traced beams plus the margin, not the 20 m no-return readings
    xmin, xmax, ymin, ymax = grid.geometry.bounds()
    assert xmax < 3.0 + 0.5 + 3 * RES and xmax > 3.0


def test_far_returns_clear_free_space_but_add_no_hit():
    world = room()
    p = np.array([[0.0, 3.0, 0.0]])
    scans = scans_along(world, p)
    near = build_map(scans, p, LogMappingConfig(resolution=RES))
    far = build_map(scans, p, LogMappingConfig(resolution=RES, max_range=0.6))
    assert near.occupied.sum() > 50
    assert not far.occupied.any()
    assert far.is_free(np.array([[0.5, 3.0]]))[0] and not far.is_free(np.array([[0.7, 3.0]]))[0]


def _trace(lo, seen, a, b, hit, l_hit=0.85, l_miss=-0.4):
    f = np.float32
    return integrate_beams(lo, seen, np.array([a[0]]), np.array([a[1]]), np.array([b[0]]), np.array([b[1]]),
                           np.array([hit]), f(l_hit), f(l_miss), f(-4.0), f(4.0))  # fmt: skip


def test_kernel_traces_the_cells_of_a_beam():
    lo = np.zeros((10, 10), dtype=np.float32)
    seen = np.zeros((10, 10), dtype=bool)
    n = _trace(lo, seen, (0.5, 0.5), (5.5, 0.5), True)
    assert n == 6
    np.testing.assert_allclose(lo[0, :5], -0.4)
    assert lo[0, 5] == pytest.approx(0.85)
    assert seen.sum() == 6 and lo[1:].sum() == 0
    # a diagonal beam walks a 4-connected chain from cell to cell
    lo[:] = 0
    seen[:] = False
    _trace(lo, seen, (0.2, 0.3), (7.6, 4.1), False)
    cells = np.argwhere(seen)
    assert seen[0, 0] and seen[4, 7] and (lo < 0).all(where=seen)
    assert len(cells) == 7 + 4 + 1  # |dx| + |dy| + 1 cells
    # non-finite beams are skipped
    assert _trace(lo, seen, (np.nan, 0.0), (1.0, 1.0), True) == 0


def test_log_odds_are_clamped_and_the_grid_is_percent():
    world = room()
    p = np.array([[0.0, 3.0, 0.0]] * 60)
    cfg = LogMappingConfig(resolution=RES, l_min=-2.0, l_max=3.0)
    geom = map_geometry(scans_along(world, p[:1]), p[:1], cfg)
    mapper = LogMapper(geom, cfg)
    mapper.add(scans_along(world, p[:1]) * 60, p)
    assert mapper.logodds.max() == pytest.approx(3.0) and mapper.logodds.min() == pytest.approx(-2.0)
    g = mapper.grid()
    assert g.data.max() == round(100 / (1 + np.exp(-3.0)))
    assert g.data[g.data >= 0].min() == round(100 / (1 + np.exp(2.0)))
    # one miss is not yet "free" (p = 0.4), four are; one hit is occupied (p = 0.7)
    beam = LaserScan(np.array([2.0]), np.array([0.0]), 0.01, 8.0)
    one = build_map([beam], np.zeros((1, 3)), cfg)
    assert not one.free.any() and one.occupied.sum() == 1
    assert set(np.unique(one.data)) == {-1, 40, 70}
    four = build_map([beam] * 4, np.zeros((4, 3)), cfg)
    assert four.free.sum() == 40 and four.is_free(np.array([[1.9, 0.0]]))[0]


def test_a_window_of_the_map_is_the_same_cells():
    world = room()
    p = np.array([[0.0, 3.0, 0.0], [2.0, 2.5, 1.0]])
    cfg = LogMappingConfig(resolution=RES)
    mapper = LogMapper(map_geometry(scans_along(world, p), p, cfg), cfg)
    mapper.add(scans_along(world, p), p)
    full = mapper.grid()
    win = mapper.grid(window=(1.0, 2.0, 1.5))
    assert win.shape == (60, 60)
    cells = win.geometry.cell_to_world(np.argwhere(np.ones(win.shape, bool)))
    rc = full.geometry.world_to_cell(cells)
    assert np.array_equal(full.data[rc[:, 0], rc[:, 1]].reshape(win.shape), win.data)
    edge = mapper.grid(window=(-100.0, -100.0, 1.0))  # clipped to the grid, never empty
    assert edge.shape[0] >= 1 and edge.shape[1] >= 1


def test_sensor_offset_is_applied():
    world = room()
    off = (0.3, 0.1, 0.2)
    p = POSES[:3]
    with_off = build_map(scans_along(world, p, T_base_laser=off), p, LogMappingConfig(resolution=RES))
    d_true = distance_field(world.occupied, RES)
    wc = world.geometry.world_to_cell(with_off.geometry.cell_to_world(np.argwhere(with_off.occupied)))
    assert np.mean(d_true[wc[:, 0], wc[:, 1]] <= 1.01 * RES) > 0.97


def test_bad_inputs():
    world = room()
    scans = scans_along(world, POSES[:2])
    with pytest.raises(ConfigError):
        build_map(scans, POSES[:3])
    with pytest.raises(ConfigError):
        build_map([], np.zeros((0, 3)))
    with pytest.raises(ConfigError, match="max_cells"):
        build_map(scans, POSES[:2] * [1000.0, 1.0, 1.0], LogMappingConfig(max_cells=10_000))
    with pytest.raises(ConfigError):
        LogMappingConfig(l_miss=0.2)
    with pytest.raises(ConfigError):
        LogMapper(GridGeometry(0.05, (0.0, 0.0, 0.3), (10, 10)))


class _Log:
    def __init__(self, scans, odom, reference):
        self.scans, self.odom, self.reference = scans, odom, reference


def test_map_from_log_pose_choice():
    world = room()
    scans = scans_along(world, POSES)
    odom = POSES + [0.5, 0.0, 0.0]
    with_ref = map_from_log(_Log(scans, odom, POSES))
    assert with_ref.meta["poses"] == "reference"
    raw = map_from_log(_Log(scans, odom, None))
    assert raw.meta["poses"] == "odometry"
    assert map_from_log(_Log(scans, odom, POSES), poses="odometry").meta["poses"] == "odometry"
    with pytest.raises(ConfigError, match="no reference"):
        map_from_log(_Log(scans, odom, None), poses="reference")


@needs_data
@pytest.mark.realdata
def test_intel_excerpt_map_explains_its_scans():
    from toponav.io.logs import read_log
    from toponav.localization.log_localize import ScanFit

    log = read_log(SHARED_DATA / "radish-carmen-corrected" / "intel-corrected.log.gz", max_scans=120)
    grid = map_from_log(log)
    assert grid.meta["poses"] == "reference"
    fit = ScanFit(grid, 2.0)
    f = np.array([fit(p, s) for p, s in zip(log.reference, log.scans)])
    assert np.median(f) > 0.95
    # a wrong pose explains much less
    shifted = np.array([fit(p + [0.3, 0.0, 0.05], s) for p, s in zip(log.reference[:20], log.scans[:20])])
    assert np.median(shifted) < np.median(f[:20]) - 0.2
