"""``toponav log ...``: build maps from robot logs and run MCL over them.

::

    toponav log info LOG [--json OUT]
    toponav log map LOG -o MAP.yaml [--resolution 0.05]
    toponav log localize LOG --map MAP.yaml [--odom-noise TRANS,ROT] [--global]
                             [--particles N] --json OUT [--plot OUT.png]

LOG is a CARMEN log (``.log``, ``.clf``, plain or gzip), a CMU Wean Hall
log or a ROS 1 / ROS 2 bag (``.bag``, a bag folder, ``.db3``, ``.mcap``;
``--scan-topic``, ``--odom-topic``, ``--reference-topic`` pick its topics);
``--map`` takes a ROS map YAML or the Wean ``wean.dat(.gz)``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from toponav.cli.consoles import make_console, progress_console
from toponav.cli.outputs import check_output_file, check_seed
from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import compose, inverse

log_app = typer.Typer(help="Robot logs: build maps from them, localize along them.", no_args_is_help=True)
console = make_console()
progress_out = progress_console()


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("scans"),
        TimeElapsedColumn(),
        console=progress_out,
        transient=True,
    )


def _floats(text: str, n: int, option: str) -> tuple[float, ...]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError as err:
        raise ConfigError(f"{option}: expected {n} comma-separated numbers, got {text!r}") from err
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{option}: expected {n} comma-separated finite numbers, got {text!r}")
    return vals


def _json_safe(v):
    """``v`` with every non-finite float as None (JSON has no NaN)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


ScanTopic = Annotated[str | None, typer.Option(help="Bags: the sensor_msgs/LaserScan topic (when several).")]
OdomTopic = Annotated[str | None, typer.Option(help="Bags: the nav_msgs/Odometry topic (when several).")]
ReferenceTopic = Annotated[
    str | None,
    typer.Option(help="Bags: a pose topic (Odometry, PoseStamped, PoseWithCovarianceStamped) to score against."),
]
Poses = Literal["auto", "corrected", "raw"]
AllowPartial = Annotated[
    bool,
    typer.Option(
        "--allow-partial", help="Use a log of which most was lost (a corrupt gzip, most lines malformed) anyway."
    ),
]


def _read(log_path: Path, poses: str, max_scans: int | None, allow_partial: bool = False, **topics: str | None):
    from toponav.io.logs import read_log
    from toponav.io.rosbag import is_bag

    if max_scans is not None and max_scans < 1:
        raise ConfigError(f"--max-scans: expected an integer >= 1, got {max_scans}")
    if not log_path.exists():
        raise MapFormatError(f"{log_path}: no such log file")
    given = {k: v for k, v in topics.items() if v is not None}
    if given and not is_bag(log_path):
        option = "--" + next(iter(given)).replace("_", "-")
        raise ConfigError(f"{option}: only for ROS bags, and {log_path} is a text log")
    log = read_log(log_path, poses=poses, max_scans=max_scans, allow_partial=allow_partial, **given)
    console.print(log.report.summary(), highlight=False)
    if log.report.format == "rosbag":  # which topics and frames were taken matters to the user
        for note in log.report.notes:
            console.print(f"  {escape(note)}", highlight=False)
    return log


def load_map(path: Path):
    """A ROS map YAML, or the CMU ``wean.dat`` / ``wean.dat.gz``."""
    from toponav.io.cmu import read_wean_map
    from toponav.io.ros_map import load_ros_map

    name = path.name.lower()
    if name.endswith(".dat") or name.endswith(".dat.gz"):
        return read_wean_map(path)
    return load_ros_map(path)


