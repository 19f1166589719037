"""MCL update + estimate against the PyPI ``amcl`` package (a port of Nav2's AMCL), model for model.

Both filters run on the same office map, on the same sequence of odometry
poses and scans: the robot rocks back and forth around one pose (+-10 cm along its
heading, +-0.05 rad, a cycle of 20 updates) and each scan (360 beams over 270 degrees, 10 m) is
cast exactly from the true pose, so the filters track as they would on a
robot instead of chasing a scan that contradicts the odometry. The initial
particle distribution (Gaussian, 0.3 m / 0.3 m / 0.1 rad around the true
pose: ``amcl`` draws its own particles, it has no way to set them), with the
same particle and beam counts, and both move, weigh and resample on every
update (toponav with ``update_min_d = update_min_a = 0`` and
``resample_ess_ratio = 1``; ``amcl`` resamples every update, with
``min_particles = max_particles``).

The ``amcl`` package offers only Nav2's *beam* model (a raycast per beam), so
the rows with a goal run toponav's beam model too
(:class:`~toponav.localization.beam_model.BeamModel`, Nav2's parameters, its
rays cast by :meth:`~toponav.maps.raycast.Raycaster.cast_poses`). A timed step
is what a navigator's step costs on each side: the update followed by the
estimate (toponav ``update()`` + ``estimate()``; ``amcl`` ``update()``, which
recomputes its cluster statistics, + ``get_pose_mean()``). The goal includes
both estimates staying within :data:`ERROR_BOUND_M` of the truth. toponav's
own default, the likelihood field (a table load per beam), is reported beside
the same ``amcl`` figure without a goal: different models, the cost a user of
that package pays against toponav's default.

The weighting figure is the likelihood-field kernel alone: particles x beams
evaluations per second.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.core.types import LaserScan
from toponav.eval.perf._harness import (
    Profile,
    Result,
    absolute,
    all_threads,
    compare,
    median_time,
    optional_import,
    peer_failed,
    threads,
)
from toponav.eval.perf.maps import office_grid
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

INIT_STD = (0.3, 0.3, 0.1)
SCAN_BEAMS = 360
SCAN_RANGE = 10.0
CYCLE = 20
ERROR_BOUND_M = 0.2
"""Both filters' estimates must end within this [m] of the truth for a goal to count."""


def _true_pose(grid: OccupancyGrid) -> np.ndarray:
    from toponav.maps.distance import distance_field

    clear = distance_field(grid.blocked, grid.resolution)
    r, c = np.unravel_index(int(np.argmax(clear)), clear.shape)
    x, y = grid.geometry.cell_to_world(np.array([r, c]))
    return np.array([x, y, 0.3])


def _trajectory(grid: OccupancyGrid, pose: np.ndarray) -> tuple[np.ndarray, list[LaserScan]]:
    """``(CYCLE, 3)`` true poses swaying around ``pose`` and the exact scan from each."""
    k = np.arange(CYCLE)
    phase = 2.0 * np.pi * k / CYCLE
    # Forward and back along the heading (a differential drive cannot step sideways).
    a = 0.1 * np.sin(phase)
    th = pose[2] + 0.05 * np.sin(2 * phase)
    poses = np.column_stack([pose[0] + a * np.cos(th), pose[1] + a * np.sin(th), th])
    angles = np.linspace(-0.75 * np.pi, 0.75 * np.pi, SCAN_BEAMS)
    ranges = Raycaster(grid).cast_poses(poses, angles, SCAN_RANGE)
    return poses, [LaserScan(r, angles, 0.05, SCAN_RANGE) for r in ranges]


