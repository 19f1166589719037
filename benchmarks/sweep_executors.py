"""A sweep on the local executor and on a local two-node Ray cluster: same table, both wall times.

    python benchmarks/sweep_executors.py [--trials 10] [--json OUT]

The grid is ``success_radius = 0.5, 0.8, 1.0`` x ``robot.lidar.beams = 180, 360`` on the bundled
office-loop world, one task per trial (lobby -> storage-1, about 6 m), ``--trials`` seeds per
variant. The Ray cluster (``ray.cluster_utils.Cluster``) is a head node without CPUs and two
worker nodes of one CPU each, all on this machine; it needs the ``cluster`` extra. Prints both
tables, whether their variants are identical byte for byte, and both wall times.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import yaml

from toponav.eval.executors import LocalExecutor, RayExecutor
from toponav.eval.sweep import build_variants, parse_set, run_sweep, sweep_markdown
from toponav.sim.worlds import export_world

GRID = ("success_radius=0.5,0.8,1.0", "robot.lidar.beams=180,360")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    import ray
    from ray.cluster_utils import Cluster

    with tempfile.TemporaryDirectory() as d:
        path = export_world("office-loop", Path(d))
        doc = yaml.safe_load(path.read_text())
        doc.update(start={"place": "lobby", "theta": 0.0}, tasks=["storage-1"], method="metric",
                   limits={"time_per_task_s": 60})  # fmt: skip
        path.write_text(yaml.safe_dump(doc))
        axes = [parse_set(s) for s in GRID]
        t0 = time.perf_counter()
        local = run_sweep(build_variants(path, axes, trials=args.trials), LocalExecutor())
        t_local = time.perf_counter() - t0
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
        try:
            for _ in range(2):
                cluster.add_node(num_cpus=1)
            cluster.wait_for_nodes()
            t0 = time.perf_counter()
            remote = run_sweep(build_variants(path, axes, trials=args.trials), RayExecutor(cluster.address))
            t_ray = time.perf_counter() - t0
        finally:
            ray.shutdown()
            cluster.shutdown()
    same = json.dumps(local["variants"]) == json.dumps(remote["variants"])
    print("local:\n" + sweep_markdown(local))
    print("ray (two worker nodes):\n" + sweep_markdown(remote))
    print(f"identical variants: {same}")
    print(f"wall time: local {t_local:.1f} s ({local['wall_time_s']:.1f} s running trials), "
          f"ray {t_ray:.1f} s ({remote['wall_time_s']:.1f} s running trials)")  # fmt: skip
    if args.json is not None:
        args.json.write_text(json.dumps({"local": local, "ray": remote, "identical": same}, indent=1) + "\n")


if __name__ == "__main__":
    main()
