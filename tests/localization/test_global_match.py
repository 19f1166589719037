"""Global branch-and-bound matching: exact on its lattice (brute-force reference), unique where the
map is distinctive, ambiguous where it is not, and keyframes placed against odometry drift."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, inverse
from toponav.core.types import LaserScan
from toponav.localization import _global_match_kernels as K
from toponav.localization.global_match import GlobalMatchConfig, GlobalMatcher, KeyframeEvidence
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

BEAMS = np.deg2rad(np.arange(-135.0, 135.5, 1.0))


def _office() -> OccupancyGrid:
    """12 m x 8 m with rooms of different sizes and a few boxes (no symmetry)."""
    occ = np.zeros((160, 240), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[90:92, :150] = True
    occ[90:160, 70:72] = True
    occ[120:122, 72:150] = True
    occ[30:50, 180:195] = True
    occ[20:24, 40:90] = True
    occ[60:64, 110:114] = True
    occ[90:92, 30:42] = False  # doors
    occ[100:112, 70:72] = False
    return OccupancyGrid.from_masks(occ, 0.05)


def _corridor() -> OccupancyGrid:
    """A plain 30 m x 2 m corridor: every place along it looks the same."""
    occ = np.zeros((40, 600), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    return OccupancyGrid.from_masks(occ, 0.05)


def _scan(caster: Raycaster, pose, rng=None) -> LaserScan:
    r = caster.cast_poses(np.asarray(pose, dtype=np.float64), BEAMS, 12.0)
    if rng is not None:
        r = np.where(r < 12.0, r + rng.normal(0.0, 0.01, r.shape), r)
    return LaserScan(r, BEAMS.copy(), 0.05, 12.0)


def test_one_scan_is_found_over_the_whole_map_and_is_unique():
    grid = _office()
    gm = GlobalMatcher(grid)
    caster = Raycaster(grid)
    for truth in ([3.0, 2.0, 0.4], [9.5, 6.5, -2.0], [5.0, 5.2, 2.9]):
        pts = _scan(caster, truth, np.random.default_rng(1)).points_base()
        m = gm.match(pts)
        assert m.pose is not None and m.unique, m
        assert math.hypot(m.pose[0] - truth[0], m.pose[1] - truth[1]) < 0.15
        assert abs(float(np.angle(np.exp(1j * (m.pose[2] - truth[2]))))) < math.radians(2.5)
        assert m.fit > 0.9 and m.margin >= gm.config.min_margin


def test_a_featureless_corridor_is_not_unique():
    grid = _corridor()
    gm = GlobalMatcher(grid)
    pts = _scan(Raycaster(grid), [15.0, 1.0, 0.0]).points_base()
    m = gm.match(pts)
    assert m.pose is not None and not m.unique and m.margin < 1.0
    assert m.fit > 0.9  # it fits perfectly, just everywhere


def test_branch_and_bound_equals_brute_force_on_its_lattice():
    grid = _office()
    gm = GlobalMatcher(grid, GlobalMatchConfig(angle_step=math.radians(10.0), resolution=0.2, depth=3))
    pts = gm.thin(_scan(Raycaster(grid), [6.2, 3.1, 1.0]).points_base())
    ox, oy = gm._offsets(pts)
    rows, cols = gm.shape
    pad = (1 << gm.config.depth) - 1
    stand = gm._free[0, pad:, pad:]
    best = -1.0
    for a in range(len(gm.angles)):
        for cy in range(rows):
            for cx in range(cols):
                if stand[cy, cx]:
                    best = max(best, K._bound(gm._levels[0], ox[a], oy[a], cx, cy, pad))
    none = np.zeros((0, 3), dtype=np.int64)
    for top in (0, 1, 2, 3):
        a, cx, cy, s = gm._search(ox, oy, none, 0.0, top=top)
        assert s == pytest.approx(best, rel=1e-12)
        assert K._bound(gm._levels[0], ox[a], oy[a], cx, cy, pad) == pytest.approx(best, rel=1e-12)
    # every pooled level bounds every pose below it
    for h in range(1, gm.config.depth + 1):
        assert np.all(gm._levels[h] >= gm._levels[h - 1] - 1e-6)


def test_keyframes_are_placed_against_drifting_odometry():
    grid = _office()
    caster = Raycaster(grid)
    rng = np.random.default_rng(3)
    truth = [np.array([1.0 + 0.25 * k, 1.2 + 0.02 * k, 0.05]) for k in range(30)]
    truth += [np.array([8.25, 1.8 + 0.25 * k, 1.57]) for k in range(16)]
    odom = [truth[0].copy()]
    for a, b in zip(truth[:-1], truth[1:], strict=False):
        inc = compose(inverse(a), b)
        inc = inc * np.array([1.08, 1.0, 1.0]) + np.array([0.0, 0.0, 0.02])  # 8 % long, 0.02 rad per step
        odom.append(compose(odom[-1], inc))
    ev = KeyframeEvidence(size=16)
    raw = KeyframeEvidence(size=16)
    for p, o in zip(truth, odom, strict=False):
        s = _scan(caster, p, rng)
        assert ev.add(o, s) == raw.add(o, s)
    assert len(ev) == 16 and ev.path_length() > 4.0
    gm = GlobalMatcher(grid)
    placed_fit = gm.fit(truth[-1], ev.cloud(odom[-1]))
    raw_fit = gm.fit(truth[-1], raw.cloud(odom[-1], placed=False))
    assert ev.n_matched >= 12
    assert placed_fit > 0.9 and placed_fit > raw_fit + 0.2
    assert not ev.add(odom[-1], _scan(caster, truth[-1]))  # no motion: no keyframe


def test_config_errors():
    with pytest.raises(ConfigError, match="min_margin"):
        GlobalMatchConfig(min_margin=-1.0)
    with pytest.raises(ConfigError, match="depth"):
        GlobalMatchConfig(depth=13)
    with pytest.raises(ConfigError, match="KeyframeEvidence"):
        KeyframeEvidence(size=0)
    gm = GlobalMatcher(_office())
    m = gm.match(np.zeros((3, 2)))
    assert m.pose is None and not m.unique