def _shuttle(grid: OccupancyGrid, pose: np.ndarray) -> tuple[np.ndarray, list[LaserScan]]:
    """``(80, 3)`` true poses driving 1 m forward and back either side of ``pose`` at 5 cm per
    update (0.5 m/s at 10 Hz, a keyframe every 10 updates), and the exact scan from each."""
    k = np.arange(80)
    a = np.where(k < 40, -1.0 + 0.05 * k, 1.0 - 0.05 * (k - 40))
    th = pose[2] + 0.05 * np.sin(2.0 * np.pi * k / 80)
    poses = np.column_stack([pose[0] + a * np.cos(th), pose[1] + a * np.sin(th), th])
    angles = np.linspace(-0.75 * np.pi, 0.75 * np.pi, SCAN_BEAMS)
    ranges = Raycaster(grid).cast_poses(poses, angles, SCAN_RANGE)
    return poses, [LaserScan(r, angles, 0.05, SCAN_RANGE) for r in ranges]


def _relocalizer_row(grid, pose, particles: int, beams: int, size: str) -> Result:
    """What the lost-and-found machinery (keyframes, the doubt test at each keyframe) adds to a
    tracking filter's update while the robot drives: the same updates with and without it."""
    from toponav.localization.global_match import GlobalMatcher
    from toponav.localization.relocalize import RelocalizeConfig, Relocalizer

    poses, scans = _shuttle(grid, pose)
    n = len(poses)
    matcher = GlobalMatcher(grid)

    def make(with_reloc: bool):
        f = _toponav_filter(grid, particles, beams, poses[0])
        policy = RelocalizeConfig(tracking_particles=particles, global_match=True)
        r = Relocalizer(f, policy, matcher)
        r.start_at(0.0, poses[0], np.array(INIT_STD))
        kk = [0]

        def go():
            kk[0] += 1
            i = kk[0] % n
            if with_reloc:
                r.update(0.1 * kk[0], poses[i], scans[i])
            else:
                f.update(poses[i], scans[i])
            f.estimate()

        return go, r

    (bare, _), (full, reloc) = make(False), make(True)
    # Means over whole shuttles (a median would hide the updates that hold a keyframe), the
    # two alternated and the best of three each: a loaded machine drifts between runs.
    with threads(1):
        for _ in range(n):
            bare()
            full()
        t_bare = t_full = np.inf
        for _ in range(3):
            t_bare = min(t_bare, _mean_time(bare, 2 * n))
            t_full = min(t_full, _mean_time(full, 2 * n))
    extra = 100.0 * (t_full / t_bare - 1.0)
    return absolute(
        f"lost-and-found machinery while tracking (keyframes + doubt test) {size}, driving, 1 thread",
        "% of an update",
        extra,
        "<= 20 %",
        extra <= 20.0,
        note=f"{len(reloc.evidence)} keyframes kept; state {reloc.state.value}; {int(reloc.localized)} localized",
    )


def _mean_time(fn, n: int) -> float:
    """Mean wall time [s] of ``fn()`` over ``n`` calls."""
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def _toponav_filter(grid, particles, beams, pose, self_check: bool = True, model: str = "likelihood_field"):
    cfg = MCLConfig(
        particles=particles, max_beams=beams, update_min_d=0.0, update_min_a=0.0, resample_ess_ratio=1.0,
        self_check=self_check, sensor_model=model,
    )  # fmt: skip
    mcl = MonteCarloLocalizer(grid, cfg, np.random.default_rng(2))
    mcl.init_pose(pose, np.array(INIT_STD))
    return mcl


