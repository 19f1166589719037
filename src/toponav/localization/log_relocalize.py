"""Lost and found on real logs: global starts at many times, and kidnaps, scored against the reference.

One **run** (:func:`relocalize_run`) starts the filter with no pose at one
scan of a corrected log and runs it, under the re-localization policy of
:class:`~toponav.localization.relocalize.Relocalizer`, for ``duration_s`` of
log time on odometry made from the reference with relative noise (as
:func:`~toponav.localization.log_localize.localize_log` does). With a
**kidnap**, ``kidnap_after_s`` into the run the filter's belief is carried
away: every particle is moved by one rigid transform that takes the
estimate to a random free place at least ``kidnap_min_m`` from both the
estimate and the robot, with a random heading; the robot keeps driving and
the filter must notice (its state leaves ``tracking``) and find the robot
again. Nothing else of the filter changes (its confidence memory and
recovery averages stay), as for a real kidnap of the belief.

What a run is scored on (``summary`` of :class:`RelocalizeRun`, times on
the run's clock, see :func:`log_clock`):

- **found**: the first scored scan after the start from which every later
  error (up to the kidnap, or the end) is below ``found_m``;
  ``time_to_found_s`` from the run's first scan;
- **recovered** (kidnap): the same from the kidnap to the end,
  ``time_to_recover_s``;
- **noticed** (kidnap): the state is not ``tracking`` at some scan within
  ``notice_s`` after the kidnap;
- **confidently wrong** scans: error above ``wrong_m`` while the state
  says ``tracking``; a **wrong convergence** is a run that ends so, or sits so
  for ``wrong_sit_s`` in a row.

:func:`summarize_runs` pools runs into the rates of the "lost and found"
goals. Each run is deterministic from ``(seed, start scan)``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, inverse
from toponav.localization.confidence import ConfidenceConfig, LocalizerState
from toponav.localization.global_match import GlobalMatcher
from toponav.localization.log_localize import GLOBAL_TEMPERATURE, default_mcl_config, increment_noise_odometry
from toponav.localization.mcl import MonteCarloLocalizer
from toponav.localization.relocalize import RelocalizeConfig, Relocalizer, RelocEvent
from toponav.maps.grid import OccupancyGrid

STATE_CODES = {LocalizerState.TRACKING: 0, LocalizerState.UNCERTAIN: 1, LocalizerState.LOST: 2}
STATE_NAMES = ("tracking", "uncertain", "lost")
#: Confidence on the corrected logs (one scan per 0.1-1 m): a short memory, so that a kidnap is
#: seen within two updates (intel, aces and csail scan every ~3 s), and a fit bar above what
#: a locally settled wrong pose reaches on intel's clutter (0.65-0.8 with 0.2 m tolerance).
LOG_CONFIDENCE = ConfidenceConfig(window=3, fit_tracking=0.8, fit_lost=0.5)
#: The navigator's policy (global matching; a belief carried off is caught by the keyframe doubt
#: test, so that updates without ``tracking`` need not count as lost: on freiburg-079, ten scans
#: a second, three of them in clutter are no loss).
LOG_RELOCALIZE = RelocalizeConfig()


@dataclass(frozen=True)
class RelocalizeRunConfig:
    """Parameters of :func:`relocalize_run`.

    Parameters
    ----------
    odom_noise
        ``(trans, rot)`` relative odometry noise added to the reference increments.
    duration_s
        Log time [s] each run lasts (shorter when the log ends first).
    kidnap
        Carry the belief away once, ``kidnap_after_s`` [s] into the run, to a free place at least
        ``kidnap_min_m`` [m] from the estimate and the robot, ``kidnap_clearance_m`` [m] from any
        occupied cell.
    found_m
        Found: every later error below this [m].
    wrong_m, wrong_sit_s
        Confidently wrong: error above ``wrong_m`` [m] with state ``tracking``; a wrong
        convergence ends so, or stays so for ``wrong_sit_s`` [s].
    notice_s
        A kidnap is noticed when the state leaves ``tracking`` within this [s].
    deadline_s
        The goals' bar [s] for found and recovered (``*_in_time`` figures).
    beam_model
        ``"product"`` (the tempered product, ``temperature``; with a floor when ``recovery``)
        or ``"amcl"`` (the filter's likelihood field, as for global starts in
        :func:`~toponav.localization.log_localize.localize_log`; on intel its dominant cluster
        held 3 % of the weight 30 s after a start that had found the robot, so the policy never
        saw it converge).
    temperature
        Of the product model.
    recovery
        Augmented-MCL recovery (random particles when the fit drops); without it only the
        re-seeds of the policy bring particles to new places.
    max_beams
        Beams per scan (None: the model's default, 90 amcl / 180 product).
    confidence
        The filter's confidence thresholds (:data:`LOG_CONFIDENCE`).
    relocalize
        The lost -> re-seed -> found policy (:data:`LOG_RELOCALIZE`).
    nominal_speed
        For a log whose time stamps do not increase (csail), the run's clock is the reference
        path length over this speed [m/s] (see :func:`log_clock`).
    """

    odom_noise: tuple[float, float] = (0.1, 0.1)
    duration_s: float = 120.0
    kidnap: bool = False
    kidnap_after_s: float = 60.0
    kidnap_min_m: float = 3.0
    kidnap_clearance_m: float = 0.3
    found_m: float = 0.5
    wrong_m: float = 1.0
    wrong_sit_s: float = 10.0
    notice_s: float = 5.0
    deadline_s: float = 30.0
    beam_model: str = "product"
    temperature: float = GLOBAL_TEMPERATURE
    max_beams: int | None = None
    recovery: bool = False
    confidence: ConfidenceConfig = LOG_CONFIDENCE
    relocalize: RelocalizeConfig = LOG_RELOCALIZE
    nominal_speed: float = 0.3

    def __post_init__(self) -> None:
        if len(self.odom_noise) != 2 or any(not (v >= 0.0 and math.isfinite(v)) for v in self.odom_noise):
            raise ConfigError(f"odom_noise must be two numbers >= 0, got {self.odom_noise!r}")
        for name in (
            "duration_s",
            "kidnap_after_s",
            "kidnap_min_m",
            "found_m",
            "wrong_m",
            "wrong_sit_s",
            "notice_s",
            "deadline_s",
            "temperature",
            "nominal_speed",
        ):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        if not self.kidnap_clearance_m >= 0.0:
            raise ConfigError(f"kidnap_clearance_m must be >= 0, got {self.kidnap_clearance_m!r}")
        if self.kidnap and not self.kidnap_after_s < self.duration_s:
            raise ConfigError(
                f"kidnap_after_s ({self.kidnap_after_s}) must be shorter than duration_s ({self.duration_s})"
            )
        if self.beam_model not in ("amcl", "product"):
            raise ConfigError(f"beam_model must be amcl or product, got {self.beam_model!r}")
        if self.max_beams is not None and not (isinstance(self.max_beams, int) and self.max_beams >= 1):
            raise ConfigError(f"max_beams must be an integer >= 1, got {self.max_beams!r}")


# -- the clock and the start times ---------------------------------------------------------------


def log_clock(log, nominal_speed: float = 0.3) -> tuple[np.ndarray, str]:
    """Times ``(S,)`` [s] from the log's first scan, and what they are.

    The log's own time stamps when at least 90 % of its steps increase (a few steps
    backwards, as in intel, are flattened: the clock never runs back); otherwise
    (csail-corrected prints six significant digits, so 404 of its 405 steps are 0) the
    path length of the reference poses (or odometry) over ``nominal_speed`` [m/s].
    """
    t = np.asarray(log.t, dtype=np.float64)
    if t.size < 2:
        return np.zeros(t.size), "log"
    steps = np.diff(t)
    if np.mean(steps > 0.0) >= 0.9:
        c = np.maximum.accumulate(t - t[0])
        return c, "log"
    P = log.reference if log.reference is not None else log.odom
    P = np.asarray(P, dtype=np.float64)
    d = np.hypot(*np.diff(P[:, :2], axis=0).T)
    d = np.where(np.isfinite(d), d, 0.0)
    return np.concatenate([[0.0], np.cumsum(d)]) / nominal_speed, f"path length / {nominal_speed:g} m/s"


def start_indices(clock: np.ndarray, k: int, seed: int, duration_s: float) -> np.ndarray:
    """``k`` start scans spread over the log: one uniform random time in each of ``k`` equal parts
    of ``[0, end - duration_s]`` (the whole log when it is shorter than a run), seeded."""
    if int(k) != k or k < 1:
        raise ConfigError(f"starts: expected an integer >= 1, got {k!r}")
    clock = np.asarray(clock, dtype=np.float64)
    span = max(float(clock[-1]) - duration_s, 0.0)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x57A27]))
    times = (np.arange(k) + rng.random(k)) * span / k
    return np.minimum(np.searchsorted(clock, times, side="left"), clock.size - 1).astype(np.int64)


def indices_at(clock: np.ndarray, times: Sequence[float]) -> np.ndarray:
    """First scans at or after ``times`` [s] on ``clock``; ConfigError for a time outside it."""
    clock = np.asarray(clock, dtype=np.float64)
    end = float(clock[-1])
    out = []
    for t in times:
        if not (math.isfinite(t) and 0.0 <= t < end):
            raise ConfigError(f"start time {t:g} s is outside the log (0 to {end:.1f} s)")
        out.append(int(np.searchsorted(clock, t, side="left")))
    return np.asarray(out, dtype=np.int64)


# -- scoring series ---------------------------------------------------------------------------------


def found_index(err: np.ndarray, limit: float, begin: int = 0, end: int | None = None) -> int | None:
    """First scored scan in ``[begin, end)`` from which every scored error up to ``end`` is below
    ``limit``; None when the last scored one is not (or none is scored)."""
    err = np.asarray(err, dtype=np.float64)
    end = err.size if end is None else int(end)
    e = err[begin:end]
    scored = np.isfinite(e)
    bad = np.flatnonzero(scored & ~(e < limit))
    k = 0 if bad.size == 0 else int(bad[-1]) + 1
    after = np.flatnonzero(scored[k:])
    return None if after.size == 0 else begin + k + int(after[0])


def confidently_wrong(err: np.ndarray, state: np.ndarray, wrong_m: float) -> np.ndarray:
    """``(S,)`` True where the error exceeds ``wrong_m`` while the state code is ``tracking`` (0)."""
    err = np.asarray(err, dtype=np.float64)
    return np.isfinite(err) & (err > wrong_m) & (np.asarray(state) == STATE_CODES[LocalizerState.TRACKING])


def longest_stretch_s(mask: np.ndarray, t: np.ndarray) -> float:
    """Longest time [s] from the first to the last scan of a run of consecutive True scans
    (0 for a single scan, 0 when none)."""
    mask = np.asarray(mask, dtype=bool)
    best, start = 0.0, None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if start is not None and (not m or i == mask.size - 1):
            last = i if m else i - 1
            best = max(best, float(t[last] - t[start]))
            start = None
    return best


def noticed_within(state: np.ndarray, t: np.ndarray, k: int, within_s: float) -> bool:
    """Whether the state is not ``tracking`` at some scan from ``k`` on within ``within_s`` [s] of ``t[k]``."""
    state = np.asarray(state)
    sel = (np.arange(state.size) >= k) & (np.asarray(t) <= t[k] + within_s)
    return bool(np.any(state[sel] != STATE_CODES[LocalizerState.TRACKING]))


# -- one run ----------------------------------------------------------------------------------------


@dataclass
class RelocalizeRun:
    """One global start (and kidnap) over a stretch of a log.

    ``t`` is the run's clock [s] from its first scan; ``state`` holds codes 0 tracking,
    1 uncertain, 2 lost (:data:`STATE_NAMES`) after each scan; ``kidnap_scan`` is the index in
    the run of the first scan after the kidnap (None without one).
    """

    start_scan: int
    t: np.ndarray
    estimate: np.ndarray
    reference: np.ndarray
    error_m: np.ndarray
    state: np.ndarray
    localized: np.ndarray
    updated: np.ndarray
    particles: np.ndarray
    events: list = field(default_factory=list)
    kidnap_scan: int | None = None
    kidnap_target: np.ndarray | None = None
    summary: dict = field(default_factory=dict)

    def records(self) -> list[dict]:
        """One JSON-ready record per scan."""
        return [
            {
                "scan": int(self.start_scan + i),
                "t": float(self.t[i]),
                "estimate": [float(v) for v in self.estimate[i]],
                "reference": [float(v) for v in self.reference[i]],
                "error_m": float(self.error_m[i]) if np.isfinite(self.error_m[i]) else None,
                "state": STATE_NAMES[int(self.state[i])],
                "localized": bool(self.localized[i]),
                "updated": bool(self.updated[i]),
                "particles": int(self.particles[i]),
            }
            for i in range(self.t.size)
        ]


def transform_belief(mcl: MonteCarloLocalizer, T) -> None:
    """Move every particle of ``mcl`` by the rigid transform ``T`` ``(3,)`` (map frame), keeping
    weights, confidence memory and recovery averages: the kidnap of the belief
    (:meth:`~toponav.localization.mcl.MonteCarloLocalizer.transform_belief`)."""
    mcl.transform_belief(T)


def kidnap_target(
    grid: OccupancyGrid,
    field_dist,
    avoid: Sequence[np.ndarray],
    min_m: float,
    clearance: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """A random free pose ``(3,)`` at least ``min_m`` from every point of ``avoid`` and
    ``clearance`` from any occupied cell (relaxed when the map has no such place)."""
    free = np.flatnonzero(grid.free.ravel())
    if free.size == 0:
        raise ConfigError("the map has no free cell to carry the belief to")
    rc = np.column_stack(np.divmod(free, grid.shape[1]))
    xy = grid.geometry.cell_to_world(rc)
    ok = np.ones(free.size, dtype=bool)
    for a in avoid:
        ok &= np.hypot(xy[:, 0] - a[0], xy[:, 1] - a[1]) >= min_m
    if clearance > 0.0:
        clear = ok & (field_dist(xy) >= clearance)
        ok = clear if clear.any() else ok
    if not ok.any():
        raise ConfigError(f"the map has no free place {min_m:g} m from the robot and its estimate")
    i = rng.choice(np.flatnonzero(ok))
    return np.array([xy[i, 0], xy[i, 1], rng.uniform(-math.pi, math.pi)])


def relocalize_run(
    log,
    grid: OccupancyGrid,
    start_scan: int,
    config: RelocalizeRunConfig | None = None,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    clock: np.ndarray | None = None,
    matcher: GlobalMatcher | None = None,
) -> RelocalizeRun:
    """One global start at ``start_scan`` of a corrected ``log`` on ``grid`` (see the module docstring).

    ``clock`` (``(S,)`` [s] for the whole log) defaults to :func:`log_clock`; ``matcher`` (the
    global matcher of ``grid``, built when the policy uses one and none is given) may be shared
    by the runs of one map. ``progress`` is called
    as ``progress(scans_done, scans_total)`` for this run. Deterministic from ``(seed, start_scan)``.
    """
    config = config or RelocalizeRunConfig()
    ref_all = log.reference
    if ref_all is None or not np.all(np.isfinite(ref_all)):
        raise ConfigError("lost-and-found runs need a corrected log (a reference pose at every scan)")
    n_all = len(log)
    if not 0 <= start_scan < n_all:
        raise ConfigError(f"start scan {start_scan} is outside the log (0 to {n_all - 1})")
    if clock is None:
        clock, _ = log_clock(log, config.nominal_speed)
    clock = np.asarray(clock, dtype=np.float64)
    stop = int(np.searchsorted(clock, clock[start_scan] + config.duration_s, side="right"))
    stop = max(stop, start_scan + 1)
    idx = np.arange(start_scan, stop)
    n = idx.size
    t = clock[idx] - clock[start_scan]
    ref = np.asarray(ref_all[idx], dtype=np.float64)
    ss = np.random.SeedSequence([int(seed), int(start_scan)])
    rng_odom, rng_filter, rng_kidnap = (np.random.default_rng(s) for s in ss.spawn(3))
    odom = increment_noise_odometry(ref, config.odom_noise[0], config.odom_noise[1], rng_odom)
    rc = config.relocalize
    mcl_cfg = default_mcl_config(
        rc.global_particles, tuple(config.odom_noise), True, config.beam_model, grid.resolution
    )
    extra: dict = {"confidence": config.confidence}
    if config.max_beams is not None:
        extra["max_beams"] = config.max_beams
    if config.beam_model == "product":
        extra.update(sensor_model="likelihood_field_product", temperature=config.temperature, floor=config.recovery)
    if not config.recovery:
        extra.update(recovery_alpha_slow=0.0, recovery_alpha_fast=0.0)
    mcl_cfg = replace(mcl_cfg, **extra)
    mcl = MonteCarloLocalizer(grid, mcl_cfg, rng_filter)
    reloc = Relocalizer(mcl, rc, matcher)
    reloc.start_global(0.0)

    k_kid = None
    if config.kidnap:
        after = np.flatnonzero(t >= config.kidnap_after_s)
        k_kid = int(after[0]) if after.size else None
    target = None
    est = np.empty((n, 3))
    state = np.zeros(n, dtype=np.int8)
    localized = np.zeros(n, dtype=bool)
    updated = np.zeros(n, dtype=bool)
    npart = np.zeros(n, dtype=np.int64)
    t0 = time.perf_counter()
    for i in range(n):
        if i == k_kid:
            # Carried away between scans i - 1 and i: the belief jumps, the robot does not.
            now = mcl.estimate()
            target = kidnap_target(
                grid, mcl.field.distance_at, [now, ref[i]], config.kidnap_min_m, config.kidnap_clearance_m, rng_kidnap
            )
            transform_belief(mcl, compose(target, inverse(now)))
            reloc.events.append(RelocEvent(float(t[i]), "kidnap"))
        updated[i] = reloc.update(float(t[i]), odom[i], log.scans[int(idx[i])])
        est[i] = mcl.estimate()
        state[i] = STATE_CODES[reloc.state]
        localized[i] = reloc.localized
        npart[i] = mcl.n_particles
        if progress is not None:
            progress(i + 1, n)
    wall = time.perf_counter() - t0
    err = np.hypot(est[:, 0] - ref[:, 0], est[:, 1] - ref[:, 1])
    run = RelocalizeRun(
        start_scan=int(start_scan),
        t=t,
        estimate=est,
        reference=ref,
        error_m=err,
        state=state,
        localized=localized,
        updated=updated,
        particles=npart,
        events=[(float(e.t), e.kind) for e in reloc.events],
        kidnap_scan=k_kid,
        kidnap_target=target,
    )
    run.summary = score_run(run, config)
    run.summary.update(start_time_s=float(clock[start_scan]), wall_s=float(wall), seed=int(seed))
    return run


def score_run(run: RelocalizeRun, config: RelocalizeRunConfig) -> dict:
    """The figures of one run (see the module docstring) from its series."""
    t, err, st = run.t, run.error_m, run.state
    n = t.size
    end_found = run.kidnap_scan if run.kidnap_scan is not None else n
    kf = found_index(err, config.found_m, 0, end_found)
    cw = confidently_wrong(err, st, config.wrong_m)
    last = n - 1
    ends_wrong = bool(cw[last])
    sit = longest_stretch_s(cw, t)
    s: dict = {
        "start_scan": int(run.start_scan),
        "scans": int(n),
        "duration_s": float(t[-1]) if n else 0.0,
        "found": kf is not None,
        "time_to_found_s": None if kf is None else float(t[kf]),
        "error_after_found_median_m": None if kf is None else float(np.median(err[kf:end_found])),
        "error_after_found_p95_m": None if kf is None else float(np.percentile(err[kf:end_found], 95)),
        "confidently_wrong_scans": int(cw.sum()),
        "longest_confidently_wrong_s": sit,
        "ends_confidently_wrong": ends_wrong,
        "wrong_convergence": bool(ends_wrong or sit >= config.wrong_sit_s),
        "final_error_m": float(err[last]),
        "final_state": STATE_NAMES[int(st[last])],
        "reseeds_local": sum(1 for _, k in run.events if k == "reseed_local"),
        "reseeds_global": sum(1 for _, k in run.events if k == "reseed_global"),
        "kidnap": run.kidnap_scan is not None,
    }
    if run.kidnap_scan is not None:
        k = run.kidnap_scan
        kr = found_index(err, config.found_m, k, n)
        s.update(
            kidnap_time_s=float(t[k]),
            kidnap_jump_m=float(np.hypot(*(run.kidnap_target[:2] - run.reference[k, :2]))),
            found_before_kidnap=kf is not None,
            tracking_before_kidnap=bool(k > 0 and st[k - 1] == 0),
            kidnap_noticed=noticed_within(st, t, k, config.notice_s),
            kidnap_recovered=kr is not None,
            time_to_recover_s=None if kr is None else float(t[kr] - t[k]),
            error_after_recover_median_m=None if kr is None else float(np.median(err[kr:])),
        )
    return s


def _median(v: list) -> float | None:
    v = [x for x in v if x is not None]
    return float(np.median(v)) if v else None


def summarize_runs(runs: Sequence[RelocalizeRun], config: RelocalizeRunConfig) -> dict:
    """The pooled figures: ``found_rate``, ``found_in_time_rate`` (within ``deadline_s``),
    ``median_time_to_found_s``, ``wrong_convergences``, ``confidently_wrong_share`` (of all scored
    scans) and, with kidnaps, ``kidnap_recovered_rate``, ``kidnap_recovered_in_time_rate``,
    ``median_time_to_recover_s``, ``kidnap_noticed_rate`` (state left ``tracking`` within ``notice_s``)."""
    if not runs:
        raise ConfigError("no run to summarize")
    S = [r.summary for r in runs]
    m = len(S)
    scored = sum(int(np.count_nonzero(np.isfinite(r.error_m))) for r in runs)
    cw = sum(s["confidently_wrong_scans"] for s in S)
    ttf = [s["time_to_found_s"] for s in S]
    out: dict = {
        "runs": m,
        "found_rate": sum(s["found"] for s in S) / m,
        "found_in_time_rate": sum(s["found"] and s["time_to_found_s"] <= config.deadline_s for s in S) / m,
        "median_time_to_found_s": _median(ttf),
        "max_time_to_found_s": max((x for x in ttf if x is not None), default=None),
        "wrong_convergences": int(sum(s["wrong_convergence"] for s in S)),
        "ends_confidently_wrong": int(sum(s["ends_confidently_wrong"] for s in S)),
        "confidently_wrong_share": cw / scored if scored else None,
        "confidently_wrong_scans": int(cw),
        "scored_scans": int(scored),
        "median_error_after_found_m": _median([s["error_after_found_median_m"] for s in S]),
        "deadline_s": float(config.deadline_s),
    }
    K = [s for s in S if s.get("kidnap")]
    if K:
        k = len(K)
        ttr = [s["time_to_recover_s"] for s in K]
        out.update(
            kidnaps=k,
            kidnap_recovered_rate=sum(s["kidnap_recovered"] for s in K) / k,
            kidnap_recovered_in_time_rate=sum(
                s["kidnap_recovered"] and s["time_to_recover_s"] <= config.deadline_s for s in K
            )
            / k,
            median_time_to_recover_s=_median(ttr),
            max_time_to_recover_s=max((x for x in ttr if x is not None), default=None),
            kidnap_noticed_rate=sum(s["kidnap_noticed"] for s in K) / k,
            kidnap_tracking_before_rate=sum(s["tracking_before_kidnap"] for s in K) / k,
        )
    out["config"] = _config_dict(config)
    return out


def _config_dict(config: RelocalizeRunConfig) -> dict:
    d = asdict(config)
    d["odom_noise"] = list(config.odom_noise)
    return d
