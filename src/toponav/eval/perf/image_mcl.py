"""The ``image-mcl`` method's hot paths on one core: a coarse-to-fine query against 10 000 images and a
filter update with 1 000 particles, both after the view's features are extracted."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, absolute, threads
from toponav.eval.perf.teach import _one_blas_thread

QUERY_GOAL_MS = 5.0
UPDATE_GOAL_MS = 2.0
_SIZES = {"full": (10_000, 200), "quick": (10_000, 60), "tiny": (500, 5)}


def _drive(route: list[str]):
    """A short front-camera teach drive on office-comb and a second drive of it (their SIFT features)."""
    from toponav.core.types import RobotSpec
    from toponav.eval.image_mcl_bench import CAMERA_EVERY, FRONT_CAMERA, _world_paths
    from toponav.sim.teacher import TeacherConfig, teach
    from toponav.sim.world import World
    from toponav.vision.camera_model import camera_model
    from toponav.vision.features import FeatureExtractor

    _, places, sc = _world_paths("office-comb")
    world = World(sc.world)
    fx = FeatureExtractor(camera=camera_model(FRONT_CAMERA))
    runs = []
    for seed in (0, 1):
        r = teach(world, RobotSpec(camera=FRONT_CAMERA), places, route, np.random.default_rng(seed),
                  config=TeacherConfig(camera_every=CAMERA_EVERY))  # fmt: skip
        runs.append(r.with_features([fx(im) for im in r.images]))
    return runs


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    """Median query time against ``n`` images and median update time with 1 000 particles."""
    from toponav.localization.image_mcl import ImageMCL, ImageMCLConfig
    from toponav.localization.visual_map import VisualMap, build_visual_map
    from toponav.vision.coarse_to_fine import ImageDatabase

    n_images, repeats = _SIZES.get(profile.name, _SIZES["quick"])
    progress("image-mcl: two front-camera drives and their features")
    route = ["office-104", "wing-b-entrance"] if profile.name == "tiny" else ["office-104", "wing-b-entrance",
                                                                              "corridor-east-end"]  # fmt: skip
    teach_run, query_run = _drive(route)
    vmap = build_visual_map(teach_run, np.random.default_rng(0))
    # a database of n_images: the map's images repeated (so the shortlist holds real look-alikes)
    reps = -(-n_images // len(vmap.database))
    feats = (list(vmap.database.features) * reps)[:n_images]
    vecs = np.tile(vmap.database.db.vectors, (reps, 1))[:n_images]
    big = ImageDatabase(vmap.database.encoder, feats, vmap.database.config, vectors=vecs)
    qf = [f for f in query_run.features if len(f)]
    pick = np.linspace(0, len(qf) - 1, repeats).astype(int)
    rng = np.random.default_rng(0)
    q_times, u_times, full_times, q_cpu, u_cpu = [], [], [], [], []
    progress(f"image-mcl: {repeats} queries against {n_images} images")
    with threads(1), _one_blas_thread():
        big.retrieve(qf[0], 5, rng)  # warm-up
        for i in pick:
            t0, c0 = time.perf_counter(), time.thread_time()
            big.retrieve(qf[i], 5, rng)
            q_times.append(time.perf_counter() - t0)
            q_cpu.append(time.thread_time() - c0)
        # the filter: motion, weighing by the retrieval, resampling, estimate; retrieval timed apart
        small = VisualMap(vmap.topomap, vmap.database, vmap.poses, vmap.node_index, vmap.frames, vmap.truth)
        pf = ImageMCL(small, ImageMCLConfig(particles=1000, resample_ess_ratio=1.0), np.random.default_rng(0))
        pf.init_global()
        sensor = pf.sensor
        progress(f"image-mcl: {repeats} filter updates, 1000 particles")
        for k in range(min(len(query_run), 3 * repeats)):
            f = query_run.features[k]
            t0 = time.perf_counter()
            obs = sensor.observe(f)
            if obs is None:
                continue
            t1, c1 = time.perf_counter(), time.thread_time()
            pf.update(query_run.odom[k], obs)  # weighs the retrieval just made
            pf.estimate()
            t2 = time.perf_counter()
            if k > 0:
                u_cpu.append(time.thread_time() - c1)
                u_times.append(t2 - t1)
                full_times.append(t2 - t0)
    q_ms = float(np.median(q_times)) * 1e3
    u_ms = float(np.median(u_times)) * 1e3 if u_times else None
    f_ms = float(np.median(full_times)) * 1e3 if full_times else float("nan")
    return [
        absolute(
            f"image-mcl coarse-to-fine query against {n_images} images (VLAD scan + 10 verified), 1 thread",
            "ms",
            q_ms,
            f"<= {QUERY_GOAL_MS:g} ms (median)",
            q_ms <= QUERY_GOAL_MS,
            note=f"{len(q_times)} front-camera views; 90th percentile {float(np.percentile(q_times, 90)) * 1e3:.2f}"
            f" ms; CPU time of the thread {float(np.median(q_cpu)) * 1e3:.2f} ms (median: the figure without other"
            " jobs' share of the core)",
        ),
        absolute(
            "image-mcl filter update, 1000 particles (motion, weighing, resampling, estimate), 1 thread",
            "ms",
            u_ms,
            f"<= {UPDATE_GOAL_MS:g} ms (median)",
            None if u_ms is None else u_ms <= UPDATE_GOAL_MS,
            note=f"{len(u_times)} updates along a second drive, each resampled; CPU time of the thread "
            f"{float(np.median(u_cpu)) * 1e3 if u_cpu else float('nan'):.2f} ms (median); with the retrieval against"
            f" the map's {len(vmap.database)} images the whole update takes {f_ms:.2f} ms (median)",
        ),
    ]
