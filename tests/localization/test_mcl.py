import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative, wrap_angle
from toponav.core.types import LaserScan
from toponav.localization import (
    LikelihoodFieldModel,
    MCLConfig,
    MonteCarloLocalizer,
    ProductFieldConfig,
    ProductFieldModel,
)

TOUR = [
    (1.5, 1.5),
    (4.3, 2.5),
    (6.0, 2.5),
    (6.0, 1.2),
    (7.0, 3.5),
    (5.8, 4.8),
    (6.0, 2.5),
    (3.5, 2.5),
    (2.0, 3.0),
]


def _errors(est: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    return float(np.hypot(*(est[:2] - truth[:2]))), float(abs(wrap_angle(est[2] - truth[2])))


def _run(mcl: MonteCarloLocalizer, d, conv: list[bool] | None = None) -> list[tuple[float, float]]:
    errs = []
    for truth, odom, scan in zip(d.truth, d.odom, d.scans):
        mcl.update(odom, scan)
        errs.append(_errors(mcl.estimate(), truth))
        if conv is not None:
            conv.append(mcl.converged())
    return errs


def test_converges_from_a_wide_gaussian_prior(rooms, drive):
    d = drive(rooms, TOUR, np.random.default_rng(0), start_theta=0.3)
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=1500), np.random.default_rng(1))
    mcl.init_pose(d.truth[0] + [0.6, -0.5, 0.3], [1.0, 1.0, 0.5])
    assert not mcl.converged()
    errs = _run(mcl, d)
    pos, ang = errs[-1]
    assert pos < 0.2 and ang < 0.1
    assert mcl.converged()
    # It tracked along the way, not only at the end.
    assert max(e[0] for e in errs[len(errs) // 3 :]) < 0.3
    cov = mcl.covariance()
    assert cov.shape == (3, 3) and np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) >= -1e-12)


def test_converges_from_global_initialisation(rooms, drive):
    d = drive(rooms, TOUR, np.random.default_rng(3), start_theta=-2.0)
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=2000), np.random.default_rng(4))
    mcl.init_global()
    assert np.all(rooms.is_free(mcl.particles[:, :2]))
    assert not mcl.converged()
    errs = _run(mcl, d)
    pos, ang = errs[-1]
    assert pos < 0.2 and ang < 0.1
    assert mcl.converged()


def test_recovers_from_kidnapping(rooms, drive):
    rng = np.random.default_rng(5)
    before = drive(rooms, [(1.5, 1.5), (4.3, 2.5), (4.3, 1.9), (2.0, 2.0)], rng, start_theta=0.3)
    # Carried to the other room; the odometry does not notice.
    after = drive(
        rooms,
        [(6.0, 1.5), (7.0, 3.5), (5.8, 4.8), (6.0, 2.5), (3.5, 2.5), (2.0, 3.0), (4.0, 4.5)],
        rng,
        start_theta=2.0,
        odom0=before.odom[-1],
    )
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=2000), np.random.default_rng(6))
    mcl.init_pose(before.truth[0], [0.2, 0.2, 0.1])
    errs = _run(mcl, before)
    assert errs[-1][0] < 0.2 and mcl.converged()
    injected = mcl.n_injected
    after.truth, after.odom, after.scans = after.truth[1:], after.odom[1:], after.scans[1:]
    conv: list[bool] = []
    errs = _run(mcl, after, conv)
    assert errs[0][0] > 3.0  # really kidnapped
    assert mcl.n_injected > injected + 500  # augmented MCL noticed and injected
    pos, ang = errs[-1]
    assert pos < 0.2 and ang < 0.1
    assert mcl.converged()
    # Once found again, injection dies down and the filter stays converged.
    assert all(conv[-40:])
    assert mcl.injection_probability < 0.2


