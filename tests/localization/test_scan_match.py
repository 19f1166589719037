"""Correlative scan matching against a plan that lacks the furniture, with stacked evidence."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative
from toponav.core.types import LaserScan
from toponav.localization.scan_match import ScanEvidence, ScanMatcher, ScanMatcherConfig
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

RES = 0.05
BEAMS = np.linspace(-0.75 * np.pi, 0.75 * np.pi, 271)


def _grid(free, solid=(), size=(16.0, 12.0)):
    rows, cols = int(size[1] / RES), int(size[0] / RES)
    ys = (np.arange(rows) + 0.5) * RES
    xs = (np.arange(cols) + 0.5) * RES
    X, Y = np.meshgrid(xs, ys)
    occ = np.ones((rows, cols), dtype=bool)
    for x0, y0, x1, y1 in free:
        occ[(X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)] = False
    for x0, y0, x1, y1 in solid:
        occ[(X >= x0) & (X <= x1) & (Y >= y0) & (Y <= y1)] = True
    return OccupancyGrid.from_masks(occ, RES)


# An L-shaped room: plenty of structure in x, y and heading.
ROOM = [(1.0, 1.0, 9.0, 5.0), (6.0, 5.0, 9.0, 10.0)]
FURNITURE = [(2.0, 1.0, 4.0, 1.6), (7.5, 7.0, 9.0, 8.0), (4.5, 3.5, 5.2, 4.2)]


def _scan(grid, pose):
    r = Raycaster(grid).cast_poses(np.asarray(pose, dtype=np.float64), BEAMS, 10.0).reshape(-1)
    return LaserScan(ranges=r, angles=BEAMS.copy(), range_min=0.05, range_max=10.0)


def test_recovers_an_offset_despite_furniture_the_plan_lacks():
    plan = _grid(ROOM)
    world = _grid(ROOM, FURNITURE)
    truth = np.array([5.0, 2.5, 0.4])
    ev = ScanEvidence(size=1, max_beams=271)
    ev.add(np.zeros(3), _scan(world, truth))
    m = ScanMatcher(plan)
    prior = truth + [0.25, -0.2, 0.08]
    res = m.match(prior, ev.cloud())
    assert res.accepted and res.gain > 2.0
    err = relative(truth, res.pose)
    # The Gaussian prior on the correction shrinks it a little toward the prior pose.
    assert np.hypot(*err[:2]) < 0.1 and abs(err[2]) < 0.02, err
    assert res.inlier_fraction > res.prior_inlier_fraction


def test_a_featureless_corridor_does_not_slide():
    corridor = [(0.5, 4.0, 15.5, 6.0)]
    plan = _grid(corridor)
    truth = np.array([8.0, 5.0, 0.0])
    ev = ScanEvidence(size=1, max_beams=271, max_range=5.0)  # the corridor's ends out of reach
    ev.add(np.zeros(3), _scan(plan, truth))
    prior = truth + [0.3, 0.2, 0.0]
    res = ScanMatcher(plan).match(prior, ev.cloud())
    assert abs(res.pose[1] - truth[1]) < 0.05  # across: corrected
    assert abs(res.pose[0] - prior[0]) < 0.1  # along: the prior holds, it does not jump


def test_evidence_stacks_scans_by_odometry():
    plan = _grid(ROOM)
    T_odom_map = np.array([2.0, -1.0, 0.3])  # odometry frame anywhere
    ev = ScanEvidence(size=3, max_beams=100)
    poses = [np.array([3.0, 2.0, 0.0]), np.array([4.0, 2.5, 0.3]), np.array([5.0, 3.0, 0.8])]
    for p in poses:
        ev.add(compose(T_odom_map, p), _scan(plan, p))
    assert len(ev) == 3
    assert np.allclose(ev.last_odom(), compose(T_odom_map, poses[-1]))
    cloud = ev.cloud()
    assert len(cloud) == 300
    m = ScanMatcher(plan)
    assert m.inlier_fraction(poses[-1], cloud) > 0.95
    assert m.inlier_fraction(poses[-1] + [0.3, 0.3, 0.1], cloud) < 0.8
    ev.clear()
    assert len(ev) == 0 and ev.cloud().shape == (0, 2)
    with pytest.raises(ConfigError):
        ev.last_odom()


def test_config_and_small_clouds():
    with pytest.raises(ConfigError, match="sigma"):
        ScanMatcherConfig(sigma=0.0)
    with pytest.raises(ConfigError, match="min_inlier_fraction"):
        ScanMatcherConfig(min_inlier_fraction=1.5)
    res = ScanMatcher(_grid(ROOM)).match([5.0, 2.5, 0.0], np.zeros((3, 2)))
    assert not res.accepted and np.allclose(res.pose, [5.0, 2.5, 0.0])