@log_app.command("info")
def info_cmd(
    log_path: Annotated[Path, typer.Argument(metavar="LOG", help="CARMEN or CMU log (plain or gzip), or a ROS bag.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the reader's report here.")] = None,
    scan_topic: ScanTopic = None,
    odom_topic: OdomTopic = None,
    reference_topic: ReferenceTopic = None,
) -> None:
    """What a log or bag holds and what `log map` / `log localize` would take from it."""
    from toponav.core.fileio import atomic_write_text
    from toponav.io.rosbag import bag_topics, is_bag

    check_output_file(json_out, "--json")
    doc: dict = {"path": str(log_path)}
    if log_path.exists() and is_bag(log_path):
        topics = bag_topics(log_path)
        table = Table(title=f"{log_path.name}: {len(topics)} topics")
        for col in ("topic", "type", "messages"):
            table.add_column(col, justify="right" if col == "messages" else "left")
        for t, mt, n in topics:
            table.add_row(escape(t), escape(mt), str(n))
        console.print(table)
        doc["topics"] = [{"topic": t, "type": mt, "messages": n} for t, mt, n in topics]
    try:
        log = _read(  # info reports a damaged log rather than refusing it
            log_path, "auto", None, True, scan_topic=scan_topic, odom_topic=odom_topic, reference_topic=reference_topic
        )
    except (ConfigError, MapFormatError) as err:
        if "topics" not in doc:
            raise
        console.print(f"[yellow]to read it:[/yellow] {escape(str(err))}")
        doc["error"] = str(err)
    else:
        beams = log.beam_counts()
        s = log.scans[0]
        console.print(
            f"{len(log)} scans over {log.duration:.1f} s, {beams.min()}-{beams.max()} beams from "
            f"{math.degrees(float(s.angles[0])):.1f} to {math.degrees(float(s.angles[-1])):.1f} deg, "
            f"range_max {s.range_max:g} m, T_base_laser {np.round(s.T_base_laser, 3).tolist()}; "
            f"reference poses: {'yes' if log.has_reference else 'no'}"
            + (" (beside the log's own odometry)" if log.has_reference and log.raw_odometry else ""),
            highlight=False,
        )
        for n, reason in log.report.examples:
            console.print(f"  malformed at {n}: {escape(reason)}", highlight=False)
        if "topics" in doc and not log.has_reference:
            from toponav.io.rosbag import POSE_TYPES

            poses = [t for t, mt, _ in topics if mt in POSE_TYPES and t != log.params.get("odom_topic")]
            if poses:
                console.print(f"pose topics to score against: --reference-topic {' | '.join(poses)}")
        doc.update(
            report=log.report.to_dict(),
            scans=len(log),
            duration_s=log.duration,
            beams=[int(beams.min()), int(beams.max())],
            reference=log.has_reference,
        )
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
        console.print(f"report: {json_out}", markup=False)


