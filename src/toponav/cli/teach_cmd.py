"""``toponav teach`` and ``toponav teach-import``: make teach runs.

::

    toponav teach SCENARIO --route A,B,C [--lighting nominal] -o DIR [--seed 0] [--camera-every 2]
    toponav teach-import BAG -o DIR [--image-topic T] [--odom-topic T] [--names-topic T] [--reference-topic T]

``teach`` has the scripted teacher drive the scenario's robot (with its
camera, or the default 512 x 128 panorama) through the named places in the
scenario's world (A* on the true world, speed changes, a small wobble) and
type each name within 0.3 m of its place; ``teach-import`` converts a ROS bag
(an image topic, odometry and a ``std_msgs/String`` names topic). Both write
a teach-run folder (``teach.json``, ``frames/*.png``) that scenarios use as
``prior: {kind: teach, run: DIR}``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from toponav.cli.outputs import check_output_dir, check_seed
from toponav.core.errors import ToponavError

console = Console()


def _summary(run, dest: Path) -> Table:
    table = Table(title=f"teach run {escape(str(dest))}")
    for col in ("frame", "time [s]", "place", "off the place [m]"):
        table.add_column(escape(col), justify="left" if col == "place" else "right")
    pw = run.meta.get("places_world", {})
    for e in run.places():
        off = ""
        if run.truth is not None and e.value in pw:
            off = f"{float(np.hypot(*(run.truth[e.frame, :2] - np.asarray(pw[e.value])))):.2f}"
        table.add_row(str(e.frame), f"{e.t:.1f}", escape(e.value), off)
    length = float(run.odometry_travel()[-1])
    table.caption = f"{len(run)} frames · {run.t[-1] - run.t[0]:.0f} s · {length:.1f} m of odometry"
    return table


def teach_cmd(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML: its world, robot and places (world positions).")],
    route: Annotated[str, typer.Option(help="Places to drive through, in order, comma-separated (A,B,C).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The teach-run folder to write.")],
    lighting: Annotated[str, typer.Option(help="Light while teaching: nominal (night), daylight or dim.")] = "nominal",
    seed: Annotated[int, typer.Option(help="Seed of the teacher's speeds, wobble and sensor noise (>= 0).")] = 0,
    camera_every: Annotated[int, typer.Option(help="A frame every this many 0.1 s steps (>= 1).")] = 2,
) -> None:
    """Drive a route of named places with the scripted teacher and save the teach run."""
    from toponav.core.rng import make_rng
    from toponav.core.types import CameraSpec
    from toponav.eval.scenario import load_scenario
    from toponav.io.teach_run import save_teach_run
    from toponav.sim.camera import LIGHTINGS
    from toponav.sim.teacher import TeacherConfig, teach
    from toponav.sim.world import World

    check_seed(seed)
    check_output_dir(out, "--out")
    if camera_every < 1:
        raise ToponavError(f"--camera-every: expected >= 1, got {camera_every}")
    if lighting not in LIGHTINGS:
        raise ToponavError(f"--lighting: unknown lighting {lighting!r}; known: {', '.join(LIGHTINGS)}")
    names = [n.strip() for n in route.split(",") if n.strip()]
    sc = load_scenario(scenario)
    robot = sc.robot if sc.robot.camera is not None else _with_camera(sc.robot, CameraSpec())
    places = {n: p.world for n, p in sc.places.items()}
    with console.status(f"teaching {len(names)} places..."):
        run = teach(
            World(sc.world),
            robot,
            places,
            names,
            make_rng(seed),
            lighting=LIGHTINGS[lighting],
            config=TeacherConfig(camera_every=camera_every),
            meta={"scenario": str(scenario), "lighting": lighting, "seed": seed},
        )
        save_teach_run(run, out)
    console.print(_summary(run, out))


def _with_camera(robot, camera):
    from dataclasses import replace

    return replace(robot, camera=camera)


def teach_import_cmd(
    bag: Annotated[Path, typer.Argument(help="ROS 1 .bag, or a ROS 2 bag folder / .db3 / .mcap.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The teach-run folder to write.")],
    image_topic: Annotated[str | None, typer.Option(help="sensor_msgs/Image or CompressedImage topic.")] = None,
    odom_topic: Annotated[str | None, typer.Option(help="nav_msgs/Odometry topic.")] = None,
    names_topic: Annotated[str | None, typer.Option(help="std_msgs/String topic of typed place names.")] = None,
    reference_topic: Annotated[str | None, typer.Option(help="Optional true-pose topic, kept for scoring.")] = None,
) -> None:
    """Convert a teach drive recorded in a ROS bag into a teach-run folder."""
    from toponav.io.teach_bag import read_teach_bag
    from toponav.io.teach_run import save_teach_run

    check_output_dir(out, "--out")
    run = read_teach_bag(
        bag, image_topic=image_topic, odom_topic=odom_topic, names_topic=names_topic, reference_topic=reference_topic
    )
    if len(run.place_names()) < 2:
        console.print(
            f"[yellow]warning[/]: only {len(run.place_names())} place name(s) in the bag; a place graph needs two"
        )
    save_teach_run(run, out)
    console.print(_summary(run, out))


def teach_bench_table(doc: dict) -> Table:
    table = Table(title=f"bench teach · {doc['world']} · {doc['trials']} trials per mission")
    for col in (
        "method",
        "condition",
        "missions",
        "success",
        "max dev. p90 [m]",
        "segments <= 25 cm",
        "collisions",
        "LOST",
        "recovered",
    ):
        table.add_column(escape(col), justify="left" if col in ("method", "condition") else "right")
    for r in doc["results"]:
        p90 = "-" if r["max_deviation_m_p90"] is None else f"{r['max_deviation_m_p90']:.2f}"
        within = "-" if r["segments_within_25cm"] is None else f"{100 * r['segments_within_25cm']:.0f} %"
        table.add_row(
            r["method"],
            r["condition"],
            str(r["missions"]),
            f"{100 * r['success_rate']:.0f} %",
            p90,
            within,
            str(r["collisions"]),
            str(r["lost_events"]),
            str(r["recoveries"]),
        )
    return table


def bench_teach_cmd(
    trials: Annotated[int, typer.Option(help="Trials (seeds) per mission, method and condition.")] = 10,
    pairs: Annotated[str, typer.Option(help="Named pairs sampled besides the paper's 3 missions, or 'all'.")] = "6",
    methods: Annotated[str, typer.Option(help="Comma-separated methods: place-graph, metric.")] = "place-graph,metric",
    conditions: Annotated[
        str, typer.Option(help="Comma-separated: same-light, daylight, offset-start, people.")
    ] = "same-light,daylight,offset-start,people",
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the world, teach run, figures and JSON.")] = Path(
        "toponav-bench-teach"
    ),
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="Smoke size: 1 trial of the paper's 3 missions.")] = False,
) -> None:
    """The visual path-control paper's experiment: teach a tour at night, repeat missions under four conditions."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.cli.outputs import check_output_file
    from toponav.core.fileio import atomic_write_text
    from toponav.eval.runner import default_workers
    from toponav.eval.teach_bench import CONDITIONS, METHODS, missions, run_bench
    from toponav.navigation import NAVIGATORS

    check_output_dir(out, "--out")
    check_output_file(json_out, "--json")
    ms = tuple(m.strip() for m in methods.split(",") if m.strip())
    cs = tuple(c.strip() for c in conditions.split(",") if c.strip())
    for m in ms:
        if m not in METHODS or m not in NAVIGATORS:
            raise ToponavError(f"--methods: unknown method {m!r}; expected {', '.join(METHODS)}")
    for c in cs:
        if c not in CONDITIONS:
            raise ToponavError(f"--conditions: unknown condition {c!r}; expected {', '.join(CONDITIONS)}")
    if trials < 1:
        raise ToponavError(f"--trials: expected >= 1, got {trials}")
    if pairs != "all" and not (pairs.isdigit()):
        raise ToponavError(f"--pairs: expected a number >= 0 or 'all', got {pairs!r}")
    n_pairs: int | str = "all" if pairs == "all" else int(pairs)
    if quick:
        trials, n_pairs = 1, 0
    if workers is not None and workers < 1:
        raise ToponavError(f"--workers: expected >= 1, got {workers}")
    total = len(ms) * len(cs) * len(missions(n_pairs)) * trials
    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=console
    ) as progress:
        bar = progress.add_task("bench teach", total=total)
        doc = run_bench(
            out,
            trials=trials,
            pairs=n_pairs,
            methods=ms,
            conditions=cs,
            workers=workers or default_workers(),
            progress=lambda s: progress.console.print(s),
            on_record=lambda r: progress.advance(bar),
        )
    from toponav.viz.teach import plot_teach_bench

    figs = plot_teach_bench(doc, out)
    console.print(teach_bench_table(doc))
    if json_out is not None:
        import json

        atomic_write_text(json_out, json.dumps({k: doc[k] for k in doc if k != "trajectories"}, indent=1))
        console.print(f"results: {escape(str(json_out))}")
    console.print(f"figures: {', '.join(escape(str(f)) for f in figs)}")
