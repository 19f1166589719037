"""Lost and found: the re-seed policy, the kidnap of the belief on a synthetic log, and the scoring."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import LaserScan
from toponav.io.logs import ParseReport, RobotLog
from toponav.localization.log_relocalize import (
    RelocalizeRun,
    RelocalizeRunConfig,
    confidently_wrong,
    found_index,
    indices_at,
    log_clock,
    longest_stretch_s,
    noticed_within,
    relocalize_run,
    score_run,
    start_indices,
    summarize_runs,
)
from toponav.localization.relocalize import RelocalizeConfig
from toponav.maps.grid import OccupancyGrid
from toponav.maps.log_mapping import map_from_log
from toponav.maps.raycast import Raycaster

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
needs_data = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason="../shared/data is absent")
BEAMS = np.deg2rad(np.arange(-90.0, 90.5, 1.0))


def _world() -> OccupancyGrid:
    """10 m x 6 m: outer walls, a half wall, a box, a pillar and a stub (no symmetry)."""
    occ = np.zeros((120, 200), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[60:62, :80] = True
    occ[20:34, 120:140] = True
    occ[85:91, 150:156] = True
    occ[100:118, 30:32] = True
    return OccupancyGrid.from_masks(occ, 0.05)


def _path() -> np.ndarray:
    wps = np.array([[1.0, 1.5], [8.5, 1.5], [8.5, 4.8], [5.0, 4.8], [1.0, 4.5], [1.0, 3.6], [4.5, 3.6], [5.0, 2.3]])
    poses, th = [], 0.0
    for a, b in zip(wps[:-1], wps[1:]):
        head = float(np.arctan2(*(b - a)[::-1]))
        while abs(np.angle(np.exp(1j * (head - th)))) > 1e-9:
            th += float(np.clip(np.angle(np.exp(1j * (head - th))), -0.2, 0.2))
            poses.append([a[0], a[1], th])
        n = int(np.ceil(np.hypot(*(b - a)) / 0.25))
        poses += [[*(a + (b - a) * k / n), head] for k in range(n + 1)]
    out = np.array(poses)
    out[:, 2] = wrap_angle(out[:, 2])
    return out


@pytest.fixture(scope="module")
def corrected_log() -> RobotLog:
    caster = Raycaster(_world())
    P = _path()
    rng = np.random.default_rng(7)
    scans = []
    for p in P:
        r = caster.cast_poses(p, BEAMS, 12.0)
        r = np.where(r < 12.0, r + rng.normal(0.0, 0.01, r.shape), r)
        scans.append(LaserScan(r, BEAMS.copy(), 0.01, 12.0))
    return RobotLog(scans=tuple(scans), t=np.arange(len(P)) * 0.5, odom=P.copy(), reference=P.copy(),
                    odom_t=np.zeros(0), odom_stream=np.zeros((0, 3)), params={},
                    report=ParseReport("synthetic-corrected.log", "carmen", counts=Counter(FLASER=len(P))))  # fmt: skip


@pytest.fixture(scope="module")
def log_map(corrected_log) -> OccupancyGrid:
    return map_from_log(corrected_log)


SMALL = RelocalizeConfig(global_particles=4000, reseed_particles=2000, tracking_particles=500, doubt_updates=3,
                         reseed_timeout_s=10.0)  # fmt: skip


@pytest.mark.parametrize("global_match", [True, False])
def test_a_kidnap_is_noticed_and_recovered(corrected_log, log_map, global_match):
    policy = replace(SMALL, global_match=global_match)
    cfg = RelocalizeRunConfig(duration_s=36.0, kidnap=True, kidnap_after_s=12.0, relocalize=policy)
    run = relocalize_run(corrected_log, log_map, 60, cfg, seed=0)
    s = run.summary
    assert s["tracking_before_kidnap"] and s["kidnap_jump_m"] >= 3.0
    k = run.kidnap_scan
    assert run.t[k] == pytest.approx(12.0) and run.error_m[k] > 2.0 and run.error_m[k - 1] < 1.0
    # the filter alone finds the robot again more slowly: its local re-seed first settles nearby
    assert s["kidnap_noticed"] and s["kidnap_recovered"] and s["time_to_recover_s"] < (10.0 if global_match else 20.0)
    kinds = [e for _, e in run.events]
    if global_match:
        # found by a unique match; after the kidnap the keyframes no longer fit the estimate
        after = kinds[kinds.index("kidnap") :]
        assert kinds.index("matched") < kinds.index("kidnap")
        assert {"doubt", "lost"} & set(after) and after[-1] == "matched"
        assert s["confidently_wrong_scans"] <= 1
    else:
        assert kinds.index("localized") < kinds.index("kidnap") < kinds.index("lost") < kinds.index("reseed_local")
        assert kinds[-1] == "localized"
    assert s["final_error_m"] < 0.3 and s["final_state"] == "tracking"
    again = relocalize_run(corrected_log, log_map, 60, cfg, seed=0)
    np.testing.assert_array_equal(again.estimate, run.estimate)
    assert again.events == run.events
    pooled = summarize_runs([run], cfg)
    assert pooled["kidnap_recovered_rate"] == 1.0 and pooled["kidnap_noticed_rate"] == 1.0
    assert len(run.records()) == run.t.size and run.records()[k]["scan"] == 60 + k


def test_found_index_and_friends_on_hand_made_series():
    nan = np.nan
    err = np.array([5.0, 3.0, 0.4, 0.2, nan, 0.1, 2.0, 0.3, 0.2])
    assert found_index(err, 0.5) == 7
    assert found_index(err, 0.5, 0, 6) == 2  # up to a kidnap at scan 6
    assert found_index(err, 0.5, 6) == 7
    assert found_index(np.array([0.1, 0.9]), 0.5) is None
    assert found_index(np.full(3, nan), 0.5) is None
    st = np.array([1, 0, 0, 0, 0, 0, 0, 2, 0])
    cw = confidently_wrong(err, st, 1.0)
    np.testing.assert_array_equal(cw, [False, True, False, False, False, False, True, False, False])
    t = np.array([0.0, 1.0, 2.0, 3.0, 5.0, 6.0, 9.0, 10.0, 12.0])
    assert longest_stretch_s(np.array([1, 1, 0, 1, 1, 1, 0, 0, 1], bool), t) == pytest.approx(3.0)
    assert longest_stretch_s(np.zeros(4, bool), t[:4]) == 0.0
    assert longest_stretch_s(np.array([0, 0, 0, 0, 0, 0, 0, 1, 1], bool), t) == pytest.approx(2.0)
    assert noticed_within(st, t, 6, 5.0)  # lost at t = 10 within 5 s of t = 9
    assert not noticed_within(st, t, 1, 3.0)


def _run(err, st, t, kidnap=None, start=0) -> RelocalizeRun:
    n = len(t)
    ref = np.zeros((n, 3))
    return RelocalizeRun(start_scan=start, t=np.asarray(t, float), estimate=ref.copy(), reference=ref,
                         error_m=np.asarray(err, float), state=np.asarray(st, np.int8), localized=np.zeros(n, bool),
                         updated=np.ones(n, bool), particles=np.full(n, 100), kidnap_scan=kidnap,
                         kidnap_target=None if kidnap is None else np.array([4.0, 0.0, 0.0]))  # fmt: skip


def test_summary_fields_on_hand_made_runs():
    cfg = RelocalizeRunConfig(kidnap=True, wrong_sit_s=10.0)
    t = np.arange(0.0, 60.0, 2.0)  # 30 scans
    # found at 6 s, kidnapped at 30 s (scan 15), noticed at 32 s, recovered at 40 s
    e1 = np.r_[[9.0, 9.0, 9.0], np.full(12, 0.1), [5.0, 5.0, 5.0, 5.0, 5.0], np.full(10, 0.1)]
    s1 = np.r_[[1, 1, 1], np.zeros(12), [0, 2, 2, 1, 1], np.zeros(10)].astype(int)
    # never found, confidently wrong for 16 s (a wrong convergence); kidnap not noticed within 5 s
    e2 = np.full(30, 3.0)
    s2 = np.r_[np.ones(5), np.zeros(9), np.ones(16)].astype(int)
    s2[15:19] = 0
    r1, r2 = _run(e1, s1, t, kidnap=15), _run(e2, s2, t, kidnap=15)
    for r in (r1, r2):
        r.summary = score_run(r, cfg)
    a, b = r1.summary, r2.summary
    assert a["found"] and a["time_to_found_s"] == 6.0 and a["error_after_found_median_m"] == pytest.approx(0.1)
    assert a["kidnap_noticed"] and a["kidnap_recovered"] and a["time_to_recover_s"] == pytest.approx(10.0)
    assert a["confidently_wrong_scans"] == 1 and not a["wrong_convergence"] and a["tracking_before_kidnap"]
    assert a["kidnap_jump_m"] == pytest.approx(4.0)
    assert not b["found"] and b["time_to_found_s"] is None and not b["kidnap_recovered"]
    assert b["confidently_wrong_scans"] == 13 and b["longest_confidently_wrong_s"] == pytest.approx(16.0)
    assert b["wrong_convergence"] and not b["ends_confidently_wrong"] and not b["kidnap_noticed"]
    p = summarize_runs([r1, r2], cfg)
    assert p["runs"] == 2 and p["found_rate"] == 0.5 and p["found_in_time_rate"] == 0.5
    assert p["median_time_to_found_s"] == 6.0 and p["wrong_convergences"] == 1
    assert p["confidently_wrong_share"] == pytest.approx(14 / 60)
    assert p["kidnap_recovered_rate"] == 0.5 and p["kidnap_recovered_in_time_rate"] == 0.5
    assert p["median_time_to_recover_s"] == pytest.approx(10.0) and p["kidnap_noticed_rate"] == 0.5
    late = RelocalizeRunConfig(kidnap=True, deadline_s=5.0)
    assert summarize_runs([r1, r2], late)["found_in_time_rate"] == 0.0


def test_clock_and_start_times(corrected_log):
    clock, kind = log_clock(corrected_log)
    assert kind == "log" and clock[0] == 0.0 and clock[-1] == pytest.approx(corrected_log.t[-1])
    from dataclasses import replace

    flat = replace(corrected_log, t=np.full(len(corrected_log), 1.13486e9))
    c2, kind2 = log_clock(flat, 0.5)
    assert kind2.startswith("path length") and np.all(np.diff(c2) >= 0) and c2[-1] > 0
    idx = start_indices(clock, 4, 0, 10.0)
    assert len(idx) == 4 and np.all(np.diff(idx) > 0) and clock[idx[-1]] <= clock[-1] - 10.0 + 1.0
    np.testing.assert_array_equal(idx, start_indices(clock, 4, 0, 10.0))
    assert not np.array_equal(idx, start_indices(clock, 4, 1, 10.0))
    np.testing.assert_array_equal(indices_at(clock, [0.0, 1.2]), [0, 3])
    with pytest.raises(ConfigError, match="outside the log"):
        indices_at(clock, [clock[-1] + 1.0])
    with pytest.raises(ConfigError):
        start_indices(clock, 0, 0, 10.0)
    with pytest.raises(ConfigError):
        RelocalizeRunConfig(kidnap=True, kidnap_after_s=200.0, duration_s=100.0)
    with pytest.raises(ConfigError):
        RelocalizeConfig(doubt_updates=-1)


@needs_data
def test_global_start_on_an_aces_excerpt(tmp_path):
    from toponav.io.logs import read_log

    log = read_log(SHARED_DATA / "radish-carmen-corrected" / "aces-corrected.log.gz", max_scans=60)
    grid = map_from_log(log)
    small = RelocalizeConfig(global_particles=3000, reseed_particles=2000, tracking_particles=500, doubt_updates=3)
    run = relocalize_run(log, grid, 0, RelocalizeRunConfig(duration_s=60.0, relocalize=small), seed=0)
    assert run.t.size > 5 and np.all(np.isfinite(run.error_m)) and set(np.unique(run.state)) <= {0, 1, 2}


def test_relocalizer_api_reseed_state_and_a_global_start_found_by_matching(corrected_log, log_map):
    from toponav.localization.log_localize import default_mcl_config
    from toponav.localization.mcl import MonteCarloLocalizer
    from toponav.localization.relocalize import Relocalizer

    mcl = MonteCarloLocalizer(log_map, default_mcl_config(500, (0.0, 0.0), True, "amcl", 0.05),
                              np.random.default_rng(0))  # fmt: skip
    reloc = Relocalizer(mcl, SMALL)
    ref = corrected_log.reference
    reloc.start_global(0.0)
    assert not reloc.localized and reloc.state.value != "tracking"
    for i in range(12):
        reloc.update(0.5 * i, ref[i], corrected_log.scans[i])
    kinds = [e.kind for e in reloc.events]
    assert kinds[0] == "global_start" and "matched" in kinds and reloc.localized
    assert reloc.n_matches >= 2 and reloc.last_match is not None and reloc.last_match.unique
    assert np.hypot(*(reloc.estimate()[:2] - ref[11, :2])) < 0.3
    reloc.reseed(6.0)
    assert reloc.events[-1].kind == "reseed_local" and not reloc.localized
    assert reloc.state.value != "tracking"  # never sure while not localized
    with pytest.raises(ConfigError, match="match_confirmations"):
        RelocalizeConfig(match_confirmations=0)
