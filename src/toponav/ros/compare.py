"""The closed loop over ROS against the in-process runner: same scenario, same seeds, two processes.

:func:`ros_trial` starts ``toponav ros node`` and ``toponav ros sim --lockstep
--tasks`` as two processes on one ROS domain (discovery kept on this host),
lets the simulator referee the scenario's tasks and returns its records and
the node's figures (latency, input errors). :func:`compare` runs that and
:func:`toponav.eval.runner.run_trial` for each seed. No rclpy import here:
the two sides are separate programs talking over DDS.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from toponav.core.errors import ToponavError
from toponav.io.ros_map import load_ros_map
from toponav.sim.worlds import world_path

DEFAULT_TASKS = ("office-101", "storage-1")
LIDAR_METHODS = ("metric", "topometric", "sketch")


def ros_env(domain_id: int) -> dict[str, str]:
    """The environment of a ROS process on ``domain_id`` that discovers peers on this host only."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    return env


def write_scenarios(
    out: Path, methods: Sequence[str] = LIDAR_METHODS, tasks: Sequence[str] = DEFAULT_TASKS,
    time_per_task_s: float = 120.0,
) -> dict[str, Path]:  # fmt: skip
    """One office-loop scenario per method (its own prior kind), each starting in the lobby.

    ``metric``: the world grid as the prior; ``topometric``: the floor plan (no
    furniture); ``sketch``: a synthesised fair sketch (seed 3) of the plan.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    d = world_path("office-loop")
    # World frame = plan frame in the bundled world: one position per place serves both.
    known = yaml.safe_load((d / "places.yaml").read_text())["places"]
    unknown = sorted(set(tasks) - set(known))
    if unknown:
        raise ToponavError(
            f"tasks: unknown office-loop place(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    places = {n: tuple(known[n]) for n in sorted({"lobby", *tasks})}
    robot = {"radius": 0.25, "max_speed": 0.6, "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0}}
    paths: dict[str, Path] = {}
    for method in methods:
        if method == "sketch":
            from toponav.sim.sketch_synth import synthesize_sketch, write_sketch_scenario

            sk = synthesize_sketch(load_ros_map(d / "world.yaml"), "fair", 3, walls=load_ros_map(d / "plan.yaml"))
            paths[method] = write_sketch_scenario(
                out / "sketch", sk, world_yaml=d / "world.yaml", places=places, start="lobby", tasks=list(tasks),
                trials=1, name="office-loop-sketch",
                extra={"robot": {**robot, "max_speed": 0.5}, "limits": {"time_per_task_s": time_per_task_s},
                       "success_radius": 1.0},
            )  # fmt: skip
            continue
        prior = {"kind": "grid", "map": str(d / "world.yaml")}
        if method == "topometric":
            prior = {"kind": "floorplan", "map": str(d / "plan.yaml")}
        doc = {
            "name": f"office-loop-{method}",
            "world": {"map": str(d / "world.yaml")},
            "prior": prior,
            "places": {n: {"prior": list(xy), "world": list(xy)} for n, xy in places.items()},
            "start": {"place": "lobby", "theta": 0.0},
            "tasks": list(tasks),
            "method": method,
            "robot": robot,
            "trials": 1,
            "limits": {"time_per_task_s": time_per_task_s},
            "success_radius": 0.5,
        }
        p = out / f"{method}.yaml"
        p.write_text(yaml.safe_dump(doc, sort_keys=False))
        paths[method] = p
    return paths


def _toponav(*args: str) -> list[str]:
    return [sys.executable, "-m", "toponav", *args]


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def ros_trial(
    scenario: Path,
    seed: int,
    *,
    domain_id: int,
    goals: str = "name",
    timeout_s: float = 600.0,
    node_args: Sequence[str] = (),
    workdir: Path | None = None,
    lockstep: bool = True,
    real_time_factor: float = 1.0,
) -> dict[str, Any]:
    """Run ``scenario``'s tasks with ``seed`` over ROS (node and simulator as two processes), in lockstep
    or free running at ``real_time_factor``.

    Returns ``{"records", "node", "sim_rc", "wall_s"}``: the referee's records,
    the node's ``--stats`` figures, the simulator's exit code and the wall time.

    Raises
    ------
    ToponavError
        When a side fails to start or the run exceeds ``timeout_s``; the message
        carries the end of both sides' output.
    """
    env = ros_env(domain_id)
    tmp = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="toponav-ros-"))
    tmp.mkdir(parents=True, exist_ok=True)
    stats, res = tmp / f"node-{seed}.json", tmp / f"results-{seed}.json"
    node_log, sim_log = (tmp / f"node-{seed}.log").open("w+"), (tmp / f"sim-{seed}.log").open("w+")
    node = subprocess.Popen(
        _toponav("ros", "node", "--scenario", str(scenario), "--seed", str(seed), "--stats", str(stats), *node_args),
        env=env, stdout=node_log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    timing = ["--lockstep"] if lockstep else ["--real-time-factor", str(real_time_factor)]
    t0 = time.monotonic()
    try:
        sim = subprocess.run(
            _toponav("ros", "sim", str(scenario), *timing, "--tasks", "--seed", str(seed), "--goals", goals,
                     "--json", str(res), "--wait-node", str(min(timeout_s, 300.0))),
            env=env, stdout=sim_log, stderr=subprocess.STDOUT, timeout=timeout_s,
        )  # fmt: skip
        sim_rc = sim.returncode
    except subprocess.TimeoutExpired:
        sim_rc = None
    finally:
        wall = time.monotonic() - t0
        _stop(node)
    node_log.seek(0)
    sim_log.seek(0)
    tails = f"node: {node_log.read()[-1500:]!r}; sim: {sim_log.read()[-1500:]!r}"
    node_log.close()
    sim_log.close()
    if sim_rc is None:
        raise ToponavError(f"{scenario}: the ROS run of seed {seed} took over {timeout_s:.0f} s ({tails})")
    if sim_rc not in (0, 1) or not res.exists():
        raise ToponavError(f"{scenario}: `toponav ros sim` exited {sim_rc} ({tails})")
    doc = json.loads(res.read_text())
    node_doc = json.loads(stats.read_text()) if stats.exists() else {}
    return {"records": doc["records"], "node": node_doc, "sim_rc": sim_rc, "wall_s": round(wall, 3), "results": doc}


def compare(
    scenarios: dict[str, Path], seeds: Sequence[int], *, domain_id: int, goals: str = "name", progress=None
) -> dict[str, Any]:
    """Success per method and seed, in process and over ROS; ``progress(str)`` is told each run."""
    from toponav.eval.runner import run_trial
    from toponav.eval.scenario import load_scenario

    rows = []
    for method, path in scenarios.items():
        sc = load_scenario(path)
        for seed in seeds:
            t = time.monotonic()
            local = run_trial(sc, seed).records
            t_local = time.monotonic() - t
            ros = ros_trial(path, seed, domain_id=domain_id, goals=goals)
            row = {
                "method": method,
                "seed": int(seed),
                "tasks": len(local),
                "in_process": sum(bool(r["success"]) for r in local),
                "ros": sum(bool(r["success"]) for r in ros["records"]),
                "in_process_reasons": [r["reason"] for r in local],
                "ros_reasons": [r["reason"] for r in ros["records"]],
                "time_s_in_process": [r["time_s"] for r in local],
                "time_s_ros": [r["time_s"] for r in ros["records"]],
                "wall_s_in_process": round(t_local, 3),
                "wall_s_ros": ros["wall_s"],
                "latency": ros["node"].get("latency"),
                "input_errors": ros["node"].get("input_errors"),
            }
            rows.append(row)
            if progress is not None:
                progress(
                    f"{method} seed {seed}: in process {row['in_process']}/{row['tasks']}, over ROS "
                    f"{row['ros']}/{row['tasks']} (wall {row['wall_s_ros']:.1f} s)"
                )
    per_method = {}
    for method in scenarios:
        mine = [r for r in rows if r["method"] == method]
        a, b = sum(r["in_process"] for r in mine), sum(r["ros"] for r in mine)
        per_method[method] = {
            "tasks": sum(r["tasks"] for r in mine), "in_process": a, "ros": b, "within_one_task": abs(a - b) <= 1,
        }  # fmt: skip
    return {"seeds": list(map(int, seeds)), "rows": rows, "per_method": per_method}
