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
        run = teach(World(sc.world), robot, places, names, make_rng(seed), lighting=LIGHTINGS[lighting],
                    config=TeacherConfig(camera_every=camera_every),
                    meta={"scenario": str(scenario), "lighting": lighting, "seed": seed})  # fmt: skip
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
    run = read_teach_bag(bag, image_topic=image_topic, odom_topic=odom_topic, names_topic=names_topic,
                         reference_topic=reference_topic)  # fmt: skip
    if len(run.place_names()) < 2:
        console.print(f"[yellow]warning[/]: only {len(run.place_names())} place name(s) in the bag; a place graph needs two")
    save_teach_run(run, out)
    console.print(_summary(run, out))
