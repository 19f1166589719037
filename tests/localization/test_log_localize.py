"""MCL over logs: synthetic odometry noise, scan-to-map fit, the product beam model, tracking and global runs."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative, wrap_angle
from toponav.core.types import LaserScan
from toponav.io.logs import ParseReport, RobotLog
from toponav.localization.log_localize import (
    LogLocalizeConfig,
    OdometryDrift,
    ScanFit,
    converged_from,
    convergence_index,
    default_mcl_config,
    drift_odometry,
    error_convergence_index,
    estimate_jumps,
    increment_noise_odometry,
    localize_log,
    running_median,
)
from toponav.localization.sensor_models import ProductFieldConfig, ProductFieldModel
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.log_mapping import map_from_log
from toponav.maps.raycast import Raycaster

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data is absent")
RES = 0.05
BEAMS = np.deg2rad(np.arange(-90.0, 90.5, 1.0))


def world() -> OccupancyGrid:
    """10 m x 6 m: outer walls, a half wall, a box and a pillar (no symmetry)."""
    occ = np.zeros((120, 200), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[60:62, :80] = True  # half wall at y = 3 m, x < 4 m
    occ[20:34, 120:140] = True  # box
    occ[85:91, 150:156] = True  # pillar
    occ[100:118, 30:32] = True  # stub
    return OccupancyGrid.from_masks(occ, RES)


def path() -> np.ndarray:
    """A loop through the world, a pose every 0.25 m or 0.2 rad."""
    wps = np.array([[1.0, 1.5], [8.5, 1.5], [8.5, 4.8], [5.0, 4.8], [1.0, 4.5], [1.0, 3.6], [4.5, 3.6], [5.0, 2.3]])
    poses = []
    th = 0.0
    for a, b in zip(wps[:-1], wps[1:]):
        head = float(np.arctan2(*(b - a)[::-1]))
        while abs(np.angle(np.exp(1j * (head - th)))) > 1e-9:
            th += float(np.clip(np.angle(np.exp(1j * (head - th))), -0.2, 0.2))
            poses.append([a[0], a[1], th])
        n = int(np.ceil(np.hypot(*(b - a)) / 0.25))
        for k in range(n + 1):
            poses.append([*(a + (b - a) * k / n), head])
    out = np.array(poses)
    out[:, 2] = wrap_angle(out[:, 2])
    return out


def make_log(reference: bool, odom_frame=(0.0, 0.0, 0.0), noise_rng=None) -> RobotLog:
    g = world()
    caster = Raycaster(g)
    P = path()
    rng = noise_rng or np.random.default_rng(7)
    scans = []
    for p in P:
        r = caster.cast_poses(p, BEAMS, 12.0)
        hit = r < 12.0
        r = np.where(hit, r + rng.normal(0.0, 0.01, r.shape), r)
        scans.append(LaserScan(r, BEAMS.copy(), 0.01, 12.0))
    odom = compose(np.asarray(odom_frame, dtype=float), P)
    return RobotLog(
        scans=tuple(scans),
        t=np.arange(len(P)) * 0.5,
        odom=odom,
        reference=P.copy() if reference else None,
        odom_t=np.zeros(0),
        odom_stream=np.zeros((0, 3)),
        params={},
        report=ParseReport("synthetic.log", "carmen", counts=Counter(FLASER=len(P))),
    )


@pytest.fixture(scope="module")
def corrected_log() -> RobotLog:
    return make_log(reference=True)


@pytest.fixture(scope="module")
def log_map(corrected_log) -> OccupancyGrid:
    """The map built from the log itself, as on real data."""
    return map_from_log(corrected_log)


# -- odometry noise --------------------------------------------------------------------


def test_increment_noise_odometry_is_relative_and_seeded():
    P = path()
    exact = increment_noise_odometry(P, 0.0, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(exact, P, atol=1e-9)
    a = increment_noise_odometry(P, 0.1, 0.1, np.random.default_rng(3))
    b = increment_noise_odometry(P, 0.1, 0.1, np.random.default_rng(3))
    c = increment_noise_odometry(P, 0.1, 0.1, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(a[0], P[0])
    # statistics: 1 m straight steps and 0.5 rad turns
    steps = np.zeros((4001, 3))
    steps[1:2001, 0] = np.arange(1, 2001)
    steps[2001:, 0] = 2000.0
    steps[2001:, 2] = np.angle(np.exp(1j * 0.5 * np.arange(1, 2001)))
    o = increment_noise_odometry(steps, 0.1, 0.05, np.random.default_rng(1))
    d = relative(o[:-1], o[1:])
    dist = np.hypot(d[:2000, 0], d[:2000, 1])
    assert np.std(dist) == pytest.approx(0.1, rel=0.1) and np.mean(dist) == pytest.approx(1.0, abs=0.01)
    np.testing.assert_allclose(d[:2000, 2], 0.0, atol=1e-12)  # straight steps: no heading noise
    rot = d[2000:, 2]
    assert np.std(rot / 0.5) == pytest.approx(0.05, rel=0.1)
    np.testing.assert_allclose(np.hypot(d[2000:, 0], d[2000:, 1]), 0.0, atol=1e-9)
    with pytest.raises(ConfigError):
        increment_noise_odometry(P, -0.1, 0.0, np.random.default_rng(0))


def _straight(length_m: float, step_m: float) -> np.ndarray:
    k = int(round(length_m / step_m))
    P = np.zeros((k + 1, 3))
    P[:, 0] = np.arange(k + 1) * step_m
    return P


def test_drift_odometry_errors_grow_with_distance_whatever_the_scan_rate():
    drift = OdometryDrift(along=0.1, lateral=0.05, heading=0.03, rotation=0.1, heading_bias=0.0)
    ends = {}
    for step in (1.0, 0.05):  # a scan per metre, a scan per 5 cm
        P = _straight(20.0, step)
        runs = np.array([drift_odometry(P, drift, np.random.default_rng(s))[-1] for s in range(400)])
        ends[step] = runs
    for step, runs in ends.items():
        # Driving straight turns the heading (a random walk of 0.03 rad per sqrt(m): 0.134 rad after 20 m).
        assert np.std(runs[:, 2]) == pytest.approx(0.03 * np.sqrt(20.0), rel=0.15), step
        # and leaves a sideways error (from the lateral walk and the heading walk integrated).
        assert np.std(runs[:, 1]) > 0.05 * np.sqrt(20.0)
        assert np.std(runs[:, 0] - 20.0) == pytest.approx(0.1 * np.sqrt(20.0), rel=0.2), step
    # the same spread whether sliced into 20 or 400 increments
    assert np.std(ends[1.0][:, 2]) == pytest.approx(np.std(ends[0.05][:, 2]), rel=0.2)
    # the increment model, in contrast, never turns a straight drive and averages out with denser scans
    inc = np.array([increment_noise_odometry(_straight(20.0, 0.05), 0.1, 0.1, np.random.default_rng(s))[-1]
                    for s in range(200)])  # fmt: skip
    np.testing.assert_allclose(inc[:, 1:], 0.0, atol=1e-9)
    assert np.std(inc[:, 0] - 20.0) < 0.1 * np.sqrt(20.0) / 3


def test_drift_odometry_bias_seed_and_validation():
    P = _straight(10.0, 0.1)
    biased = drift_odometry(P, OdometryDrift(0.0, 0.0, 0.0, 0.0, heading_bias=0.02), np.random.default_rng(0))
    assert biased[-1, 2] == pytest.approx(0.2, abs=1e-9)  # 0.02 rad per metre over 10 m
    assert biased[-1, 1] > 0.9  # the arc it drives bends left
    exact = drift_odometry(P, OdometryDrift(0.0, 0.0, 0.0, 0.0, 0.0), np.random.default_rng(0))
    np.testing.assert_allclose(exact, P, atol=1e-9)
    a = drift_odometry(P, OdometryDrift(), np.random.default_rng(3))
    np.testing.assert_array_equal(a, drift_odometry(P, OdometryDrift(), np.random.default_rng(3)))
    with pytest.raises(ConfigError, match="lateral"):
        OdometryDrift(lateral=-1.0)
    with pytest.raises(ConfigError, match="odom_model"):
        LogLocalizeConfig(odom_model="wheel")


def test_localize_with_drift_odometry(corrected_log, log_map):
    cfg = LogLocalizeConfig(particles=300, odom_model="drift")
    s = localize_log(corrected_log, log_map, cfg, seed=0).summary
    assert s["odometry"] == "synthetic (reference + drift per metre)" and s["odom_drift"] == OdometryDrift().as_list()
    assert s["median_error_m"] < 0.1 and not s["diverged"] and not s["failed"]


def test_diverged_is_strict_after_the_first_scan_within_bound(corrected_log, log_map):
    # A wrong start 3 m off that never comes within 1 m: diverged (never within) and failed.
    cfg = LogLocalizeConfig(particles=200, init_pose=tuple(corrected_log.reference[0] + [3.0, 0.0, 0.0]),
                            init_std=(0.01, 0.01, 0.01), max_scans=20)  # fmt: skip
    s = localize_log(corrected_log, log_map, cfg, seed=0).summary
    assert s["first_within_diverge_scan"] is None or s["max_error_m"] > 1.0
    assert s["diverged"] and s["failed"]


# -- scan-to-map fit and the beam model -------------------------------------------------


def test_scan_fit(corrected_log):
    g = world()
    fit = ScanFit(g, 2.0)
    i = 40
    pose, scan = corrected_log.reference[i], corrected_log.scans[i]
    assert fit(pose, scan) > 0.98
    assert fit(pose + [0.5, 0.0, 0.0], scan) < 0.7
    assert fit(pose + [0.0, 0.0, 0.2], scan) < fit(pose, scan)
    off = pose + [0.15, 0.0, 0.03]
    assert fit.best_nearby(off, scan) >= fit(off, scan)
    assert fit.best_nearby(off, scan) > 0.95
    nothing = LaserScan(np.full(5, 12.0), np.zeros(5), 0.01, 12.0)
    assert np.isnan(fit(pose, nothing)) and np.isnan(fit.best_nearby(pose, nothing))
    # a one-cell tolerance is stricter than two
    assert ScanFit(g, 1.0)(off, scan) <= fit(off, scan)


def test_product_model_prefers_the_true_pose(corrected_log):
    g = world()
    field = LikelihoodField(g, 2.0)
    model = ProductFieldModel(field, ProductFieldConfig(max_beams=90))
    i = 25
    true = corrected_log.reference[i]
    rng = np.random.default_rng(0)
    cand = np.vstack([true, true + rng.normal(0.0, [0.1, 0.1, 0.05], (200, 3))])
    s = model.score(cand, corrected_log.scans[i])
    assert s.max() == pytest.approx(1.0) and np.all(s > 0.0)
    ll = model.log_likelihood(cand, corrected_log.scans[i])
    # the distance field is cell-quantised: near poses may tie, far ones never beat the truth
    assert ll[0] >= np.percentile(ll[1:], 95)
    far = np.hypot(*(cand[1:, :2] - true[:2]).T) > 0.15
    assert far.sum() > 20 and np.all(ll[1:][far] < ll[0])
    assert model.endpoints(corrected_log.scans[i]).shape[0] <= 90
    with pytest.raises(ConfigError):
        ProductFieldModel(LikelihoodField(g, 1.0), ProductFieldConfig(max_dist=2.0))
    # A map whose origin has a yaw: the same world turned, the same scores for the turned poses
    # (up to end points that land on the other side of a cell edge in the last bit).
    origin = np.array([0.3, -0.2, 0.1])
    rotated = OccupancyGrid(g.data, GridGeometry(RES, tuple(origin), g.shape))
    turned = ProductFieldModel(LikelihoodField(rotated, 2.0), ProductFieldConfig(max_beams=90))
    ll_turned = turned.log_likelihood(compose(origin, cand), corrected_log.scans[i])
    assert np.mean(np.abs(ll_turned - ll) < 1e-6) > 0.9
    assert np.argmax(ll_turned) == np.argmax(ll)


def test_running_median_and_convergence_index():
    x = np.array([0.1, 0.9, 0.9, 0.2, 0.9, 0.9, 0.9, np.nan, 0.9])
    np.testing.assert_allclose(running_median(x, 1)[:7], x[:7])
    m = running_median(x, 3)
    assert m[3] == pytest.approx(0.9) and m[0] == pytest.approx(0.1)
    assert convergence_index(x, 0.8, 1) == 4
    assert convergence_index(x, 0.8, 3) == 2  # the lone 0.2 is smoothed away
    assert convergence_index(np.array([0.9, 0.9, 0.5]), 0.8, 1) is None
    assert convergence_index(np.array([np.nan, 0.9]), 0.8, 1) == 1
    assert convergence_index(np.array([np.nan, np.nan]), 0.8, 1) is None


def test_estimate_jumps_follow_the_odometry_frame():
    # A robot driving a curve; the estimate is the odometry moved by a fixed transform (a filter that
    # has found the robot: no jumps), plus small corrections, plus one 6 m jump along its heading.
    n = 40
    odom = np.zeros((n, 3))
    for i in range(1, n):
        odom[i] = compose(odom[i - 1], np.array([0.1, 0.0, 0.05]))
    T = np.array([3.0, -2.0, 1.2])
    est = compose(T, odom) + np.array([0.02, -0.01, 0.005]) * np.sin(np.arange(n))[:, None]
    assert estimate_jumps(est, odom).size == 0
    est[25:] = compose(est[25:], np.array([6.0, 0.0, 0.0]))
    np.testing.assert_array_equal(estimate_jumps(est, odom), [24])
    turned = est.copy()
    turned[10:] = compose(turned[10:], np.array([0.0, 0.0, 0.4]))
    assert 9 in estimate_jumps(turned, odom, jump_m=0.5, jump_rad=0.3)
    assert estimate_jumps(est[:1], odom[:1]).size == 0


def test_converged_from_counts_after_the_last_jump_and_needs_a_genuine_fit():
    fit = np.array([0.9, 0.9, 0.9, 0.9, 0.9, 0.9])
    assert converged_from(fit, 0.8, 1, np.array([], dtype=np.int64)) == 0
    assert converged_from(fit, 0.8, 1, np.array([1, 3])) == 4
    assert converged_from(fit, 0.8, 1, np.array([5])) is None  # jumped at the very end
    # Excused scans (an attainable-adjusted fit) alone do not make convergence: it starts at the first
    # scan whose own fit reaches the threshold.
    adjusted = np.full(6, 0.8)
    genuine = np.array([0.3, 0.4, 0.3, 0.85, 0.5, 0.9])
    assert converged_from(adjusted, 0.8, 1, np.array([], dtype=np.int64), genuine=genuine) == 3
    assert converged_from(adjusted, 0.8, 1, np.array([], dtype=np.int64), genuine=np.full(6, 0.5)) is None


# -- runs ------------------------------------------------------------------------------


def test_tracking_a_corrected_log(corrected_log, log_map):
    g = log_map
    cfg = LogLocalizeConfig(particles=300, odom_noise=(0.1, 0.1))
    res = localize_log(corrected_log, g, cfg, seed=0)
    s = res.summary
    assert s["scans"] == len(corrected_log) and s["updates"] == len(corrected_log)
    assert s["median_error_m"] < 0.03 and s["p95_error_m"] < 0.08 and not s["diverged"]
    assert s["median_error_rad"] < 0.02
    assert s["beam_model"] == "product" and s["temperature"] == 10.0
    assert s["fit_median"] > 0.95
    # the odometry it ran on drifts away from the reference: the filter did the work
    drift = np.hypot(*(res.odometry[:, :2] - corrected_log.reference[:, :2]).T)
    assert drift.max() > 5 * s["p95_error_m"]
    again = localize_log(corrected_log, g, cfg, seed=0)
    np.testing.assert_array_equal(again.estimate, res.estimate)
    other = localize_log(corrected_log, g, cfg, seed=1)
    assert not np.array_equal(other.estimate, res.estimate)
    doc = res.to_dict()
    json.dumps(doc, allow_nan=False)
    assert len(doc["scans"]) == len(corrected_log) and "error_m" in doc["scans"][0]


def test_tracking_with_the_amcl_model_and_an_excerpt(corrected_log, log_map):
    cfg = LogLocalizeConfig(particles=300, beam_model="amcl", max_scans=60)
    res = localize_log(corrected_log, log_map, cfg, seed=0)
    assert res.summary["scans"] == 60 and res.summary["temperature"] is None
    assert not res.summary["diverged"] and res.summary["median_error_m"] < 0.15


def test_global_localization_on_a_raw_log(log_map):
    raw = make_log(reference=False, odom_frame=(50.0, -20.0, 1.0))
    cfg = LogLocalizeConfig(particles=4000, global_init=True)
    res = localize_log(raw, log_map, cfg, seed=2)
    s = res.summary
    assert s["median_error_m"] is None and s["global"] and s["beam_model"] == "amcl"
    assert s["fit_converged"] and not s["diverged"]
    assert s["convergence_time_s"] is not None and s["convergence_time_s"] < 0.25 * raw.duration
    k = s["convergence_scan"]
    truth = path()
    err = np.hypot(*(res.estimate[k:, :2] - truth[k:, :2]).T)
    assert np.median(err) < 0.05
    assert s["fit_converged_attainable"] and s["convergence_scan_attainable"] <= k


def test_global_start_scored_against_a_reference_counts_errors_from_when_it_found_the_robot(log_map):
    from dataclasses import replace

    raw = make_log(reference=True, odom_frame=(50.0, -20.0, 1.0))
    res = localize_log(replace(raw, raw_odometry=True), log_map, LogLocalizeConfig(particles=4000, global_init=True),
                       seed=2)  # fmt: skip
    s = res.summary
    assert s["odometry"] == "log" and s["converged_error"] and not s["diverged"]
    k = s["errors_from_scan"]
    assert 0 < k < len(raw) // 4 and s["convergence_time_error_s"] == pytest.approx(raw.t[k] - raw.t[0])
    assert np.all(res.error_m[k:] <= 1.0) and res.error_m[k - 1] > 1.0
    assert s["median_error_m"] == pytest.approx(float(np.median(res.error_m[k:])))


def test_error_convergence_index():
    nan = np.nan
    assert error_convergence_index(np.array([5.0, nan, 0.2, 3.0, nan, 0.1, 0.3]), 1.0) == 5
    assert error_convergence_index(np.array([nan, 0.5, nan, 0.2]), 1.0) == 1
    assert error_convergence_index(np.array([0.5, 2.0]), 1.0) is None
    assert error_convergence_index(np.array([2.0, nan, nan]), 1.0) is None
    assert error_convergence_index(np.full(3, nan), 1.0) is None


def test_raw_odometry_scored_against_a_partial_reference(log_map):
    raw = make_log(reference=True, odom_frame=(30.0, 10.0, -2.0))
    ref = raw.reference.copy()
    ref[:5] = np.nan  # no reference for the first scans, then every other scan
    ref[5::2] = np.nan
    from dataclasses import replace

    res = localize_log(replace(raw, reference=ref), log_map, LogLocalizeConfig(particles=300), seed=0)
    s = res.summary
    assert s["odometry"] == "log" and s["odom_noise"] == [0.0, 0.0]
    assert s["scans"] == len(raw) - 6  # starts at the first scan with a reference pose
    assert s["reference_scans"] == int(np.all(np.isfinite(ref), axis=1).sum())
    assert s["median_error_m"] < 0.03 and not s["diverged"]
    recs = res.records()
    assert "error_m" in recs[0] and "error_m" not in recs[1]


def test_configuration_errors(corrected_log):
    raw = make_log(reference=False)
    with pytest.raises(ConfigError, match="initial pose"):
        localize_log(raw, world(), LogLocalizeConfig(particles=10))
    res = localize_log(raw.head(5), world(), LogLocalizeConfig(particles=50, init_pose=tuple(path()[0])))
    assert res.summary["scans"] == 5
    with pytest.raises(ConfigError):
        LogLocalizeConfig(odom_noise=(0.1,))
    with pytest.raises(ConfigError):
        LogLocalizeConfig(beam_model="beam")
    with_recovery = default_mcl_config(10, global_init=True, beam_model="amcl")
    with pytest.raises(ConfigError, match="recovery"):
        LogLocalizeConfig(mcl=with_recovery, floor=False)  # relative product scores cannot feed recovery
    LogLocalizeConfig(mcl=with_recovery)  # the floor comes on with recovery
    LogLocalizeConfig(mcl=with_recovery, beam_model="amcl")
    with pytest.raises(ConfigError):
        LogLocalizeConfig(temperature=0.0)
    assert default_mcl_config(10, None, True).recovery and not default_mcl_config(10, None, False).recovery
    assert default_mcl_config(10, None).update_min_d == 0.25  # raw logs: weigh after motion only
    assert default_mcl_config(10, (0.1, 0.1)).update_min_d == 0.0
    assert default_mcl_config(10, (0.2, 0.1)).alphas == pytest.approx((0.01, 0.0005, 0.04, 0.0005))


def test_product_model_floor_scores_are_absolute(corrected_log):
    field = LikelihoodField(world(), 2.0)
    plain = ProductFieldModel(field, ProductFieldConfig(max_beams=60, temperature=10.0))
    floored = ProductFieldModel(field, ProductFieldConfig(max_beams=60, temperature=10.0, floor=True))
    scan = corrected_log.scans[10]
    cand = np.vstack([corrected_log.reference[10], corrected_log.reference[10] + [2.0, 1.0, 1.0]])
    m = plain.endpoints(scan).shape[0]
    f = floored.score(cand, scan)
    assert 1.0 < f[0] <= 1.0 + m and f[1] == pytest.approx(1.0, abs=1e-6)
    ll = plain.log_likelihood(cand, scan)
    assert f[0] == pytest.approx(1.0 + m * np.exp(ll[0] / 10.0))
    np.testing.assert_allclose(plain.score(cand, scan), np.exp((ll - ll.max()) / 10.0))


# -- the real logs ----------------------------------------------------------------------


@needs_data
@pytest.mark.realdata
def test_tracking_on_an_intel_excerpt():
    from toponav.io.logs import read_log
    from toponav.maps.log_mapping import map_from_log

    log = read_log(SHARED_DATA / "radish-carmen-corrected" / "intel-corrected.log.gz", max_scans=150)
    grid = map_from_log(log)
    res = localize_log(log, grid, LogLocalizeConfig(particles=300, odom_noise=(0.1, 0.1)), seed=0)
    s = res.summary
    assert s["median_error_m"] < 0.05 and s["p95_error_m"] < 0.15 and not s["diverged"]


@needs_data
@pytest.mark.realdata
def test_tracking_raw_wean_odometry_on_the_wean_map():
    """Raw odometry, the 25 cm laser offset and the map layout together: the scans keep fitting.

    The end-pose check is a regression test (the filter against its own earlier output)."""
    from toponav.io.cmu import read_wean_map
    from toponav.io.logs import read_log

    wean = SHARED_DATA / "cmu-wean-hall"
    log = read_log(wean / "log" / "robotdata3.log.gz", max_scans=150)
    grid = read_wean_map(wean / "map" / "wean.dat.gz")
    # the start pose that global runs over the whole log agree on
    cfg = LogLocalizeConfig(particles=500, init_pose=(39.9, 41.5, -1.7), init_std=(0.1, 0.1, 0.05))
    res = localize_log(log, grid, cfg, seed=0)
    s = res.summary
    assert s["fit_median"] > 0.95 and s["fit_converged"] and s["convergence_time_s"] < 2.0
    # Regression check, not ground truth: the Wean logs have no reference poses, and (43.1, 39.8) is
    # where this filter itself ended on these 150 scans when the test was written.
    assert np.hypot(*(res.estimate[-1, :2] - [43.1, 39.8])) < 0.5
    # a start 0.5 rad off fits worse
    off = localize_log(
        log, grid, LogLocalizeConfig(particles=500, init_pose=(39.9, 41.5, -1.2), init_std=(0.01, 0.01, 0.01)), seed=0
    )
    assert off.summary["fit_p05"] < s["fit_p05"]


def test_product_model_does_not_weigh_a_scan_the_map_cannot_explain(corrected_log):
    field = LikelihoodField(world(), 2.0)
    model = ProductFieldModel(field, ProductFieldConfig(max_beams=60, min_explained=0.3, doubt_factor=1e6))
    ring = LaserScan(np.full(BEAMS.size, 0.6), BEAMS.copy(), 0.01, 12.0)  # a wall 0.6 m all round: not in the map
    cand = np.array([[6.0, 2.5, 0.0], [6.2, 2.4, 1.0], [3.0, 4.5, 2.0]])
    np.testing.assert_allclose(model.score(cand, ring), 1.0, rtol=1e-3)  # weighed with a huge temperature
    assert model.n_gated == 1
    s = model.score(np.vstack([corrected_log.reference[10], cand]), corrected_log.scans[10])
    assert model.n_gated == 1 and s[0] == 1.0 and np.all(s[1:] < 1e-3)
    always = ProductFieldModel(field, ProductFieldConfig(max_beams=60))  # min_explained 0: every scan in full
    near_wall = np.vstack([cand, [[0.7, 0.7, 0.0]]])  # the ring touches two walls there
    full = always.score(near_wall, ring)
    assert always.n_gated == 0 and full.argmax() == 3 and full[:3].max() < 0.5
