"""toponav benchmark suite (foundation): raycast throughput, MCL update time, demo wall time.

    python benchmarks/run.py [--quick] [--json OUT]

Each figure is the median over repeats after a warm-up call (numba compile
excluded). The demo is timed as a fresh ``toponav demo`` process, compile
cache included, which is what a new user waits for.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from toponav.core.types import LaserScan
from toponav.io.ros_map import load_ros_map
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.maps.raycast import Raycaster
from toponav.sim.worlds import world_path


def _median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_raycast(quick: bool) -> list[dict]:
    grid = load_ros_map(world_path("office-open") / "world.yaml")
    rng = np.random.default_rng(0)
    free = grid.free_cells_world()
    n = 100_000 if quick else 1_000_000
    origins = free[rng.integers(0, len(free), n)]
    angles = rng.uniform(-np.pi, np.pi, n)
    rc = Raycaster(grid)
    t = _median_time(lambda: rc.cast(origins, angles, 10.0), 3 if quick else 5)
    return [
        {
            "benchmark": f"raycast {n} random rays, {grid.shape[0]}x{grid.shape[1]} office, 10 m",
            "unit": "Mrays/s",
            "value": n / t / 1e6,
        }
    ]


def bench_mcl(quick: bool) -> list[dict]:
    grid = load_ros_map(world_path("office-loop") / "world.yaml")
    out = []
    for particles, beams in ((2000, 60), (100_000, 100)):
        if quick and particles > 2000:
            continue
        cfg = MCLConfig(
            particles=particles, max_beams=beams, update_min_d=0.0, update_min_a=0.0, resample_ess_ratio=1.0
        )
        mcl = MonteCarloLocalizer(grid, cfg, np.random.default_rng(2))
        start = grid.free_cells_world()[len(grid.free_cells_world()) // 2]
        pose = np.array([start[0], start[1], 0.3])
        mcl.init_pose(pose, np.array([0.3, 0.3, 0.1]))
        angles = np.linspace(-np.pi * 0.75, np.pi * 0.75, 360)
        ranges = Raycaster(grid).cast(np.repeat(pose[None, :2], 360, 0), angles + pose[2], 10.0)
        scan = LaserScan(ranges, angles, 0.05, 10.0)
        odom = [np.zeros(3)]

        def step(mcl=mcl, odom=odom, scan=scan):
            odom[0] = odom[0] + np.array([0.05, 0.0, 0.01])
            mcl.update(odom[0].copy(), scan)

        t = _median_time(step, 20 if quick else 50)
        out.append({"benchmark": f"MCL update {particles} particles x {beams} beams", "unit": "ms", "value": t * 1e3})
    return out


def bench_demo() -> list[dict]:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "toponav", "demo", "--out", d], capture_output=True, text=True)
        wall = time.perf_counter() - t0
    return [{"benchmark": "toponav demo wall time", "unit": "s", "value": wall, "ok": proc.returncode == 0}]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smaller inputs, fewer repeats")
    ap.add_argument("--json", type=Path, help="write results here")
    ap.add_argument("--skip-demo", action="store_true")
    args = ap.parse_args()
    results = bench_raycast(args.quick) + bench_mcl(args.quick)
    if not args.skip_demo:
        results += bench_demo()
    machine = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpus": os.cpu_count(),
    }
    for r in results:
        print(f"{r['benchmark']:<60} {r['value']:10.3f} {r['unit']}")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine, "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
