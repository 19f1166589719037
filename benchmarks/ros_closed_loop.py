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
from pathlib import Path

from toponav.ros import require_rclpy
from toponav.ros.compare import DEFAULT_TASKS, LIDAR_METHODS, compare, write_scenarios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=",".join(LIDAR_METHODS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--tasks", default=",".join(DEFAULT_TASKS))
    ap.add_argument("--goals", default="name", choices=("name", "pose"))
    ap.add_argument("--domain-id", type=int, default=142)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    require_rclpy()
    methods = [m for m in args.methods.split(",") if m]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    tasks = [t for t in args.tasks.split(",") if t]
    with tempfile.TemporaryDirectory(prefix="toponav-ros-bench-") as tmp:
        scenarios = write_scenarios(Path(tmp), methods, tasks)
        doc = compare(scenarios, seeds, domain_id=args.domain_id, goals=args.goals, progress=print)
    doc["tasks"] = tasks
    doc["machine"] = {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()}
    print()
    print("| method | tasks | in process | over ROS | within one task | node latency median / p99 [ms] |")
    print("|---|---|---|---|---|---|")
    for method, m in doc["per_method"].items():
        lat = [r["latency"] for r in doc["rows"] if r["method"] == method and r["latency"]]
        med = max(x["median_ms"] for x in lat) if lat else float("nan")
        p99 = max(x["p99_ms"] for x in lat) if lat else float("nan")
        print(
            f"| {method} | {m['tasks']} | {m['in_process']} | {m['ros']} | {'yes' if m['within_one_task'] else 'no'} "
            f"| {med:.2f} / {p99:.2f} |"
        )
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
