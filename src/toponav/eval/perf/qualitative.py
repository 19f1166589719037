"""The ``qualitative`` method's image processing, end to end (ORB, words, Bayesian filter, RANSAC), against a
10 000-image map, on one core."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, absolute, threads
from toponav.eval.perf.teach import _one_blas_thread

GOAL_MS = 10.0
_MAP = {"full": 10_000, "quick": 10_000, "tiny": 500}
_IMAGES = {"full": 120, "quick": 60, "tiny": 8}


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    """Median time of :meth:`QualitativeLocalizer.observe` on the images of a second drive of a taught route,
    with the map's places tiled out to ``_MAP`` places (copies 40 m apart, so the filter and the inverted
    index work at that size and the closures still come from the real ones)."""
    import cv2

    from toponav.core.types import CameraSpec, RobotSpec
    from toponav.localization.qualitative import LocalizerConfig, QualitativeLocalizer, build_qualitative_map
    from toponav.sim.teacher import teach
    from toponav.sim.world import World
    from toponav.sim.worlds.teach_floor import teach_floor
    from toponav.vision.loop_closure import LoopClosureConfig

    n_map = _MAP.get(profile.name, 10_000)
    n_img = _IMAGES.get(profile.name, 60)
    progress("qualitative: teach runs")
    g = teach_floor(0)
    world = World(g.world)
    cam = CameraSpec(kind="pinhole", width=320, height=240, n_cameras=1, hfov_deg=90.0, vfov_deg=70.0)
    robot = RobotSpec(camera=cam)
    places = {k: np.asarray(v) for k, v in g.places.items()}
    route = ["hall-west", "hall-12"] if profile.name == "tiny" else ["hall-west", "hall-east", "hall-west"]
    run_ = teach(world, robot, places, route, np.random.default_rng(0))
    again = teach(world, robot, places, route, np.random.default_rng(1))
    qmap = build_qualitative_map([run_])
    progress(f"qualitative: a map of {n_map} places")
    det = qmap.detector
    base = len(det)
    k = 1
    while len(det) < n_map:
        for i in range(base):
            if len(det) >= n_map:
                break
            p = det.poses[i].copy()
            p[0] += 40.0 * k
            det.add_place(p, det.features(i))
        k += 1
    qmap.poses = det.poses.copy()
    loc = QualitativeLocalizer(
        qmap, LocalizerConfig(closure=LoopClosureConfig(exclude_recent=0)), np.random.default_rng(0)
    )
    loc.start(qmap.poses[0], again.odom[0])
    times: list[float] = []
    cpu: list[float] = []
    progress(f"qualitative: {n_img} images")
    old = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with threads(1), _one_blas_thread():
            loc.observe(again.odom[0], again.images[0])  # the index is built on the first query
            for i in range(1, len(again)):
                if len(times) >= n_img:
                    break
                if not loc.due(again.odom[i]):
                    continue
                t0, c0 = time.perf_counter(), time.thread_time()
                loc.observe(again.odom[i], again.images[i])
                times.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
    finally:
        cv2.setNumThreads(old)
    ms = float(np.median(times)) * 1e3 if times else None
    cms = float(np.median(cpu)) * 1e3 if cpu else float("nan")
    return [
        absolute(
            f"qualitative image end to end (320 x 240, ORB + words + filter + RANSAC), {len(det)}-image map, 1 thread",
            "ms",
            ms,
            f"<= {GOAL_MS:g} ms (median)",
            None if ms is None else ms <= GOAL_MS,
            note=f"{len(times)} images of a second drive, {loc.closures} closures; CPU time of the thread"
            f" {cms:.1f} ms (median: the figure without other jobs' share of the core)",
        )
    ]