def _amcl_update_time(amcl, grid: OccupancyGrid, poses, scans, particles: int, beams: int, repeats: int):
    g = amcl.OccupancyGrid(
        grid.shape[1], grid.shape[0], grid.resolution, grid.geometry.origin[0], grid.geometry.origin[1]
    )
    g.data = grid.data.astype(np.int32).ravel().tolist()
    motion = amcl.MotionParameters(0.2, 0.2, 0.2, 0.2, 0.2)
    # Nav2 defaults; its beam model is the only one the package offers.
    laser = amcl.LaserParameters(0.5, 0.05, 0.05, 0.5, 0.2, 0.1, 0.05, beams)
    f = amcl.AMCL(particles, particles, 0.001, 0.1, motion, laser, "differential")
    f.set_map(g)
    f.set_initial_pose(amcl.Vector3D(*poses[0]), amcl.create_diagonal_covariance(*(s * s for s in INIT_STD)))
    f.set_laser_pose(amcl.Vector3D(0.0, 0.0, 0.0))
    msgs = [
        amcl.create_laser_scan_from_list(np.column_stack([sc.ranges, sc.angles]).tolist(), sc.range_max) for sc in scans
    ]
    odom = [amcl.Vector3D(*p) for p in poses]
    k = [0]
    est = [None]

    def step():
        k[0] += 1
        i = k[0] % CYCLE
        f.update(msgs[i], odom[i])
        est[0] = f.get_pose_mean()

    t = median_time(step, repeats)
    e = est[0]
    return t, float(np.hypot(e.x - poses[k[0] % CYCLE][0], e.y - poses[k[0] % CYCLE][1]))