def test_update_schedule_and_odometry_between_updates(rooms, drive):
    d = drive(rooms, [(1.5, 1.5), (3.0, 1.5)], np.random.default_rng(7), step=0.06)
    d.odom = [compose([10.0, -5.0, 1.0], relative(d.truth[0], t)) for t in d.truth]  # exact odometry
    cfg = MCLConfig(particles=500, update_min_d=0.25, update_min_a=0.2)
    mcl = MonteCarloLocalizer(rooms, cfg, np.random.default_rng(8))
    mcl.init_pose(d.truth[0], [0.05, 0.05, 0.02])
    assert mcl.update(d.odom[0], None) is False  # no scan, no motion
    assert mcl.update(d.odom[0], d.scans[0]) is True  # the first scan always updates
    est0 = mcl.estimate()
    particles0 = mcl.particles.copy()
    ran = [mcl.update(d.odom[k], d.scans[k]) for k in range(1, 8)]
    # 0.06 m steps: updates from 0.25 m of motion on, i.e. every fifth step.
    assert ran == [False, False, False, False, True, False, False]
    mcl2 = MonteCarloLocalizer(rooms, cfg, np.random.default_rng(8))
    mcl2.init_pose(d.truth[0], [0.05, 0.05, 0.02])
    mcl2.update(d.odom[0], d.scans[0])
    for k in range(1, 4):
        assert mcl2.update(d.odom[k], d.scans[k]) is False
    # Below the thresholds the particles stay put and the estimate follows the odometry.
    np.testing.assert_array_equal(mcl2.particles, particles0)
    np.testing.assert_allclose(mcl2.estimate(), compose(est0, relative(d.odom[0], d.odom[3])), atol=1e-12)
    # Motion without a scan moves the particles; the next scan is then weighed at once.
    assert mcl2.update(d.odom[6], None) is False
    assert not np.array_equal(mcl2.particles, particles0)
    assert mcl2.update(d.odom[6], d.scans[6]) is True


def test_deterministic_for_a_seed(rooms, drive):
    d = drive(rooms, [(1.5, 1.5), (4.0, 2.5)], np.random.default_rng(9))

    def run(seed):
        mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=600), np.random.default_rng(seed))
        mcl.init_global()
        for odom, scan in zip(d.odom, d.scans):
            mcl.update(odom, scan)
        return mcl

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.particles, b.particles)
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.estimate(), b.estimate())
    assert not np.array_equal(a.particles, c.particles)


def test_estimate_picks_the_heavier_cluster_with_a_circular_mean(rooms):
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=1000), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    # 60 % of the particles around (2, 2, pi) straddling the wrap, 40 % around (6, 4, 0).
    heavy = np.column_stack(
        [rng.normal(2.0, 0.1, 600), rng.normal(2.0, 0.1, 600), rng.normal(np.pi, 0.05, 600)]
    )
    light = np.column_stack(
        [rng.normal(6.0, 0.1, 400), rng.normal(4.0, 0.1, 400), rng.normal(0.0, 0.05, 400)]
    )
    p = np.vstack([heavy, light])
    p[:, 2] = wrap_angle(p[:, 2])
    mcl._reset(p)
    est = mcl.estimate()
    assert np.hypot(est[0] - 2.0, est[1] - 2.0) < 0.03
    assert abs(wrap_angle(est[2] - np.pi)) < 0.02
    assert mcl.cluster_weight() == pytest.approx(0.6, abs=0.01)
    assert not mcl.converged()  # 40 % of the weight elsewhere
    assert mcl.converged(min_weight=0.5)
    cov = mcl.covariance()
    assert np.sqrt(cov[0, 0]) == pytest.approx(0.1, rel=0.15) and np.sqrt(cov[2, 2]) == pytest.approx(
        0.05, rel=0.15
    )
    assert mcl.n_eff == pytest.approx(1000.0)


