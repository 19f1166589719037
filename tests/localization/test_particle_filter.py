"""The particle-filter core: gating, bookkeeping, resampling, views; both laser filters on it; and a
filter over a topological map (node + offset along an edge) built on it without changing it."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import relative
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.localization.particle_filter import MotionModel, ParticleFilter, SensorModel
from toponav.localization.scale_mcl import ScaleMCL, ScaleMCLConfig
from toponav.maps.grid import OccupancyGrid


class _Shift:
    """Adds the x increment of the odometry; records its calls."""

    def __init__(self) -> None:
        self.calls = 0

    def move(self, particles, odom_from, odom_to, rng):
        self.calls += 1
        return particles + relative(odom_from, odom_to)[0]


class _Gauss:
    """Weighs by a Gaussian around the measured value; a measurement of None-like -1 is unusable."""

    def __init__(self) -> None:
        self.calls = 0

    def observe(self, z):
        return None if z < 0 else z

    def weigh(self, particles, weights, z):
        self.calls += 1
        return weights * np.exp(-0.5 * ((particles[:, 0] - z) / 0.2) ** 2)


def _filter(n=200, min_d=0.5, ratio=0.5, seed=0):
    pf = ParticleFilter(_Shift(), _Gauss(), np.random.default_rng(seed), dim=1, particles=n, update_min_d=min_d,
                        update_min_a=1.0, resample_ess_ratio=ratio)  # fmt: skip
    pf.init_particles(np.linspace(0.0, 10.0, n)[:, None])
    return pf


def test_gating_the_first_measurement_and_unusable_ones():
    pf = _filter()
    # The first measurement after a start is weighed without motion.
    assert pf.update([0.0, 0.0, 0.0], 3.0) and pf.sensor.calls == 1 and pf.motion.calls == 0
    # Then nothing happens until the odometry has moved update_min_d.
    assert not pf.update([0.2, 0.0, 0.0], 3.2) and pf.sensor.calls == 1 and pf.motion.calls == 0
    assert pf.update([0.6, 0.0, 0.0], 3.6) and pf.motion.calls == 1 and pf.sensor.calls == 2
    # A motion step without a measurement: the next measurement is weighed whatever the motion.
    assert not pf.update([1.2, 0.0, 0.0], None) and pf.motion.calls == 2
    assert pf.update([1.2, 0.0, 0.0], 4.2) and pf.motion.calls == 2 and pf.sensor.calls == 3
    # An unusable measurement leaves the weights alone and keeps the next one due.
    w = pf.weights.copy()
    assert not pf.update([1.8, 0.0, 0.0], -1.0) and pf.sensor.calls == 3
    np.testing.assert_array_equal(pf.weights, w)
    assert pf.update([1.8, 0.0, 0.0], 4.8) and pf.n_updates == 4
    # The particles moved with every increment (1.8 in all) and the weighted mean follows z - 1.8 + 1.8.
    assert float(pf.weights @ pf.particles[:, 0]) == pytest.approx(4.8, abs=0.1)


def test_posterior_views_resampling_and_resize():
    pf = _filter(n=400, ratio=0.9)
    pf.update([0.0, 0.0, 0.0], 5.0)
    post_p, post_w = pf.posterior
    assert pf.n_resamples == 1  # the Gaussian left few effective particles
    # The posterior is the weighted set before resampling; the current set is equally weighted.
    assert not np.allclose(post_w, post_w[0]) and np.allclose(pf.weights, 1.0 / 400)
    assert pf.n_eff == pytest.approx(400.0)
    for a in (pf.particles, pf.weights, post_p, post_w):
        with pytest.raises(ValueError):
            a[0] = 0.0
    pf.resize(50)
    assert pf.n_particles == 50 and pf.weights.sum() == pytest.approx(1.0)
    assert np.all(np.abs(pf.particles[:, 0] - 5.0) < 1.0)
    with pytest.raises(ConfigError):
        pf.resize(0)


def test_same_seed_same_particles_and_validation():
    a, b = _filter(seed=4, ratio=1.0), _filter(seed=4, ratio=1.0)
    for k in range(6):
        a.update([0.6 * k, 0.0, 0.0], 2.0 + 0.6 * k)
        b.update([0.6 * k, 0.0, 0.0], 2.0 + 0.6 * k)
    np.testing.assert_array_equal(a.particles, b.particles)
    with pytest.raises(ConfigError, match="needs an initialisation"):
        ParticleFilter(_Shift(), _Gauss(), np.random.default_rng(0), dim=1, particles=5, update_min_d=0.0,
                       update_min_a=0.0).update([0.0, 0.0, 0.0], 1.0)  # fmt: skip
    with pytest.raises(ConfigError, match="particles"):
        a.init_particles(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="odom"):
        a.update([0.0, np.nan, 0.0], 1.0)
    for kw in ({"particles": 0}, {"update_min_d": -1.0}, {"resample_ess_ratio": 2.0}):
        args = {"dim": 1, "particles": 5, "update_min_d": 0.0, "update_min_a": 0.0} | kw
        with pytest.raises(ConfigError):
            ParticleFilter(_Shift(), _Gauss(), np.random.default_rng(0), **args)


def test_both_laser_filters_are_the_core_with_their_models():
    occ = np.zeros((40, 40), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    grid = OccupancyGrid.from_masks(occ, 0.05)
    mcl = MonteCarloLocalizer(grid, MCLConfig(particles=10), np.random.default_rng(0))
    smcl = ScaleMCL(grid, ScaleMCLConfig(particles=10), np.random.default_rng(0), direction=0.0)
    for f, dim in ((mcl, 3), (smcl, 5)):
        assert isinstance(f, ParticleFilter)
        assert isinstance(f.motion, MotionModel) and isinstance(f.sensor, SensorModel)
        assert f.particles.shape[1] == dim


# -- a third filter: particles on the edges of a topological map ----------------------------------------
#
# A corridor of nodes 0 - 1 - 2 - 3 - 4, 2 m apart. A particle is (edge, offset along it [m]); the
# robot drives along the chain; the "image similarity" of a place is high near nodes 1 and 3 only
# (two look-alike places), and a weak place signature tells node 1 from node 3.

_EDGE_LEN = 2.0
_N_EDGES = 4


class _AlongEdges:
    def __init__(self, sd: float = 0.05) -> None:
        self.sd = sd

    def move(self, particles, odom_from, odom_to, rng):
        step = relative(odom_from, odom_to)[0]
        s = particles[:, 0] * _EDGE_LEN + particles[:, 1] + step + rng.normal(0.0, self.sd, len(particles))
        s = np.clip(s, 0.0, _N_EDGES * _EDGE_LEN - 1e-9)
        edge = np.floor(s / _EDGE_LEN)
        return np.column_stack([edge, s - edge * _EDGE_LEN])


class _Similarity:
    """The measurement: where along the chain the robot is (s), seen only as image similarities."""

    def observe(self, s_true):
        return float(s_true)

    def weigh(self, particles, weights, s_true):
        s = particles[:, 0] * _EDGE_LEN + particles[:, 1]

        def sim(x):  # similarity to the nearest of the look-alike nodes 1 and 3
            return np.exp(-0.5 * (np.minimum(np.abs(x - 2.0), np.abs(x - 6.0)) / 0.3) ** 2)

        signature = np.exp(-0.5 * ((s - s_true) / 3.0) ** 2)  # weak: tells the two apart slowly
        like = 1e-3 + np.exp(-0.5 * ((sim(s) - sim(np.array([s_true]))) / 0.1) ** 2) * signature
        return weights * like


def test_a_topological_filter_fits_the_core_unchanged():
    rng = np.random.default_rng(2)
    n = 2000
    pf = ParticleFilter(_AlongEdges(), _Similarity(), rng, dim=2, particles=n, update_min_d=0.15, update_min_a=1.0)
    s0 = rng.uniform(0.0, _N_EDGES * _EDGE_LEN - 1e-9, n)
    pf.init_particles(np.column_stack([np.floor(s0 / _EDGE_LEN), s0 - np.floor(s0 / _EDGE_LEN) * _EDGE_LEN]))
    s_true = 0.5
    for k in range(30):
        s_true += 0.2
        pf.update([0.2 * (k + 1), 0.0, 0.0], s_true)
    p, w = pf.posterior
    s = p[:, 0] * _EDGE_LEN + p[:, 1]
    assert pf.n_updates == 30 and pf.n_resamples > 0
    assert abs(float(w @ s) - s_true) < 0.3
    # Node and offset: the estimate is on the right edge.
    assert int(np.round(np.average(p[:, 0], weights=w))) == int(s_true // _EDGE_LEN)