def _stepper(f, poses, scans, with_estimate: bool = True):
    """A navigator's step on filter ``f``: the next update of the cycle, then the estimate."""
    k = [0]

    def step():
        k[0] += 1
        i = k[0] % CYCLE
        f.update(poses[i], scans[i])
        if with_estimate:
            f.estimate()

    def error() -> float:
        return float(np.hypot(*(f.estimate()[:2] - poses[k[0] % CYCLE][:2])))

    return step, error


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    peer = optional_import("amcl")
    grid = office_grid(profile.office_size, seed=1)
    map_name = f"{grid.shape[0]}x{grid.shape[1]} office"
    pose = _true_pose(grid)
    poses, scans = _trajectory(grid, pose)
    scan = scans[0]
    n_all = all_threads()
    out: list[Result] = []
    for particles, beams in profile.mcl_sizes:
        size = f"{particles} particles x {beams} beams"
        big = particles * beams > 1_000_000
        repeats = max(3, profile.mcl_repeats // 20) if big else profile.mcl_repeats
        t = {}
        err = {}
        for model in ("beam", "likelihood_field"):
            progress(f"mcl: toponav {model.replace('_', ' ')} {size}")
            f = _toponav_filter(grid, particles, beams, poses[0], model=model)
            f.update(poses[0], scans[0])
            step, error = _stepper(f, poses, scans)
            with threads(1):
                t[model, 1] = median_time(step, repeats, warmup=2)
            with threads(n_all):
                t[model, n_all] = median_time(step, repeats, warmup=2)
            err[model] = error()
            if model == "likelihood_field":
                lf = f
                bare, _ = _stepper(f, poses, scans, with_estimate=False)
                with threads(1):
                    t_update_only = median_time(bare, repeats, warmup=2)
        # Weighting alone, on the cloud the likelihood-field updates left.
        model = lf.sensor_model
        ends = model.endpoints(scan)
        parts = np.array(lf.particles)
        buf = np.empty(parts.shape[0])
        evals = parts.shape[0] * ends.shape[0]
        with threads(1):
            t_w1 = median_time(lambda: model.score(parts, scan, ends, out=buf, parallel=False), repeats)
        with threads(n_all):
            t_wn = median_time(lambda: model.score(parts, scan, ends, out=buf, parallel=n_all > 1), repeats)
        t_peer = None
        peer_err = None
        note = ""
        if peer is not None and particles <= profile.amcl_max_particles:
            progress(f"mcl: amcl {size}")
            try:
                t_peer, peer_err = _amcl_update_time(peer, grid, poses, scans, particles, beams, 3 if big else repeats)
                note = f"amcl: Nav2 beam model, resampling every update; amcl estimate {peer_err * 100:.0f} cm off"
            except Exception as exc:
                note = peer_failed(exc)
        elif peer is not None:
            note = f"amcl not run at this size in the {profile.name} profile"
        ok = err["beam"] <= ERROR_BOUND_M and (peer_err is None or peer_err <= ERROR_BOUND_M)
        track = f"toponav estimate {err['beam'] * 100:.0f} cm off"
        note_beam = f"{note}; {track}" if note else track
        peer_ms = None if t_peer is None else t_peer * 1e3
        out.append(
            compare(
                f"MCL beam model, update + estimate {size}, {map_name}, 1 thread",
                "ms",
                t["beam", 1] * 1e3,
                "amcl",
                peer_ms,
                higher_is_better=False,
                min_speedup=5.0,
                goal=f">= 5x amcl, both estimates within {ERROR_BOUND_M * 100:.0f} cm",
                note=note_beam,
                also=ok,
            )
        )
        out.append(
            compare(
                f"MCL beam model, update + estimate {size}, {map_name}, {n_all} threads",
                "ms",
                t["beam", n_all] * 1e3,
                "amcl (1 thread)",
                peer_ms,
                higher_is_better=False,
                note=note_beam,
            )
        )
        lf_note = (
            "different models (toponav's likelihood field, amcl's beam model): toponav's default against the only "
            f"model the amcl package has; toponav estimate {err['likelihood_field'] * 100:.0f} cm off"
        )
        out.append(
            compare(
                f"MCL likelihood field, update + estimate {size}, {map_name}, 1 thread",
                "ms",
                t["likelihood_field", 1] * 1e3,
                "amcl (beam model)",
                peer_ms,
                higher_is_better=False,
                note=lf_note if t_peer is not None else note,
            )
        )
        if (particles, beams) == (2000, 60):
            ms1 = t_update_only * 1e3
            out.append(
                absolute(
                    f"MCL likelihood-field update alone (no estimate) {size}, 1 thread",
                    "ms",
                    ms1,
                    "<= 1 ms",
                    ms1 <= 1.0,
                    note=f"with estimate(): {t['likelihood_field', 1] * 1e3:.2f} ms",
                )
            )
            # What the filter's self-check (its confidence state and the wall test) costs while tracking:
            # the same updates with it on and off, in the same run, each followed by estimate() as a
            # navigator's step does (the self-check reuses the cluster that estimate() computes).
            f_off = _toponav_filter(grid, particles, beams, poses[0], self_check=False)
            f_on = _toponav_filter(grid, particles, beams, poses[0], self_check=True)
            for f in (f_off, f_on):
                f.update(poses[0], scans[0])
            (off, off_error), (on, on_error) = _stepper(f_off, poses, scans), _stepper(f_on, poses, scans)
            t_bare = t_again = np.inf
            with threads(1):
                for _ in range(3):  # alternated, the best of each: a loaded machine drifts between runs
                    t_bare = min(t_bare, median_time(off, repeats, warmup=2))
                    t_again = min(t_again, median_time(on, repeats, warmup=2))
            extra = 100.0 * (t_again / t_bare - 1.0)
            out.append(
                absolute(
                    f"MCL self-check (confidence + wall test) {size}, 1 thread",
                    "% of an update",
                    extra,
                    "<= 20 %",
                    extra <= 20.0,
                    note=f"estimate {on_error() * 100:.0f} cm (on) and {off_error() * 100:.0f} cm (off) from the truth",
                )
            )
            out.append(_relocalizer_row(grid, pose, particles, beams, size))
        rate1 = evals / t_w1 / 1e6
        out.append(
            absolute(
                f"likelihood-field weighting {size}, 1 thread",
                "M evals/s",
                rate1,
                ">= 150 M/s per core",
                rate1 >= 150.0,
            )
        )
        rate_n = evals / t_wn / 1e6
        # No goal here: on a shared machine the threaded figure measures the other load too.
        out.append(
            Result(
                f"likelihood-field weighting {size}, {n_all} threads",
                "M evals/s",
                rate_n,
                note=f"{rate_n / n_all:.0f} M/s per thread",
            )
        )
    return out