def test_read_only_views_and_init_pose(rooms):
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=4000), np.random.default_rng(2))
    mcl.init_pose(np.array([3.0, 2.0, 3.0]), np.array([0.2, 0.1, 0.3]))
    p = mcl.particles
    assert p.shape == (4000, 3) and mcl.weights.shape == (4000,)
    with pytest.raises(ValueError):
        p[0, 0] = 1.0
    with pytest.raises(ValueError):
        mcl.weights[0] = 1.0
    np.testing.assert_allclose(p[:, :2].mean(0), [3.0, 2.0], atol=0.02)
    np.testing.assert_allclose(p[:, :2].std(0), [0.2, 0.1], rtol=0.05)
    assert np.all((p[:, 2] >= -np.pi) & (p[:, 2] < np.pi))
    assert mcl.weights.sum() == pytest.approx(1.0)


def test_uninitialised_update_localizes_globally_and_empty_scans_do_not_count(rooms):
    mcl = MonteCarloLocalizer(rooms, MCLConfig(particles=500), np.random.default_rng(3))
    empty = LaserScan(np.full(10, 8.0), np.linspace(-1, 1, 10), 0.05, 8.0)
    assert mcl.update(np.zeros(3), empty) is False
    assert np.all(rooms.is_free(mcl.particles[:, :2]))
    np.testing.assert_array_equal(mcl.weights, np.full(500, 1 / 500))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"particles": 0},
        {"alphas": (0.1, 0.1, 0.1)},
        {"alphas": (0.1, -0.1, 0.1, 0.1)},
        {"resample_ess_ratio": 1.5},
        {"recovery_alpha_slow": 0.2, "recovery_alpha_fast": 0.1},
        {"sigma_hit": 0.0},
        {"update_min_d": -1.0},
        {"cluster_radius": 0.0},
        {"sensor_model": "sonar"},
        {"temperature": 0.0},
        {"sensor_model": "likelihood_field_product", "floor": False},  # relative scores with recovery on
    ],
)
def test_config_validation(kwargs):
    with pytest.raises(ConfigError):
        MCLConfig(**kwargs)


def test_recovery_can_be_disabled():
    cfg = MCLConfig(recovery_alpha_slow=0.0, recovery_alpha_fast=0.0)
    assert not cfg.recovery
    assert MCLConfig().recovery


def test_sensor_model_by_name(rooms, drive):
    default = MonteCarloLocalizer(rooms, MCLConfig(), np.random.default_rng(0))
    assert isinstance(default.sensor_model, LikelihoodFieldModel)
    with pytest.raises(ConfigError, match="sensor_model.*known: beam, likelihood_field, likelihood_field_product"):
        MCLConfig(sensor_model="sonar")
    d = drive(rooms, TOUR, np.random.default_rng(2), start_theta=0.3)
    named = MCLConfig(particles=800, sensor_model="likelihood_field_product", temperature=20.0)
    by_name = MonteCarloLocalizer(rooms, named, np.random.default_rng(5))
    model = by_name.sensor_model
    # Recovery is on by default, so the named product model gets a floor (absolute scores).
    assert isinstance(model, ProductFieldModel) and model.config.floor and model.config.temperature == 20.0
    assert model.config.max_beams == named.max_beams and model.config.sigma_hit == named.sigma_hit
    cfg = ProductFieldConfig.from_mcl(named)
    by_hand = MonteCarloLocalizer(
        rooms, named, np.random.default_rng(5), sensor_model=lambda f: ProductFieldModel(f, cfg)
    )
    for mcl in (by_name, by_hand):
        mcl.init_pose(d.truth[0], [0.3, 0.3, 0.1])
    errs = _run(by_name, d)
    _run(by_hand, d)
    assert np.array_equal(by_name.particles, by_hand.particles)
    assert errs[-1][0] < 0.2 and errs[-1][1] < 0.1
    off = MCLConfig(sensor_model="likelihood_field_product", recovery_alpha_slow=0.0, recovery_alpha_fast=0.0)
    assert not ProductFieldConfig.from_mcl(off).floor
