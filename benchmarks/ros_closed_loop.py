"""The closed loop over ROS 2 against the in-process runner: each lidar method, office-loop, several seeds.

    python benchmarks/ros_closed_loop.py [--methods metric,topometric,sketch] [--seeds 0,1,2]
        [--tasks office-101,storage-1] [--goals name|pose] [--domain-id 142] [--json OUT]

For each method and seed: the scenario's tasks in process
(``toponav.eval.runner.run_trial``), then over ROS: ``toponav ros node`` and
``toponav ros sim --lockstep --tasks`` as two processes on one ROS domain,
discovery on this host only. Prints the successes of both per method (the
issue's bar: within one task of each other) and the node's latency. Needs the
``ros`` extra.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

from toponav.ros import require_rclpy
from toponav.ros.compare import DEFAULT_TASKS, LIDAR_METHODS, compare, write_scenarios


@contextmanager
def float32_scans():
    """In process, scans as a LaserScan message carries them: float32 ranges, angles from
    angle_min + i * angle_increment (float32), for the wire-rounding control column."""
    from toponav.sim.lidar import LidarSim

    original = LidarSim.scan

    def scan(self, T_world_base):
        s = original(self, T_world_base)
        a = s.angles
        inc = np.float32((a[-1] - a[0]) / (len(a) - 1)) if len(a) > 1 else np.float32(0.0)
        angles = np.float64(np.float32(a[0])) + np.float64(inc) * np.arange(len(a))
        return replace(s, ranges=s.ranges.astype(np.float32).astype(np.float64), angles=angles)

    LidarSim.scan = scan
    try:
        yield
    finally:
        LidarSim.scan = original


def wire_control(scenarios, seeds) -> dict:
    """Successes in process with wire-rounded scans, per method and seed."""
    from toponav.eval.runner import run_trial
    from toponav.eval.scenario import load_scenario

    out = {}
    with float32_scans():
        for method, path in scenarios.items():
            sc = load_scenario(path)
            out[method] = {int(s): sum(bool(r["success"]) for r in run_trial(sc, s).records) for s in seeds}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=",".join(LIDAR_METHODS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--tasks", default=",".join(DEFAULT_TASKS))
    ap.add_argument("--goals", default="name", choices=("name", "pose"))
    ap.add_argument("--domain-id", type=int, default=142)
    ap.add_argument("--time-per-task", type=float, default=120.0, help="time limit of each task [s]")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument(
        "--wire-control",
        action="store_true",
        help="also run in process with float32 scans (what the wire does to them)",
    )
    args = ap.parse_args()
    require_rclpy()
    methods = [m for m in args.methods.split(",") if m]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    tasks = [t for t in args.tasks.split(",") if t]
    with tempfile.TemporaryDirectory(prefix="toponav-ros-bench-") as tmp:
        scenarios = write_scenarios(Path(tmp), methods, tasks, args.time_per_task)
        doc = compare(scenarios, seeds, domain_id=args.domain_id, goals=args.goals, progress=print)
        if args.wire_control:
            doc["wire_control"] = wire_control(scenarios, seeds)
    doc["tasks"] = tasks
    doc["machine"] = {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()}
    print()
    wc = doc.get("wire_control")
    print(
        "| method | tasks | in process | over ROS | within one task |"
        + (" in process, float32 scans |" if wc else "")
        + " node latency median / p99 [ms] |"
    )
    print("|---|---|---|---|---|" + ("---|" if wc else "") + "---|")
    for method, m in doc["per_method"].items():
        lat = [r["latency"] for r in doc["rows"] if r["method"] == method and r["latency"]]
        med = max(x["median_ms"] for x in lat) if lat else float("nan")
        p99 = max(x["p99_ms"] for x in lat) if lat else float("nan")
        ctrl = f" {sum(wc[method].values())} |" if wc else ""
        print(
            f"| {method} | {m['tasks']} | {m['in_process']} | {m['ros']} | {'yes' if m['within_one_task'] else 'no'} "
            f"|{ctrl} {med:.2f} / {p99:.2f} |"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
