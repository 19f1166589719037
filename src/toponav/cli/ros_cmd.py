"""``toponav ros ...``: a method as a ROS 2 node, the simulator as a ROS 2 robot, recording bags.

::

    toponav ros node --scenario SCENARIO                     method, prior, places, params from a scenario
    toponav ros node --method M --prior-kind K --map MAP.yaml [--places P.yaml] [--params F.yaml]
    toponav ros sim SCENARIO [--real-time-factor F | --lockstep] [--tasks [--json OUT]]
    toponav ros record OUT [--topic T ...] [--duration S]

Each takes ROS arguments after ``--ros-args`` (``-p use_sim_time:=true``,
``-p params.particles:=500``, ``--params-file f.yaml``, ``-r /scan:=/base_scan``).
Needs the ``ros`` extra (docs/ros.md).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from toponav.cli.outputs import check_output_dir, check_output_file, check_seed
from toponav.core.errors import ToponavError

ros_app = typer.Typer(
    help="ROS 2: run a method as a node, the simulator as a robot, record bags (needs toponav[ros]).",
    no_args_is_help=True,
)
console = Console()
ROS_CONTEXT = {"allow_extra_args": True, "ignore_unknown_options": True}


def _ros_args(ctx: typer.Context) -> list[str]:
    extra = list(ctx.args)
    if extra and extra[0] != "--ros-args":
        raise ToponavError(f"unknown option or argument {extra[0]!r} (ROS arguments go after --ros-args)")
    return extra


def _session(ros_args: list[str]):
    from toponav.ros import session

    return session(ros_args)


@ros_app.command("node", context_settings=ROS_CONTEXT)
def node_cmd(
    ctx: typer.Context,
    scenario: Annotated[
        Path | None, typer.Option(help="Scenario YAML: method, prior, places, robot, start, params.")
    ] = None,
    method: Annotated[str | None, typer.Option(help="Navigation method (without --scenario).")] = None,
    prior_kind: Annotated[
        str | None, typer.Option(help="floorplan | sketch | grid | teach (without --scenario).")
    ] = None,
    map_path: Annotated[
        Path | None, typer.Option("--map", help="ROS map YAML of the prior (without --scenario).")
    ] = None,
    places: Annotated[
        Path | None, typer.Option(help="YAML of named places: places: {name: [x, y]} [m, map frame].")
    ] = None,
    params: Annotated[Path | None, typer.Option(help="YAML of method parameters, over the scenario's.")] = None,
    robot: Annotated[Path | None, typer.Option(help="YAML robot description (a scenario's robot: block).")] = None,
    start: Annotated[str | None, typer.Option(help="Start pose X,Y,THETA [m, m, rad] in the map frame.")] = None,
    start_place: Annotated[str | None, typer.Option(help="Start at this named place (heading 0).")] = None,
    topomap: Annotated[Path | None, typer.Option(help="A topometric map JSON for the topometric method.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the navigator's random stream (as a trial's seed).")] = 0,
    reliable_scans: Annotated[
        bool, typer.Option("--reliable-scans", help="Subscribe /scan reliable instead of sensor-data QoS.")
    ] = False,
    stats: Annotated[
        Path | None, typer.Option(help="On exit, write latency and input-error figures (JSON) here.")
    ] = None,
) -> None:
    """Run a navigation method as a ROS 2 node: /scan + /odom in, /cmd_vel, pose, path, status out.

    Goals: a place name on /toponav/goal (std_msgs/String) or a pose on /goal_pose. Stop with Ctrl-C.
    """
    from toponav.ros.setup import setup_from_files, setup_from_scenario

    ros_args = _ros_args(ctx)
    check_seed(seed)
    check_output_file(stats, "--stats")
    if scenario is not None:
        given = [n for n, v in (("--method", method), ("--prior-kind", prior_kind), ("--map", map_path),
                                ("--places", places), ("--robot", robot), ("--start", start),
                                ("--start-place", start_place), ("--topomap", topomap)) if v is not None]  # fmt: skip
        if given:
            raise ToponavError(f"--scenario gives the method, prior and start: leave out {', '.join(given)}")
        from toponav.ros.setup import read_params_file

        setup = setup_from_scenario(scenario, seed, read_params_file(params) if params is not None else None)
    else:
        missing = [n for n, v in (("--method", method), ("--prior-kind", prior_kind), ("--map", map_path)) if v is None]
        if missing:
            raise ToponavError(f"give --scenario, or {', '.join(missing)}")
        setup = setup_from_files(
            method=method, prior_kind=prior_kind, map_path=map_path, places_path=places, params_path=params,
            robot_path=robot, start=start, start_place=start_place, topomap=topomap, seed=seed,
        )  # fmt: skip
    with _session(ros_args):
        if setup.scenario is not None:
            from toponav.eval.runner import warm_up

            warm_up(setup.scenario)  # compile the numba kernels before the robot's first scan
        from toponav.ros.node import NavigatorNode, spin_node

        node = NavigatorNode(setup, scan_reliable=reliable_scans or None)
        node.get_logger().info(
            f"method {setup.method} on a {setup.prior.kind} prior ({setup.source}), "
            f"{len(setup.prior.places)} places; waiting for /scan and /odom"
        )
        try:
            spin_node(node)
        finally:
            doc = node.stats()
            lat = doc["latency"]
            if lat["n"]:
                console.print(
                    f"{doc['steps']} steps · scan -> /cmd_vel median {lat['median_ms']:.2f} ms, "
                    f"p99 {lat['p99_ms']:.2f} ms · input errors {node.counters.total()}",
                    markup=False, highlight=False,
                )  # fmt: skip
            if stats is not None:
                from toponav.core.fileio import atomic_write_text

                atomic_write_text(stats, json.dumps(doc, indent=1) + "\n")
            node.destroy_node()


@ros_app.command("sim", context_settings=ROS_CONTEXT)
def sim_cmd(
    ctx: typer.Context,
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML: the world, the robot and its start.")],
    real_time_factor: Annotated[
        float, typer.Option(help="Free running: simulated seconds per wall second (> 0).")
    ] = 1.0,
    lockstep: Annotated[
        bool,
        typer.Option("--lockstep", help="Wait for the node's answer to each scan before stepping (deterministic)."),
    ] = False,
    tasks: Annotated[
        bool, typer.Option("--tasks", help="Referee: send the scenario's tasks as goals and score them with the truth.")
    ] = False,
    goals: Annotated[str, typer.Option(help="With --tasks: send goals by place `name` or as a `pose`.")] = "name",
    seed: Annotated[int, typer.Option(help="Seed of the simulator's random stream (as a trial's seed).")] = 0,
    json_out: Annotated[Path | None, typer.Option("--json", help="With --tasks: write the results JSON here.")] = None,
    duration: Annotated[
        float | None, typer.Option(help="Without --tasks: stop after this much simulated time [s].")
    ] = None,
    wait_node: Annotated[
        float, typer.Option(help="Lockstep or --tasks: wait this long [s] for a node to appear.")
    ] = 120.0,
) -> None:
    """The simulator as a ROS 2 robot: /clock, /odom, /scan, /camera/image, /ground_truth out, /cmd_vel in.

    With --tasks it also referees the scenario's tasks (exit 1 unless all succeed).
    """
    from toponav.eval.scenario import load_scenario

    ros_args = _ros_args(ctx)
    check_seed(seed)
    check_output_file(json_out, "--json")
    if goals not in ("name", "pose"):
        raise ToponavError(f"--goals: expected name or pose, got {goals!r}")
    if json_out is not None and not tasks:
        raise ToponavError("--json: only with --tasks (the referee writes the results)")
    if not lockstep and not real_time_factor > 0:
        raise ToponavError(f"--real-time-factor: expected > 0, got {real_time_factor}")
    if duration is not None and not duration > 0:
        raise ToponavError(f"--duration: expected > 0 [s], got {duration}")
    if not wait_node > 0:
        raise ToponavError(f"--wait-node: expected > 0 [s], got {wait_node}")
    sc = load_scenario(scenario)
    with _session(ros_args):
        from toponav.ros.sim_node import Driver, SimRobotNode, results_document, run_free, run_tasks

        node = SimRobotNode(sc, seed)
        driver = Driver(node, lockstep=lockstep, real_time_factor=real_time_factor)
        mode = "lockstep" if lockstep else f"real-time factor {real_time_factor:g}"
        console.print(f"{sc.name}: robot up ({mode}), seed {seed}", markup=False, highlight=False)
        try:
            if not tasks:
                try:
                    if lockstep:
                        driver.wait_for_node(wait_node, None)
                    run_free(driver, duration)
                except KeyboardInterrupt:
                    pass  # Ctrl-C (or SIGTERM) is how a free-running robot stops
                sim = node.sim
                console.print(f"stopped at t = {sim.t:.1f} s after {sim.distance_travelled:.1f} m, "
                              f"{sim.collision_count} collisions", markup=False, highlight=False)  # fmt: skip
                return
            driver.wait_for_node(wait_node, goals)
            t0 = time.monotonic()

            def done(rec) -> None:
                mark = "ok" if rec["success"] else f"failed ({rec['reason']})"
                console.print(f"  task {rec['task']} {rec['from']} -> {rec['goal']}: {mark}, {rec['time_s']:.1f} s",
                              markup=False, highlight=False)  # fmt: skip

            records = run_tasks(driver, goals_by=goals, seed=seed, on_task=done)
            wall = time.monotonic() - t0
            extra = {
                "lockstep": lockstep, "real_time_factor": None if lockstep else real_time_factor, "goals_by": goals,
                "wall_s": round(wall, 3), "resends": driver.resends, "round_trip": driver.round_trip.summary(),
            }  # fmt: skip
            doc = results_document(sc, seed, records, extra)
            table = Table(title=f"{sc.name} · method {sc.method} over ROS · seed {seed}")
            for col in ("task", "goal", "success", "time [s]", "reason"):
                table.add_column(escape(col))
            for r in records:
                table.add_row(
                    str(r["task"]), r["goal"], "yes" if r["success"] else "no", f"{r['time_s']:.1f}", r["reason"]
                )
            console.print(table)
            if json_out is not None:
                from toponav.core.fileio import atomic_write_text

                atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
                console.print(f"results: {escape(str(json_out))}")
            ok = all(r["success"] for r in records)
        finally:
            driver.close()
            node.destroy_node()
    raise typer.Exit(0 if ok else 1)


@ros_app.command("goal", context_settings=ROS_CONTEXT)
def goal_cmd(
    ctx: typer.Context,
    place: Annotated[str | None, typer.Argument(help="A place name (sent on /toponav/goal).")] = None,
    pose: Annotated[str | None, typer.Option(help="X,Y[,THETA] in the map frame instead (sent on /goal_pose).")] = None,
    wait: Annotated[float, typer.Option(help="Wait this long [s] for the node to take the goal.")] = 15.0,
) -> None:
    """Send a goal to a running node and print its answer (exit 1 when it refuses the goal)."""
    ros_args = _ros_args(ctx)
    if (place is None) == (pose is None):
        raise ToponavError("give a PLACE name or --pose X,Y (not both)")
    xy = None
    if pose is not None:
        try:
            xy = [float(v) for v in pose.split(",")]
        except ValueError:
            xy = []
        if len(xy) not in (2, 3):
            raise ToponavError(f"--pose: expected X,Y or X,Y,THETA [m, m, rad], got {pose!r}")
    if not wait > 0:
        raise ToponavError(f"--wait: expected > 0 [s], got {wait}")
    with _session(ros_args):
        from toponav.ros.goal import send_goal

        status = send_goal(place, xy, wait)
    typer.echo(json.dumps(status))
    refused = "rejected" in str(status.get("note", ""))
    raise typer.Exit(1 if refused else 0)


@ros_app.command("record", context_settings=ROS_CONTEXT)
def record_cmd(
    ctx: typer.Context,
    out: Annotated[Path, typer.Argument(help="The bag to write (a new folder).")],
    topic: Annotated[
        list[str] | None,
        typer.Option(
            "--topic",
            help="A topic to record (repeat); default: /scan /odom /ground_truth /toponav/pose "
            "/toponav/status /cmd_vel.",
        ),
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Stop after this many wall seconds (default: Ctrl-C).")] = None,
    storage: Annotated[str, typer.Option(help="sqlite3 or mcap.")] = "sqlite3",
    wait_topics: Annotated[float, typer.Option(help="Wait this long [s] for every topic to appear.")] = 30.0,
) -> None:
    """Record topics into a ROS 2 bag that `toponav log localize` and `ros2 bag` read."""
    ros_args = _ros_args(ctx)
    if duration is not None and not duration > 0:
        raise ToponavError(f"--duration: expected > 0 [s], got {duration}")
    if storage not in ("sqlite3", "mcap"):
        raise ToponavError(f"--storage: expected sqlite3 or mcap, got {storage!r}")
    if out.exists():
        raise ToponavError(f"{out}: already exists; a bag is a new folder")
    if out.suffix.lower() in (".bag", ".db3", ".mcap"):
        raise ToponavError(
            f"{out}: a ROS 2 bag is a folder: name it without {out.suffix} (readers take a .bag for ROS 1)"
        )
    if not out.absolute().parent.is_dir():
        raise ToponavError(f"{out}: folder {out.absolute().parent} does not exist")
    check_output_dir(out.absolute().parent, "OUT")
    with _session(ros_args):
        from toponav.ros.record import DEFAULT_TOPICS, BagRecorder, record_until

        rec = BagRecorder(out, list(topic) if topic else list(DEFAULT_TOPICS), storage=storage)
        try:
            missing = rec.subscribe_when_seen(wait_topics)
            if missing:
                rec.get_logger().warning(f"not published within {wait_topics:g} s, not recorded: {', '.join(missing)}")
            console.print(f"recording {', '.join(sorted(rec.counts)) or 'nothing'} into {out}", markup=False,
                          highlight=False)  # fmt: skip
            record_until(rec, duration)
        finally:
            path = rec.close()
            rec.destroy_node()
        counts = ", ".join(f"{t} {n}" for t, n in sorted(rec.counts.items()))
        console.print(f"bag: {path} ({counts or 'no messages'})", markup=False, highlight=False)
