"""The heading change of a loop closure: the median bearing / column shift of the inliers, not Similarity.tx."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import CameraSpec
from toponav.vision.camera_model import camera_model
from toponav.vision.geometry import heading_change, median_column_shift, ransac_similarity

W, H = 320, 240


def _scene(rng, n=120):
    return np.column_stack([rng.uniform(20, W - 20, n), rng.uniform(20, H - 20, n)])


def test_tx_is_not_the_image_shift_but_the_inlier_median_is():
    # A small zoom and roll about the image centre plus a pure shift: what a closure 20 cm off the node,
    # turned by a few degrees, looks like. tx (the shift of the corner) is far off; the centre's shift
    # and the inliers' median column shift are right.
    rng = np.random.default_rng(0)
    p = _scene(rng)
    c = np.array([W / 2, H / 2])
    s, rot, shift = 1.08, math.radians(2.0), np.array([-17.0, 1.5])
    r = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    q = (p - c) @ (s * r).T + c + shift
    q[:15] += rng.uniform(-60, 60, (15, 2))  # outliers
    sim = ransac_similarity(p, q, np.random.default_rng(1))
    assert sim.ok
    assert abs(sim.tx - shift[0]) > 5.0  # the trap (8-43 deg as a heading on simulated closures)
    dx, _ = sim.shift_at(*c)
    assert dx == pytest.approx(shift[0], abs=0.5)
    med = median_column_shift(p, q, sim.inliers)
    assert med == pytest.approx(shift[0], abs=2.5)  # zoom spreads the shifts symmetrically about the centre


def test_heading_change_from_bearings_recovers_a_rotation():
    cam = camera_model(CameraSpec(kind="pinhole", width=W, height=H, n_cameras=1, hfov_deg=90.0, vfov_deg=70.0))
    rng = np.random.default_rng(2)
    b_map = rng.uniform(-0.6, 0.6, 80)
    for delta in (math.radians(-8.0), math.radians(4.73), math.radians(12.0)):
        b_live = b_map - delta + rng.normal(0, 0.002, b_map.size)
        b_live[:10] = rng.uniform(-0.7, 0.7, 10)  # mismatches (not inliers)
        inl = np.ones(b_map.size, dtype=bool)
        inl[:10] = False
        assert heading_change(b_map, b_live, inl) == pytest.approx(delta, abs=math.radians(0.3))
        # and through the camera model: pixels -> bearings
        x_map, _, ok = cam.ray_to_pixel(b_map[10:], np.zeros(70))
        x_live, _, ok2 = cam.ray_to_pixel(b_live[10:], np.zeros(70))
        bm, bl = cam.bearing(x_map), cam.bearing(x_live)
        assert heading_change(bm, bl, ok & ok2) == pytest.approx(delta, abs=math.radians(0.3))


def test_heading_helpers_validate_and_handle_no_inliers():
    assert math.isnan(heading_change(np.zeros(3), np.zeros(3), np.zeros(3, bool)))
    assert math.isnan(median_column_shift(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros(3, bool)))
    with pytest.raises(ConfigError):
        heading_change(np.zeros(3), np.zeros(4), np.ones(3, bool))
    with pytest.raises(ConfigError):
        median_column_shift(np.zeros((3, 2)), np.zeros((3, 2)), np.ones(2, bool))
    # wrapped shifts on a panorama: 510 px to the right on a 512 px image is 2 px to the left
    p = np.array([[500.0, 10.0], [505.0, 20.0]])
    q = p + [-2.0, 0.0]
    q[:, 0] = (q[:, 0] + 512) % 512
    assert median_column_shift(p, q, np.ones(2, bool), wrap_width=512) == pytest.approx(-2.0)
