"""The ``place-graph`` control loop per camera frame (features included), on one core."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, absolute, threads

GOAL_MS = 30.0
_FRAMES = {"full": 200, "quick": 60, "tiny": 6}


def _one_blas_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        return contextlib.nullcontext()
    return threadpool_limits(1)


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    """Median time of :meth:`PlaceGraphNavigator.step` on frames that carry an image, while following a taught route."""
    from toponav.core.types import CameraSpec, RobotSpec
    from toponav.navigation import Goal, Prior, StartHint, make_navigator
    from toponav.sim.simulator import Simulator
    from toponav.sim.teacher import teach
    from toponav.sim.world import World
    from toponav.sim.worlds.teach_floor import teach_floor

    n = _FRAMES.get(profile.name, 60)
    progress("teach: a taught route and its features")
    g = teach_floor(0)
    world = World(g.world)
    robot = RobotSpec(camera=CameraSpec())
    places = {k: np.asarray(v) for k, v in g.places.items()}
    route = ["hall-west", "hall-3"] if profile.name == "tiny" else ["hall-west", "hall-9", "kitchen"]
    run_ = teach(world, robot, places, route, np.random.default_rng(0))
    nav = make_navigator("place-graph", robot, {}, np.random.default_rng(0))
    nav.reset(
        Prior("teach", extras={"teach_runs": [run_]}), StartHint(None, place="hall-west"), Goal(np.zeros(2), route[-1])
    )
    sim = Simulator(world, robot, run_.truth[0], np.random.default_rng(1), image_every=2)
    times: list[float] = []
    cpu: list[float] = []
    progress(f"teach: control loop, {n} frames")
    with threads(1), _one_blas_thread():
        while len(times) < n and not nav.status.done:
            obs = sim.observe()
            t0, c0 = time.perf_counter(), time.thread_time()
            cmd = nav.step(obs)
            dt, dc = time.perf_counter() - t0, time.thread_time() - c0
            if obs.image is not None:
                times.append(dt)
                cpu.append(dc)
            sim.step(cmd)
    ms = float(np.median(times)) * 1e3 if times else None
    p90 = float(np.percentile(times, 90)) * 1e3 if times else float("nan")
    return [
        absolute(
            "place-graph control loop per frame (512 x 128 panorama, SIFT + matching + rule), 1 thread",
            "ms",
            ms,
            f"<= {GOAL_MS:g} ms (median)",
            None if ms is None else ms <= GOAL_MS,
            note=f"{len(times)} frames of a taught route; 90th percentile {p90:.1f} ms; CPU time of the thread"
            f" {float(np.median(cpu)) * 1e3 if cpu else float('nan'):.1f} ms (median: the figure without other jobs'"
            " share of the core)",
        )
    ]
