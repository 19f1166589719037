"""Latency of a navigator node: scan received to ``/cmd_vel`` published, over ROS 2 on loopback.

    python benchmarks/ros_latency.py [--method metric] [--particles 2000] [--real-time-factor 1]
        [--lockstep] [--seed 0] [--domain-id 143] [--json OUT]

Runs the office-loop tasks (lobby -> office-101 -> storage-1 -> lobby) with
``toponav ros sim`` (free running at the real-time factor, a scan every
0.1 s of simulated time; or in lockstep) and ``toponav ros node`` as two
processes. The node times each control cycle from the scan callback's entry
to the return of ``/cmd_vel``'s publish (``time.perf_counter``) and reports
the median, the 99th percentile and the maximum over every step of the run
(the numba kernels compiled before the first scan). In lockstep, the
simulator's round trip (observation published -> command received) is
reported too. Needs the ``ros`` extra.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
from pathlib import Path

import yaml

from toponav.ros import require_rclpy
from toponav.ros.compare import ros_trial, write_scenarios


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="metric", choices=("metric", "topometric", "sketch"))
    ap.add_argument("--particles", type=int, default=2000, help="metric / sketch: MCL particles")
    ap.add_argument("--real-time-factor", type=float, default=1.0)
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domain-id", type=int, default=143)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    require_rclpy()
    with tempfile.TemporaryDirectory(prefix="toponav-ros-latency-") as tmp:
        path = write_scenarios(Path(tmp), [args.method], ("office-101", "storage-1", "lobby"))[args.method]
        if args.method in ("metric", "sketch"):
            doc = yaml.safe_load(path.read_text())
            doc.setdefault("params", {})["particles"] = args.particles
            path.write_text(yaml.safe_dump(doc, sort_keys=False))
        run = ros_trial(path, args.seed, domain_id=args.domain_id, lockstep=args.lockstep,
                        real_time_factor=args.real_time_factor, workdir=Path(tmp) / "run")  # fmt: skip
    lat = run["node"]["latency"]
    rt = run["results"].get("round_trip", {})
    out = {
        "method": args.method,
        "particles": args.particles if args.method in ("metric", "sketch") else None,
        "timing": "lockstep" if args.lockstep else f"free running, real-time factor {args.real_time_factor:g}",
        "tasks": [(r["goal"], r["success"]) for r in run["records"]],
        "node_latency": lat,
        "round_trip": rt,
        "input_errors": run["node"].get("input_errors"),
        "machine": {"cpu": platform.processor() or platform.machine(), "python": platform.python_version()},
    }
    print(f"{args.method} ({out['timing']}), {lat['n']} scans: scan -> /cmd_vel median {lat['median_ms']:.2f} ms, "
          f"p99 {lat['p99_ms']:.2f} ms, max {lat['max_ms']:.2f} ms")  # fmt: skip
    if rt and rt.get("n"):
        print(f"round trip (sim publishes -> sim holds the command): median {rt['median_ms']:.2f} ms, "
              f"p99 {rt['p99_ms']:.2f} ms")  # fmt: skip
    print(f"tasks: {out['tasks']}")
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
