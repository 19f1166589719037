"""2-point RANSAC for a 2D similarity."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.vision.geometry import RansacConfig, Similarity, ransac_similarity


def _truth(p, s, th, t):
    c, sn = np.cos(th), np.sin(th)
    return s * (p @ np.array([[c, -sn], [sn, c]]).T) + t


def test_recovers_a_similarity_among_outliers():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 300, (120, 2))
    q = _truth(p, 1.15, 0.12, np.array([20.0, -7.0])) + rng.normal(0, 0.5, (120, 2))
    out = rng.choice(120, 50, replace=False)
    q[out] = rng.uniform(0, 300, (50, 2))
    sim = ransac_similarity(p, q, np.random.default_rng(1))
    assert sim.ok
    assert sim.scale == pytest.approx(1.15, abs=0.01)
    assert sim.rotation == pytest.approx(0.12, abs=0.01)
    assert (sim.tx, sim.ty) == pytest.approx((20.0, -7.0), abs=1.0)
    truth = np.ones(120, bool)
    truth[out] = False
    assert (sim.inliers == truth).mean() > 0.97
    assert np.allclose(sim.apply(p[truth]), q[truth], atol=3.0)


def test_wrapping_shift_across_the_seam():
    rng = np.random.default_rng(2)
    w = 512
    p = np.column_stack([rng.uniform(0, w, 60), rng.uniform(0, 128, 60)])
    q = p.copy()
    q[:, 0] = (q[:, 0] + 100.0) % w
    sim = ransac_similarity(p, q, np.random.default_rng(3), wrap_width=w)
    assert sim.ok and sim.n_inliers == 60
    assert sim.scale == pytest.approx(1.0, abs=1e-6) and sim.tx == pytest.approx(100.0, abs=1e-6)
    # without wrapping, the points that crossed the seam are outliers
    plain = ransac_similarity(p, q, np.random.default_rng(3))
    assert plain.n_inliers < 60


def test_too_little_support():
    rng = np.random.default_rng(4)
    p = rng.uniform(0, 100, (10, 2))
    q = rng.uniform(0, 100, (10, 2))
    sim = ransac_similarity(p, q, rng, RansacConfig(min_inliers=5))
    assert not sim.ok
    one = ransac_similarity(p[:1], q[:1], rng)
    assert isinstance(one, Similarity) and not one.ok and one.n_inliers == 0
    with pytest.raises(ConfigError):
        ransac_similarity(p, q[:5], rng)
    with pytest.raises(ConfigError):
        RansacConfig(threshold=0.0)
