"""ORB and SIFT on rendered panoramas: matches across a 1 m move and a lighting change, apparent sizes."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.sim.camera import DAYLIGHT, DIM
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features, match
from toponav.vision.geometry import ransac_similarity

FRONT = np.radians(60.0)
BACK = np.radians(120.0)


def _ratios(m):
    b = m.a.bearing[m.ia]
    r = m.scale_ratio()
    return r[np.abs(b) < FRONT], r[np.abs(b) > BACK]


@pytest.mark.parametrize("lighting", [None, DAYLIGHT, DIM], ids=["same-light", "daylight", "dim"])
def test_sift_matches_across_one_metre_and_lighting(camera, corridor, lighting):
    """Moving 1 m forward, features ahead grow and features behind shrink."""
    fx = FeatureExtractor(FeatureConfig(kind="sift"), camera.model)
    a = fx(camera.render(corridor))
    b = fx(camera.render(corridor + [1.0, 0.0, 0.0], lighting=lighting))
    assert len(a) > 300 and len(b) > 250
    m = match(a, b)
    assert len(m) >= 35
    front, back = _ratios(m)
    assert len(front) >= 8 and len(back) >= 8
    assert np.median(front) > 1.15
    assert np.median(back) < 0.85
    if lighting is None:
        same = match(a, fx(camera.render(corridor)))
        assert len(same) >= 2 * len(m)
        assert np.median(same.scale_ratio()) == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("lighting", [None, DAYLIGHT, DIM], ids=["same-light", "daylight", "dim"])
def test_orb_matches_across_one_metre_and_lighting(camera, corridor, lighting):
    """ORB matches too; its scales come in pyramid steps of 1.2 and, under a lighting change, the few
    matches ahead of the robot are too noisy for their sizes to tell a direction, so the size
    direction is asserted under the same light only (visual path control uses SIFT)."""
    fx = FeatureExtractor(FeatureConfig(kind="orb", n_features=1000), camera.model)
    a = fx(camera.render(corridor))
    m = match(a, fx(camera.render(corridor + [1.0, 0.0, 0.0], lighting=lighting)))
    assert len(m) >= 30
    if lighting is None:
        front, back = _ratios(m)
        assert np.mean(np.log(front)) > np.mean(np.log(back)) + 0.1
        assert np.mean(np.log(front)) > 0.0 > np.mean(np.log(back))


def test_bearings_follow_a_rotation(camera, corridor):
    """Turning the robot left by 0.5 rad lowers every feature's bearing by 0.5 rad."""
    fx = FeatureExtractor(FeatureConfig(kind="sift"), camera.model)
    a = fx(camera.render(corridor))
    b = fx(camera.render(corridor + [0.0, 0.0, 0.5]))
    m = match(a, b)
    assert len(m) > 50
    assert np.median(m.bearing_change()) == pytest.approx(-0.5, abs=0.01)
    # in the image that is a circular shift to the right: a similarity of scale 1, no rotation
    p, q = m.points()
    sim = ransac_similarity(p, q, np.random.default_rng(0), wrap_width=camera.model.width)
    assert sim.ok and sim.n_inliers > 0.7 * len(m)
    assert sim.scale == pytest.approx(1.0, abs=0.02) and abs(sim.rotation) < 0.02
    assert sim.tx == pytest.approx(0.5 / camera.model.rad_per_px, abs=1.5)


def test_apparent_size_and_seam(camera, corridor):
    fx = FeatureExtractor(FeatureConfig(kind="orb"), camera.model)
    f = fx(camera.render(corridor))
    assert np.allclose(f.angular_size, f.size * camera.model.rad_per_px)
    assert np.all((f.xy[:, 0] >= -0.5) & (f.xy[:, 0] < camera.model.width - 0.5))
    # wrap padding finds features on the seam (behind the robot) that a plain detector misses
    plain = FeatureExtractor(FeatureConfig(kind="orb"), None)(camera.render(corridor))
    w = camera.model.width
    near_seam = lambda x: (x < 12) | (x > w - 12)  # noqa: E731
    assert near_seam(f.xy[:, 0]).sum() > near_seam(plain.xy[:, 0]).sum()
    assert np.all(np.isnan(plain.bearing))


def test_match_rules():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(60, 128)).astype(np.float32)

    def feats(desc):
        n = len(desc)
        z = np.zeros(n)
        return Features(np.zeros((n, 2)), z + 3, z, z, np.zeros(n, np.int32), desc, z, z, z + 0.01, "sift")

    a = feats(d)
    noisy = d[:40] + 0.05 * rng.normal(size=(40, 128)).astype(np.float32)
    b = feats(np.concatenate([noisy, d[:1] + 0.05 * rng.normal(size=(1, 128)).astype(np.float32)]))
    m = match(a, b)
    assert len(m) < 40  # a[0] has two near-identical candidates: the ratio test drops it
    assert 0 not in m.ia
    assert len(np.unique(m.ib)) == len(m.ib)
    assert set(m.ia) <= set(range(40)) and np.array_equal(m.ia, m.ib)
    loose = match(a, b, ratio=1.0, mutual=False)
    assert len(np.unique(loose.ib)) == len(loose.ib) and len(loose) >= len(m)
    with pytest.raises(ConfigError):
        match(a, Features.empty("orb"))
    assert len(match(a, Features.empty("sift"))) == 0
