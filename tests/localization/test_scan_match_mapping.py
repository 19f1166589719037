"""Scan-matched mapping: drifting odometry corrected against the map built so far."""

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative
from toponav.core.types import LaserScan
from toponav.localization.scan_match_mapping import ScanMatchMappingConfig, scan_matched_poses
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.log_mapping import LogMappingConfig, build_map
from toponav.maps.raycast import Raycaster

BEAMS = np.deg2rad(np.arange(-135.0, 135.5, 1.0))


def _world() -> OccupancyGrid:
    """Offices around a 16 m x 10 m loop of corridors, at 0.05 m."""
    occ = np.zeros((240, 360), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[60:180, 60:300] = True  # the block the corridors go round
    occ[61:179, 61:299] = False
    occ[60:180, 180] = True  # with a wall inside it
    for c in (20, 100, 140, 230, 330):
        occ[:40, c] = True  # office walls off the outer corridors, seen as features
        occ[200:, c] = True
    occ[100:140, 320:340] = True  # a pillar in the east corridor
    occ = np.pad(occ, 20)  # 1 m of room around the outer wall, so that distances there are measured
    return OccupancyGrid(np.where(occ, 100, 0).astype(np.int8), GridGeometry(0.05, (-1.0, -1.0, 0.0), occ.shape))


def _drive(grid, rng, drift=0.04):
    """A lap of the loop corridor at 0.2 m steps; odometry with a systematic heading drift and noise."""
    corners = [(2.0, 2.0), (16.0, 2.0), (16.0, 10.0), (2.0, 10.0), (2.0, 2.0), (9.0, 2.0)]
    truth = []
    for (x0, y0), (x1, y1) in zip(corners[:-1], corners[1:]):
        n = int(round(math.hypot(x1 - x0, y1 - y0) / 0.2))
        th = math.atan2(y1 - y0, x1 - x0)
        for k in range(n):
            truth.append((x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n, th))
    truth = np.array(truth)
    rc = Raycaster(grid)
    ranges = rc.cast_poses(truth, BEAMS, 20.0)
    ranges = np.where(ranges >= 20.0, 20.0, ranges + rng.normal(0.0, 0.01, ranges.shape))
    scans = [LaserScan(ranges=r, angles=BEAMS, range_min=0.05, range_max=20.0) for r in ranges]
    odom = [truth[0].copy()]
    for a, b in zip(truth[:-1], truth[1:]):
        inc = relative(a, b)
        inc = inc * (1.0 + 0.03 * rng.standard_normal(3)) + [0.0, 0.0, drift * 0.2]
        odom.append(compose(odom[-1], inc))
    return truth, np.array(odom), scans


def test_scan_matching_removes_the_odometry_drift():
    grid = _world()
    truth, odom, scans = _drive(grid, np.random.default_rng(0))
    res = scan_matched_poses(scans, odom)
    e_odom = np.hypot(*(odom[:, :2] - truth[:, :2]).T)
    e_match = np.hypot(*(res.poses[:, :2] - truth[:, :2]).T)
    assert e_odom.max() > 2.0  # the odometry alone ends metres off
    assert np.median(e_match) < 0.1 and e_match.max() < 0.3
    assert res.stats["acceptance"] > 0.8 and res.added.all()
    # The map drawn at the matched poses agrees with the world: its walls lie on the world's walls.
    m = res.grid
    d = LikelihoodField(grid, 1.0).distance_at(m.geometry.cell_to_world(np.argwhere(m.occupied)))
    assert np.percentile(d, 90) <= 0.101  # two cells
    # The odometry's own map does not.
    bad = build_map(scans, odom, LogMappingConfig())
    d_bad = LikelihoodField(grid, 1.0).distance_at(bad.geometry.cell_to_world(np.argwhere(bad.occupied)))
    assert np.percentile(d_bad, 90) > 0.3


def test_scans_without_motion_are_not_matched_and_bad_input():
    grid = _world()
    truth, odom, scans = _drive(grid, np.random.default_rng(1), drift=0.0)
    still = np.repeat(odom[:1], 5, axis=0)
    res = scan_matched_poses(scans[:5], still)
    assert res.added.sum() == 1 and np.allclose(res.poses, still)
    with pytest.raises(ConfigError, match="one odometry pose per scan"):
        scan_matched_poses(scans[:3], odom[:2])
    with pytest.raises(ConfigError, match="refresh"):
        ScanMatchMappingConfig(refresh=0)
    with pytest.raises(ConfigError, match="non-finite"):
        scan_matched_poses(scans[:2], np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))


def test_cropped_grid_keeps_the_map_frame():
    data = np.full((50, 60), -1, dtype=np.int8)
    data[10:20, 30:40] = 0
    data[15, 35] = 100
    g = OccupancyGrid(data, GridGeometry(0.1, (1.0, 2.0, 0.5), data.shape))
    c = g.cropped(2)
    assert c.shape == (14, 14)
    world = g.geometry.cell_to_world(np.array([[15, 35]]))
    assert np.allclose(c.geometry.cell_to_world(c.geometry.world_to_cell(world)), world)
    assert c.occupied[c.geometry.world_to_cell(world)[0][0], c.geometry.world_to_cell(world)[0][1]]
    assert OccupancyGrid(np.full((3, 3), -1, np.int8), GridGeometry(0.1, (0, 0, 0), (3, 3))).cropped().shape == (3, 3)
