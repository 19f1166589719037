"""Camera and place-recognition benchmarks: renderer frame rate, feature time, 10 000-frame queries.

    python benchmarks/camera_fps.py [--quick] [--json OUT]

- renderer: frames per second of ``CameraSim.render`` at 512 x 128 (and the
  five-camera pinhole ring) on one core, at random free poses of the bundled
  ``office-loop`` world, nominal light and daylight (sun and shadows);
- features: SIFT and ORB extraction time per 512 x 128 frame;
- queries: one query against databases of 10 000 frames: bag of words
  (1000 words, 300 words per frame, inverted index), VLAD whitened to 256
  dimensions and Fourier signatures (192), flat scans.

Each figure is the median over repeats after a warm-up (numba compile excluded).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import replace

import numba
import numpy as np

from toponav.core.types import CameraSpec
from toponav.io.ros_map import load_ros_map
from toponav.sim.camera import DAYLIGHT, CameraSim
from toponav.sim.world import World
from toponav.sim.worlds import world_path
from toponav.vision.bow import BowDatabase
from toponav.vision.features import FeatureConfig, FeatureExtractor
from toponav.vision.retrieval import VectorDatabase
from toponav.vision.vocabulary import Vocabulary


def _median_per_item(fn, items, repeats: int) -> float:
    fn(items[0])
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        runs.append((time.perf_counter() - t0) / len(items))
    return float(np.median(runs))


def bench_renderer(quick: bool) -> list[dict]:
    grid = load_ros_map(world_path("office-loop") / "world.yaml")
    world = World(grid)
    rng = np.random.default_rng(0)
    free = grid.free_cells_world()
    n = 100 if quick else 500
    poses = np.column_stack([free[rng.integers(0, len(free), n)], rng.uniform(-np.pi, np.pi, n)])
    rows = []
    cases = [
        ("panorama 512x128, nominal", CameraSpec()),
        ("panorama 512x128, daylight", replace(CameraSpec(), lighting=DAYLIGHT)),
        ("5 pinhole 5x128x96", CameraSpec(kind="pinhole", n_cameras=5, width=640, height=96)),
    ]
    for name, spec in cases:
        cam = CameraSim(spec, world, np.random.default_rng(1))
        t = _median_per_item(cam.render, list(poses), 3 if quick else 5)
        rows.append({"benchmark": "render", "case": name, "ms_per_frame": round(1e3 * t, 3), "fps": round(1.0 / t, 1)})
    return rows


def bench_features(quick: bool) -> list[dict]:
    grid = load_ros_map(world_path("office-loop") / "world.yaml")
    cam = CameraSim(CameraSpec(), World(grid), np.random.default_rng(1))
    rng = np.random.default_rng(2)
    free = grid.free_cells_world()
    imgs = [cam.render([*free[rng.integers(len(free))], 0.0]) for _ in range(10 if quick else 40)]
    rows = []
    for kind in ("sift", "orb"):
        fx = FeatureExtractor(FeatureConfig(kind=kind), cam.model)
        t = _median_per_item(fx, imgs, 3)
        n = float(np.mean([len(fx(im)) for im in imgs[:5]]))
        rows.append({"benchmark": "features", "case": kind, "ms_per_frame": round(1e3 * t, 3), "keypoints": n})
    return rows


def bench_queries(quick: bool) -> list[dict]:
    n_frames = 10_000
    rng = np.random.default_rng(3)
    k = 1000
    voc = Vocabulary(rng.normal(size=(k, 128)).astype(np.float32), False)
    bow = BowDatabase(voc)
    # Zipf-like word frequencies, as real vocabularies have
    p = 1.0 / np.arange(1, k + 1) ** 0.8
    p /= p.sum()
    for _ in range(n_frames):
        bow.add_words(rng.choice(k, 300, p=p))
    queries = [rng.choice(k, 300, p=p) for _ in range(50 if quick else 200)]
    rows = []
    t = _median_per_item(lambda q: bow.query_words(q, 5), queries, 3)
    rows.append({"benchmark": "query", "case": f"bow {k} words, {n_frames} frames", "ms_per_query": round(1e3 * t, 4)})
    for name, dim in (("vlad (whitened)", 256), ("fourier", 192)):
        db = VectorDatabase(dim)
        db.add_many(rng.normal(size=(n_frames, dim)))
        qs = list(rng.normal(size=(len(queries), dim)))
        t = _median_per_item(lambda q, db=db: db.query(q, 5), qs, 3)
        rows.append(
            {"benchmark": "query", "case": f"{name} {dim}-d, {n_frames} frames", "ms_per_query": round(1e3 * t, 4)}
        )
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    numba.set_num_threads(1)  # the renderer is serial; keep numpy's matrix products honest too
    try:
        from threadpoolctl import threadpool_limits

        limiter = threadpool_limits(1)
    except ImportError:  # pragma: no cover
        limiter = None
    rows = bench_renderer(args.quick) + bench_features(args.quick) + bench_queries(args.quick)
    if limiter is not None:
        limiter.unregister()
    for r in rows:
        print(json.dumps(r))
    if args.json:
        doc = {"machine": platform.platform(), "processor": platform.processor(), "results": rows}
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