@log_app.command("map")
def map_cmd(
    log_path: Annotated[Path, typer.Argument(metavar="LOG", help="CARMEN or CMU log (plain or gzip), or a ROS bag.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="ROS map YAML to write (the PGM goes beside it).")],
    resolution: Annotated[float, typer.Option(help="Cell size [m].")] = 0.05,
    poses: Annotated[
        Poses, typer.Option(help="Reader: is the log's pose a corrected pose? (auto: it tells).")
    ] = "auto",
    max_range: Annotated[float, typer.Option(help="Returns beyond this [m] add no hit.")] = 40.0,
    free_cap: Annotated[float, typer.Option(help="No-return beams clear free space up to this [m].")] = 10.0,
    max_scans: Annotated[int | None, typer.Option(help="Use only the first N scans.")] = None,
    scan_topic: ScanTopic = None,
    odom_topic: OdomTopic = None,
    reference_topic: ReferenceTopic = None,
    png: Annotated[Path | None, typer.Option(help="Also draw the map with its poses here.")] = None,
    scan_match: Annotated[
        bool,
        typer.Option(
            "--scan-match", help="Correct the odometry by matching each scan against the map so far, and map with it."
        ),
    ] = False,
    odom_noise: Annotated[
        str | None,
        typer.Option(help="With --scan-match on a corrected log: TRANS,ROT relative noise added to its odometry."),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seeds --odom-noise.")] = 0,
    poses_out: Annotated[Path | None, typer.Option(help="With --scan-match: write the corrected poses (JSON).")] = None,
    allow_partial: AllowPartial = False,
) -> None:
    """Build an occupancy grid from a log with its own poses and write it as a ROS map.

    The poses are the log's reference (corrected) poses when it has them, else its odometry; with
    --scan-match, the odometry corrected by scan-to-map matching (for raw logs and bags).
    """
    from toponav.io.ros_map import save_ros_map
    from toponav.maps.log_mapping import LogMappingConfig, map_from_log

    check_seed(seed)
    for path, option in ((out, "--out"), (png, "--png"), (poses_out, "--poses-out")):
        check_output_file(path, option)
    cfg = LogMappingConfig(resolution=resolution, max_range=max_range, free_cap=free_cap)
    if (odom_noise is not None or poses_out is not None) and not scan_match:
        raise ConfigError("--odom-noise and --poses-out: only with --scan-match")
    noise = None if odom_noise is None else _floats(odom_noise, 2, "--odom-noise")
    log = _read(
        log_path,
        poses,
        max_scans,
        allow_partial,
        scan_topic=scan_topic,
        odom_topic=odom_topic,
        reference_topic=reference_topic,
    )
    if noise is not None and (log.reference is None or log.raw_odometry):
        raise ConfigError("--odom-noise: only for a corrected log (its odometry is made from the reference)")
    if not log.has_reference and not scan_match:
        console.print(
            "[yellow]warning:[/yellow] the log has no corrected poses; mapping with raw odometry "
            "(the map is only as good as the odometry; --scan-match corrects it)"
        )
    t0 = time.perf_counter()
    P = None
    with _progress() as progress:
        bar = progress.add_task(f"mapping {log.name}", total=None)

        def report(done: int, total: int) -> None:
            progress.update(bar, completed=done, total=total)

        if scan_match:
            grid, P = _scan_matched_map(log, cfg, noise, seed, report, poses_out)
        else:
            grid = map_from_log(log, cfg, progress=report)
    save_ros_map(grid, out)
    rows, cols = grid.shape
    console.print(
        f"map: [green]{out}[/green]  {cols} x {rows} cells at {grid.resolution:g} m, "
        f"{int(grid.occupied.sum())} occupied, {int(grid.free.sum())} free, from {len(log)} scans "
        f"({grid.meta['poses']} poses, {time.perf_counter() - t0:.1f} s)",
        highlight=False,
    )
    if png is not None:
        from toponav.viz.logs import plot_log_map

        if P is None:
            P = log.reference if grid.meta["poses"] == "reference" else log.odom
        plot_log_map(grid, P, png, title=f"{log.name}: map from {grid.meta['poses']} poses")
        console.print(f"picture: {png}", markup=False)


def _scan_matched_map(log, cfg, noise, seed: int, report, poses_out: Path | None):
    """The map and the poses of --scan-match; figures against the reference when the log has one."""
    from toponav.core.fileio import atomic_write_text
    from toponav.localization.log_localize import increment_noise_odometry
    from toponav.localization.scan_match_mapping import ScanMatchMappingConfig, scan_matched_poses

    odom = log.odom
    if noise is not None:
        odom = increment_noise_odometry(log.reference, noise[0], noise[1], np.random.default_rng(seed))
    res = scan_matched_poses(log.scans, odom, ScanMatchMappingConfig(mapping=cfg), progress=report)
    st = res.stats
    doc: dict = {"log": str(log.report.path), "odom_noise": None if noise is None else list(noise), **st}
    line = f"scan matching: {st['matched']} of {st['added'] - 1} matched scans accepted"
    ref = log.reference
    if ref is not None and np.all(np.isfinite(ref[0])):
        # Both start at the first reference pose only for a corrected log; align the start otherwise.
        T = compose(ref[0], inverse(odom[0]))
        for name, P in (("odometry", odom), ("scan_matched", res.poses)):
            e = np.hypot(*(compose(T, P)[:, :2] - ref[:, :2]).T)
            e = e[np.isfinite(e)]
            doc[f"{name}_error_m"] = {"median": float(np.median(e)), "p95": float(np.percentile(e, 95)),
                                      "max": float(e.max())}  # fmt: skip
        a, b = doc["odometry_error_m"], doc["scan_matched_error_m"]
        line += (
            f"; position error against the reference (start aligned): odometry median {a['median']:.2f} m, "
            f"p95 {a['p95']:.2f} m; scan-matched median {b['median']:.2f} m, p95 {b['p95']:.2f} m"
        )
    console.print(line, highlight=False)
    if poses_out is not None:
        doc["scans_records"] = [
            {"t": float(log.t[i]), "pose": res.poses[i].tolist(), "matched": bool(res.matched[i]),
             "added": bool(res.added[i])}
            for i in range(len(log))
        ]  # fmt: skip
        atomic_write_text(poses_out, json.dumps(doc, indent=1) + "\n")
        console.print(f"poses: {poses_out}", markup=False)
    return res.grid, res.poses


def _summary_table(s: dict, name: str) -> Table:
    table = Table(title=f"{name} · {'global' if s['global'] else 'tracking'} · {s['particles']} particles")
    table.add_column("figure")
    table.add_column("value", justify="right")

    def row(label: str, v, fmt: str = "{:.3f}") -> None:
        text = "-" if v is None else (fmt.format(v) if isinstance(v, float) else str(v))
        table.add_row(escape(label), text)

    row("scans", s["scans"])
    if s.get("median_error_m") is not None:
        row("median error [cm]", 100.0 * s["median_error_m"], "{:.1f}")
        row("p95 error [cm]", 100.0 * s["p95_error_m"], "{:.1f}")
        row("max error [cm]", 100.0 * s["max_error_m"], "{:.1f}")
        row("median heading error [deg]", math.degrees(s["median_error_rad"]), "{:.2f}")
    row("diverged", s["diverged"])
    row("failed", s["failed"])
    if s["global"] and "converged_error" in s:
        row(f"found (error <= {s['diverge_m']:g} m from) [s]", s["convergence_time_error_s"], "{:.1f}")
    row("fit median", s["fit_median"])
    if s["global"] or s.get("median_error_m") is None:
        row("fit converged (strict)", s["fit_converged"])
        row("convergence time [s]", s["convergence_time_s"], "{:.1f}")
        if "fit_converged_attainable" in s:
            row("fit converged (attainable)", s["fit_converged_attainable"])
            row("convergence time, attainable [s]", s["convergence_time_attainable_s"], "{:.1f}")
        row("estimate jumps", s.get("estimate_jumps"))
        row("last jump [s]", s.get("last_jump_s"), "{:.1f}")
    row("time per update [ms]", s["time_per_update_ms"], "{:.2f}")
    return table


@log_app.command("localize")
def localize_cmd(
    log_path: Annotated[Path, typer.Argument(metavar="LOG", help="CARMEN or CMU log (plain or gzip), or a ROS bag.")],
    map_path: Annotated[Path, typer.Option("--map", help="ROS map YAML, or the Wean wean.dat(.gz).")],
    json_out: Annotated[Path, typer.Option("--json", help="Write the summary and per-scan records here.")],
    odom_noise: Annotated[
        str,
        typer.Option(
            help="TRANS,ROT relative noise of each odometry increment (--odom-model increment) on corrected logs."
        ),
    ] = "0.1,0.1",
    odom_model: Annotated[
        str,
        typer.Option(
            help="How a corrected log's odometry is made: increment (length and rotation of each increment "
            "scaled, --odom-noise) | drift (errors per metre driven, --odom-drift)."
        ),
    ] = "increment",
    odom_drift: Annotated[
        str,
        typer.Option(
            help="With --odom-model drift: ALONG,LATERAL [m per sqrt(m)],HEADING [rad per sqrt(m)],"
            "ROTATION [rad per sqrt(rad)],BIAS [rad/m]."
        ),
    ] = "0.1,0.03,0.03,0.1,0.01",
    global_init: Annotated[bool, typer.Option("--global", help="Start from a uniform cloud over free space.")] = False,
    particles: Annotated[int | None, typer.Option(help="Particles (default 2000 tracking, 20000 global).")] = None,
    plot: Annotated[Path | None, typer.Option(help="Write a PNG of the run here.")] = None,
    seed: Annotated[int, typer.Option(help="Seeds the added odometry noise and the filter.")] = 0,
    poses: Annotated[Poses, typer.Option(help="Reader: is the log's pose a corrected pose?")] = "auto",
    init_pose: Annotated[str | None, typer.Option(help="X,Y,THETA start for a raw log without --global.")] = None,
    beam_model: Annotated[
        Literal["auto", "product", "amcl"],
        typer.Option(
            help="Beam model (auto: product when tracking, amcl when global).",
        ),
    ] = "auto",
    temperature: Annotated[
        float | None, typer.Option(help="Product model temperature (default 10 tracking, 30 otherwise).")
    ] = None,
    reference_log: Annotated[
        Path | None,
        typer.Option(help="Corrected log of the same run: score the estimates against it where time stamps match."),
    ] = None,
    max_scans: Annotated[int | None, typer.Option(help="Use only the first N scans.")] = None,
    scan_topic: ScanTopic = None,
    odom_topic: OdomTopic = None,
    reference_topic: ReferenceTopic = None,
    starts: Annotated[
        int | None,
        typer.Option(
            help="With --global on a corrected log: K runs, each started with no pose at a seeded "
            "random time in one of K equal parts of the log (lost-and-found figures)."
        ),
    ] = None,
    start_times: Annotated[
        str | None, typer.Option(help="With --starts: the start times T1,T2,... [s from the log's start] instead.")
    ] = None,
    kidnap: Annotated[
        bool, typer.Option("--kidnap", help="With --starts: carry the belief >= 3 m away once, mid-run.")
    ] = False,
    duration: Annotated[float, typer.Option(help="With --starts: log time [s] of each run.")] = 120.0,
    kidnap_after: Annotated[float, typer.Option(help="With --kidnap: when [s into the run] to kidnap.")] = 60.0,
    allow_partial: AllowPartial = False,
    rerun: Annotated[
        Path | None,
        typer.Option(
            "--rerun",
            metavar="OUT.rrd",
            help="Record the run (map, scans, particles, estimate, reference) as a Rerun file (needs the rerun extra).",
        ),
    ] = None,
) -> None:
    """Run MCL over a log on a map; exit 1 when the run failed (the summary's `failed`: diverged from the
    reference, or on a raw log the scans never came to fit the map).

    With --starts, the lost-and-found runs instead (global starts, and kidnaps with --kidnap); exit 0.
    """
    from toponav.core.fileio import atomic_write_text
    from toponav.localization.log_localize import LogLocalizeConfig, localize_log

    if starts is None and (start_times is not None or kidnap):
        raise ConfigError("--start-times and --kidnap: only with --starts K")
    check_seed(seed)
    check_output_file(json_out, "--json")
    check_output_file(plot, "--plot")
    check_output_file(rerun, "--rerun")
    if rerun is not None:
        if starts is not None:
            raise ConfigError("--rerun: records one run; leave out --starts")
        from toponav.eval.rerun_rec import import_rerun

        import_rerun()
    if starts is not None:
        if starts < 1:
            raise ConfigError(f"--starts: expected an integer >= 1, got {starts}")
        if not global_init:
            raise ConfigError("--starts: the runs start with no pose; add --global")
        times = None if start_times is None else _floats(start_times, starts, "--start-times")
        _lost_and_found(
            log_path,
            map_path,
            json_out,
            odom_noise,
            particles,
            plot,
            seed,
            poses,
            max_scans,
            starts,
            times,
            kidnap,
            duration,
            kidnap_after,
            allow_partial,
        )
        return
    noise = _floats(odom_noise, 2, "--odom-noise")
    from toponav.localization.log_localize import ODOMETRY_MODELS, OdometryDrift

    if odom_model not in ODOMETRY_MODELS:
        raise ConfigError(f"--odom-model: expected one of {', '.join(ODOMETRY_MODELS)}, got {odom_model!r}")
    try:
        drift = OdometryDrift(*_floats(odom_drift, 5, "--odom-drift"))
    except ConfigError as err:
        raise ConfigError(f"--odom-drift: {err}") from None
    start = None if init_pose is None else _floats(init_pose, 3, "--init-pose")
    n = particles if particles is not None else (20000 if global_init else 2000)
    if n < 1:
        raise ConfigError(f"--particles: expected an integer >= 1, got {n}")
    if not map_path.exists():
        raise MapFormatError(f"{map_path}: no such map file")
    grid = load_map(map_path)
    log = _read(
        log_path,
        poses,
        max_scans,
        allow_partial,
        scan_topic=scan_topic,
        odom_topic=odom_topic,
        reference_topic=reference_topic,
    )
    if reference_log is not None:
        if not reference_log.exists():
            raise MapFormatError(f"{reference_log}: no such log file")
        from toponav.io.logs import read_log

        other = read_log(reference_log, poses="corrected")
        log = log.with_reference_from(other)
        console.print(log.report.notes[-1])
    cfg = LogLocalizeConfig(
        particles=n,
        odom_noise=noise,
        odom_model=odom_model,
        odom_drift=drift,
        global_init=global_init,
        init_pose=start,
        beam_model=beam_model,
        temperature=temperature,
    )
    recording = None
    if rerun is not None:
        from toponav.eval.rerun_rec import LogRecorder, RerunLog

        recording = RerunLog(rerun, recording_id=f"toponav-log-{log.name}")
    try:
        with _progress() as progress:
            bar = progress.add_task(f"localizing {log.name}", total=len(log))
            result = localize_log(
                log,
                grid,
                cfg,
                seed=seed,
                progress=lambda done, total: progress.update(bar, completed=done),
                observer=None if recording is None else LogRecorder(recording, grid),
            )
    except BaseException:
        if recording is not None:
            recording.abort()
        raise
    if recording is not None:
        recording.close()
        console.print(f"rerun recording: {rerun}  (view it with: rerun {rerun})", markup=False)
    s = result.summary
    s["map"] = str(map_path)
    doc = _json_safe({"summary": s, "log_report": log.report.to_dict(), "scans": result.records()})
    atomic_write_text(json_out, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    console.print(_summary_table(s, log.name))
    console.print(f"results: {json_out}", markup=False)
    if plot is not None:
        from toponav.viz.logs import plot_localization

        if global_init:
            mode = "global"
        elif s["odometry"] == "log":
            mode = "tracking on the log's own odometry"
        else:
            mode = f"tracking, odometry noise {noise[0]:g}/{noise[1]:g}"
        plot_localization(result, grid, plot, title=f"{log.name} on {map_path.name} ({mode}, {n} particles)")
        console.print(f"plot: {plot}", markup=False)
    raise typer.Exit(1 if s["failed"] else 0)


def _lost_and_found(
    log_path: Path,
    map_path: Path,
    json_out: Path,
    odom_noise: str,
    particles: int | None,
    plot: Path | None,
    seed: int,
    poses: str,
    max_scans: int | None,
    starts: int,
    times: tuple[float, ...] | None,
    kidnap: bool,
    duration: float,
    kidnap_after: float,
    allow_partial: bool = False,
) -> None:
    """``log localize --global --starts K [--start-times ...] [--kidnap]``."""
    from dataclasses import replace

    from toponav.core.fileio import atomic_write_text
    from toponav.localization.log_relocalize import (
        LOG_RELOCALIZE,
        RelocalizeRunConfig,
        indices_at,
        log_clock,
        relocalize_run,
        start_indices,
        summarize_runs,
    )

    noise = _floats(odom_noise, 2, "--odom-noise")
    reloc = LOG_RELOCALIZE if particles is None else replace(LOG_RELOCALIZE, global_particles=particles)
    if particles is not None and particles < 1:
        raise ConfigError(f"--particles: expected an integer >= 1, got {particles}")
    cfg = RelocalizeRunConfig(
        odom_noise=noise, duration_s=duration, kidnap=kidnap, kidnap_after_s=kidnap_after, relocalize=reloc
    )
    if not map_path.exists():
        raise MapFormatError(f"{map_path}: no such map file")
    grid = load_map(map_path)
    log = _read(log_path, poses, max_scans, allow_partial)
    if log.reference is None or log.raw_odometry or not np.all(np.isfinite(log.reference)):
        raise ConfigError("--starts: needs a corrected log (a reference pose at every scan) to score against")
    clock, clock_kind = log_clock(log, cfg.nominal_speed)
    idx = indices_at(clock, times) if times is not None else start_indices(clock, starts, seed, cfg.duration_s)
    if clock_kind != "log":
        console.print(f"[yellow]note:[/yellow] the log's time stamps do not increase; its clock is the {clock_kind}")
    from toponav.localization.global_match import GlobalMatcher

    matcher = GlobalMatcher(grid) if reloc.global_match else None
    runs = []
    with _progress() as progress:
        total = 0
        bar = progress.add_task(f"{log.name}: {len(idx)} runs", total=None)
        for j, k in enumerate(idx):
            base = total

            def report(done: int, n: int, base: int = base, j_: int = j) -> None:
                progress.update(bar, completed=base + done, description=f"{log.name}: run {j_ + 1}/{len(idx)}")

            run = relocalize_run(log, grid, int(k), cfg, seed=seed, progress=report, clock=clock, matcher=matcher)
            total += run.t.size
            runs.append(run)
    pooled = summarize_runs(runs, cfg)
    pooled.update(
        log=str(log_path),
        map=str(map_path),
        seed=int(seed),
        clock=clock_kind,
        start_scans=[int(k) for k in idx],
        start_times_s=[float(clock[k]) for k in idx],
    )
    table = Table(title=f"{log.name} · {len(runs)} global starts{' + kidnap' if kidnap else ''}")
    for col in ("start [s]", "found [s]", "err after [cm]", "wrong", "conf. wrong scans", "re-seeds"):
        table.add_column(col, justify="right")
    if kidnap:
        for col in ("noticed", "recovered [s]"):
            table.add_column(col, justify="right")
    for run in runs:
        s = run.summary
        row = [
            f"{s['start_time_s']:.1f}",
            "-" if s["time_to_found_s"] is None else f"{s['time_to_found_s']:.1f}",
            "-" if s["error_after_found_median_m"] is None else f"{100 * s['error_after_found_median_m']:.1f}",
            "yes" if s["wrong_convergence"] else "no",
            str(s["confidently_wrong_scans"]),
            f"{s['reseeds_local']}+{s['reseeds_global']}",
        ]
        if kidnap:
            row += [
                "yes" if s["kidnap_noticed"] else "no",
                "-" if s["time_to_recover_s"] is None else f"{s['time_to_recover_s']:.1f}",
            ]
        table.add_row(*row)
    console.print(table)

    def pct(v) -> str:
        return "-" if v is None else f"{100 * v:.1f} %"

    def sec(v) -> str:
        return "-" if v is None else f"{v:.1f} s"

    line = (
        f"found {pct(pooled['found_rate'])} (within {cfg.deadline_s:g} s: {pct(pooled['found_in_time_rate'])}), "
        f"median time to found {sec(pooled['median_time_to_found_s'])}, wrong convergences "
        f"{pooled['wrong_convergences']}, confidently wrong {pct(pooled['confidently_wrong_share'])} of scans"
    )
    if kidnap:
        line += (
            f"; kidnaps recovered {pct(pooled['kidnap_recovered_rate'])} (within {cfg.deadline_s:g} s: "
            f"{pct(pooled['kidnap_recovered_in_time_rate'])}), noticed within {cfg.notice_s:g} s "
            f"{pct(pooled['kidnap_noticed_rate'])}"
        )
    console.print(line, highlight=False)
    doc = _json_safe(
        {
            "summary": pooled,
            "log_report": log.report.to_dict(),
            "runs": [{"summary": r.summary, "events": r.events, "scans": r.records()} for r in runs],
        }
    )
    atomic_write_text(json_out, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    console.print(f"results: {json_out}", markup=False)
    if plot is not None:
        from toponav.viz.logs import plot_relocalize_run

        pick = next((r for r in runs if r.kidnap_scan is not None), runs[0])
        plot_relocalize_run(
            pick,
            plot,
            title=f"{log.name}: global start at {pick.summary['start_time_s']:.0f} s"
            + (", kidnap" if pick.kidnap_scan is not None else ""),
        )
        console.print(f"plot: {plot}", markup=False)
