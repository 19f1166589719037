"""``toponav bench image-mcl``: the image-MCL paper's three experiments, with ``metric`` as the baseline.

Two bundled worlds (``office-comb``, ``office-loop``), a front camera (one
pinhole, 60 deg field of view, 160 x 120 px). In each world the scripted
teacher drives a route from a room along the corridors and back
(:data:`WORLDS`) at night (``nominal`` light); its frames' SIFT features are
saved with the run and the visual map is built from it
(:func:`toponav.localization.visual_map.build_visual_map`). A second drive
of the same route (another seed: other speeds, wobble and odometry noise) is
the query drive.

- **A (Table I)**: every 0.5 m of the query drive, its view retrieves the
  map's images (a frame every 0.5 m of the teach run); correct when the
  retrieved image was taken within 1 m of the query. Conditions: the query
  drive's own frames (``same-light``) and the same poses re-rendered under
  ``daylight`` and ``dim``. Descriptors: BoW, Fourier, VLAD and the
  coarse-to-fine ``c2f`` (:func:`toponav.vision.evaluation.evaluate_retrieval`).
- **B (Fig. 6)**: ``trials`` global starts spread along the query drive; the
  image MCL (1000 particles, no start information) runs along the next
  ``b_length`` metres of it. The error is the distance between the estimate,
  taken to the world through the nearest map image's odometry-to-truth
  offset, and the true position. Per trial: the error after 10 m of travel
  (``found_within_10m``: below 0.5 m) and the errors after that.
- **C (Fig. 7)**: navigation from the room to the far corridor end and back
  (two tasks), ``trials`` seeds, ``image-mcl`` (teach prior) and ``metric``
  (the true world as its grid): success within ``SUCCESS_RADIUS`` (0.5 m),
  collisions, the largest deviation from the taught path at its turns
  (within 1.5 m of a taught turn of more than 45 deg), and the node count
  after merging.

Every figure is a pure function of the seeds.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.fileio import atomic_write_text
from toponav.core.rng import make_rng
from toponav.core.types import CameraSpec, RobotSpec

EXPERIMENTS = ("A", "B", "C")
CONDITIONS = ("same-light", "daylight", "dim")
DESCRIPTORS = ("bow", "fourier", "vlad", "c2f")
METHODS = ("image-mcl", "metric")
FRONT_CAMERA = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)
"""The front camera of the experiments (the paper's robot had one monocular camera facing forward)."""
CAMERA_EVERY = 5
"""A frame every this many 0.1 s simulator steps (2 Hz)."""
SUCCESS_RADIUS = 0.5
B_LENGTH = 25.0
"""Experiment B: metres of the query drive each global start runs along."""
TIME_LIMIT_S = 400.0
WORLDS: dict[str, dict[str, Any]] = {
    "office-comb": {"route": ["office-104", "corridor-east-end", "office-104"], "room": "office-104",
                    "end": "corridor-east-end"},
    "office-loop": {"route": ["meeting-a", "corridor-southeast", "meeting-a"], "room": "meeting-a",
                    "end": "corridor-southeast"},
}  # fmt: skip
"""Per world: the taught route (a room, the far corridor end, back) and experiment C's two places."""
PAPER = {
    "A": {"Almere": {"VW": 86.3, "FT": 70.9, "proposed": 90.2}, "own building": {"VW": 77.6, "FT": 60.5,
          "proposed": 85.7}},
    "B": "the error settles below 0.5 m after a few iterations (Fig. 6)",
    "C": "one run from a room to the elevator; close to the ground truth, flaws at the turns (Fig. 7)",
}  # fmt: skip


def _world_paths(name: str) -> tuple[Path, dict[str, np.ndarray], Any]:
    from toponav.eval.scenario import load_scenario
    from toponav.sim.worlds.catalog import world_path

    sc = load_scenario(world_path(name) / "scenario.yaml")
    return world_path(name) / "world.yaml", {k: np.asarray(v.world, dtype=np.float64) for k, v in sc.places.items()}, sc


def prepare(out: Path, world: str, progress: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """The teach run (with features), the query drive and the visual map of ``world`` under ``out/world``;
    reuses what is there."""
    from toponav.io.teach_run import is_teach_run, load_teach_run, save_teach_run
    from toponav.localization.visual_map import VisualMap, build_visual_map
    from toponav.sim.teacher import TeacherConfig, teach
    from toponav.sim.world import World
    from toponav.vision.camera_model import camera_model
    from toponav.vision.features import FeatureExtractor

    if world not in WORLDS:
        raise ConfigError(f"unknown world {world!r}; known: {', '.join(WORLDS)}")
    world_yaml, places, sc = _world_paths(world)
    spec = WORLDS[world]
    root = out / world
    w = World(sc.world)
    fx = FeatureExtractor(camera=camera_model(FRONT_CAMERA))
    runs = {}
    for name, seed in (("teach-run", 0), ("query-run", 1)):
        d = root / name
        if not is_teach_run(d):
            progress(f"{world}: driving the {name.split('-')[0]} route {' -> '.join(spec['route'])}")
            run = teach(w, RobotSpec(camera=FRONT_CAMERA), places, list(spec["route"]), make_rng(seed),
                        config=TeacherConfig(camera_every=CAMERA_EVERY),
                        meta={"world": world, "lighting": "nominal", "seed": seed})  # fmt: skip
            run = run.with_features([fx(im) for im in run.images])
            save_teach_run(run, d)
        runs[name] = load_teach_run(d)
    map_json = root / "map.json"
    if map_json.is_file():
        vmap = VisualMap.load(map_json)
    else:
        progress(f"{world}: building the visual map")
        vmap = build_visual_map(runs["teach-run"], make_rng(0))
        vmap.save(map_json)
    return {"world_yaml": world_yaml, "places": places, "teach": runs["teach-run"], "query": runs["query-run"],
            "map": vmap, "root": root, "world": w}  # fmt: skip


# -- A: retrieval -----------------------------------------------------------------------------------
def experiment_a(ctx: dict[str, Any], world: str, conditions: Sequence[str], descriptors: Sequence[str],
                 every: float = 0.5) -> list[dict[str, Any]]:  # fmt: skip
    """Table I rows of one world."""
    from toponav.localization.visual_map import image_frames
    from toponav.sim.camera import LIGHTINGS, CameraSim
    from toponav.vision.camera_model import camera_model
    from toponav.vision.evaluation import QuerySet, RetrievalConfig, evaluate_retrieval
    from toponav.vision.features import FeatureExtractor

    vmap, q = ctx["map"], ctx["query"]
    teach = ctx["teach"]
    ref_images = [teach.images[int(f)] for f in vmap.frames]
    ref_feats = list(vmap.database.features)
    qf = image_frames(q, every)
    fx = FeatureExtractor(camera=camera_model(FRONT_CAMERA))
    sets = []
    for cond in conditions:
        if cond == "same-light":
            imgs = [q.images[int(f)] for f in qf]
            feats = [q.features[int(f)] for f in qf]
        else:
            from dataclasses import replace

            cam = CameraSim(replace(FRONT_CAMERA, lighting=LIGHTINGS[cond]), ctx["world"], make_rng(7))
            imgs = [cam.render(q.truth[int(f)]) for f in qf]
            feats = [fx(im) for im in imgs]
        sets.append(QuerySet(cond, imgs, q.truth[qf, :2], feats))
    res = evaluate_retrieval(
        ref_images,
        vmap.truth[:, :2],
        sets,
        make_rng(0),
        camera=camera_model(FRONT_CAMERA),
        config=RetrievalConfig(),
        descriptors=list(descriptors),
        ref_features=ref_feats,
    )
    return [{"experiment": "A", "world": world, "condition": r.query, "descriptor": r.descriptor,
             "top1_accuracy": round(r.top1_accuracy, 4), "n_reference": r.n_reference, "n_queries": r.n_queries,
             "query_ms": round(r.query_ms, 3)} for r in res]  # fmt: skip


# -- B: global localization -----------------------------------------------------------------------------
def experiment_b(ctx: dict[str, Any], world: str, trials: int, length: float = 25.0) -> dict[str, Any]:
    """Fig. 6 of one world: ``trials`` global starts along the query drive."""
    from toponav.localization.image_mcl import ImageMCL, ImageMCLConfig

    vmap, q = ctx["map"], ctx["query"]
    s = q.odometry_travel()
    if s[-1] < length + 1.0:
        raise ConfigError(f"{world}: the query drive ({s[-1]:.0f} m) is shorter than a trial ({length:.0f} m)")
    starts = np.searchsorted(s, np.linspace(0.0, s[-1] - length, trials))
    by = min(10.0, length / 2.0)  # 10 m (a shorter trial, as in the tests, judges at its middle)
    at10, after, traces = [], [], []
    for t, k0 in enumerate(starts):
        pf = ImageMCL(vmap, ImageMCLConfig(), make_rng(1000 + t))
        pf.init_global()
        d_tr, e_tr = [], []
        for k in range(int(k0), len(q)):
            d = float(s[k] - s[k0])
            if d > length:
                break
            pf.update(q.odom[k], q.features[k])
            est = vmap.to_world(pf.estimate()[None, :2])[0]
            d_tr.append(d)
            e_tr.append(float(np.hypot(*(est - q.truth[k, :2]))))
        d_a, e_a = np.array(d_tr), np.array(e_tr)
        at10.append(float(e_a[min(int(np.searchsorted(d_a, by)), len(e_a) - 1)]))
        after.extend(e_a[d_a > by].tolist())
        traces.append({"distance": np.round(d_a, 3).tolist(), "error": np.round(e_a, 4).tolist()})
    at10_a, after_a = np.array(at10), np.array(after)
    return {
        "experiment": "B", "world": world, "condition": "same-light", "method": "image-mcl", "trials": int(trials),
        "trial_length_m": length, "judged_at_m": by,
        "found_within_10m_rate": round(float(np.mean(at10_a < 0.5)), 4),
        "error_at_10m_median_m": round(float(np.median(at10_a)), 4),
        "error_at_10m_max_m": round(float(at10_a.max()), 4),
        "median_error_after_10m_m": round(float(np.median(after_a)), 4),
        "p95_error_after_10m_m": round(float(np.percentile(after_a, 95)), 4),
        "traces": traces,
    }  # fmt: skip


# -- C: navigation ---------------------------------------------------------------------------------------
def scenario_doc(method: str, world: str, world_yaml: Path, run_dir: Path, places: dict, start_theta: float) -> dict:
    """The two-task scenario of experiment C (room -> corridor end -> room)."""
    spec = WORLDS[world]
    names = (spec["room"], spec["end"])
    doc: dict[str, Any] = {
        "name": f"image-mcl-C-{world}-{method}",
        "world": {"map": str(world_yaml)},
        "tasks": [spec["end"], spec["room"]],
        "method": method,
        "limits": {"time_per_task_s": TIME_LIMIT_S},
        "success_radius": SUCCESS_RADIUS,
        "trials": 1,
        "start": {"place": spec["room"], "theta": float(start_theta)},
    }
    if method == "metric":
        doc["prior"] = {"kind": "grid", "map": str(world_yaml)}
        doc["places"] = {
            n: {"prior": [float(v) for v in places[n]], "world": [float(v) for v in places[n]]} for n in names
        }
        doc["robot"] = {"radius": 0.25}
    else:
        cam = {k: v for k, v in FRONT_CAMERA.__dict__.items() if k in ("kind", "n_cameras", "hfov_deg", "width",
                                                                       "height")}  # fmt: skip
        doc["prior"] = {"kind": "teach", "run": str(run_dir)}
        doc["places"] = {n: {"world": [float(v) for v in places[n]]} for n in names}
        doc["robot"] = {"radius": 0.25, "camera": {**cam, "every": CAMERA_EVERY}}
    return doc


def turn_points(path: np.ndarray, heading: np.ndarray, angle: float = np.deg2rad(45.0), window: float = 1.0):
    """``(K, 2)`` points of a path where its heading turns by more than ``angle`` within ``window`` [m]."""
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
    th = np.unwrap(heading)
    j = np.searchsorted(s, s + window).clip(0, len(s) - 1)
    return path[np.abs(th[j] - th) > angle]


def deviation_at_turns(truth_xy: np.ndarray, taught: np.ndarray, turns: np.ndarray, radius: float = 1.5) -> float:
    """Largest distance [m] from the taught path of the trial's positions within ``radius`` of a taught turn."""
    if len(turns) == 0 or len(truth_xy) == 0:
        return 0.0
    near = np.min(np.hypot(*(truth_xy[:, None, :] - turns[None, :, :]).transpose(2, 0, 1)), axis=1) <= radius
    p = truth_xy[near]
    if len(p) == 0:
        return 0.0
    d = np.min(np.hypot(*(p[:, None, :] - taught[None, ::2, :]).transpose(2, 0, 1)), axis=1)
    return float(d.max())


_WORKER: dict[str, Any] = {}


def _init() -> None:
    import signal

    import numba
    from threadpoolctl import threadpool_limits

    numba.set_num_threads(1)
    _WORKER["limits"] = threadpool_limits(1)  # small matrix products: one BLAS thread is fastest
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_c_job(job: tuple[str, str, str, str, str, float, int]) -> dict[str, Any]:
    """One trial of experiment C: ``(method, world, world_yaml, run_dir, places_json, start_theta, seed)``."""
    import json
    from dataclasses import replace

    from toponav.eval.runner import run_trial
    from toponav.eval.scenario import ScenarioModel, scenario_from_model
    from toponav.eval.teach_prior import load_cached
    from toponav.sim.world import World

    method, world, world_yaml, run_dir, places_json, theta, seed = job
    places = {k: np.array(v) for k, v in json.loads(places_json).items()}
    doc = scenario_doc(method, world, Path(world_yaml), Path(run_dir), places, theta)
    sc = scenario_from_model(ScenarioModel.model_validate(doc), Path(world_yaml).parent / "bench.yaml")
    run = load_cached(Path(run_dir))
    if not sc.teach_runs:  # `metric` is scored against the same taught path
        sc = replace(sc, teach_runs=(run,))
    key = ("world", world_yaml)
    if key not in _WORKER:
        _WORKER[key] = World(sc.world)
    res = run_trial(sc, seed, _WORKER[key])
    taught = run.truth[:, :2]
    turns = turn_points(taught, run.truth[:, 2])
    xy = res.truth[:, :2]
    recs = [dict(r) for r in res.records]
    return {
        "method": method, "world": world, "seed": seed,
        "success": [bool(r["success"]) for r in recs],
        "reasons": [r["reason"] for r in recs],
        "final_distance_m": [round(float(r["final_distance_m"]), 4) for r in recs],
        "collisions": int(sum(r["collisions"] for r in recs)),
        "time_s": [round(float(r["time_s"]), 2) for r in recs],
        "deviation_at_turns_m": round(deviation_at_turns(xy, taught, turns), 4),
        "max_deviation_m": round(max(float(r.get("teach", {}).get("max_deviation_m", 0.0)) for r in recs), 4),
        "nodes": recs[0].get("method", {}).get("nodes"),
        "nodes_before_merge": recs[0].get("method", {}).get("nodes_before_merge"),
        "xy": np.round(xy[::10], 3).tolist(),
    }  # fmt: skip


def experiment_c(ctxs: dict[str, dict], worlds: Sequence[str], methods: Sequence[str], trials: int, workers: int,
                 on_trial: Callable[[dict], None] = lambda r: None) -> list[dict[str, Any]]:  # fmt: skip
    """Fig. 7 rows: per (world, method) success over ``trials`` seeds x 2 tasks."""
    import json

    jobs = []
    for w in worlds:
        ctx = ctxs[w]
        places = {n: ctx["places"][n].tolist() for n in (WORLDS[w]["room"], WORLDS[w]["end"])}
        theta = float(ctx["teach"].truth[0, 2])  # put down facing the way the teacher set off
        for m in methods:
            for s in range(trials):
                jobs.append((m, w, str(ctx["world_yaml"]), str(ctx["root"] / "teach-run"), json.dumps(places), theta,
                             s))  # fmt: skip
    recs: list[dict] = []
    if workers <= 1:
        _init()
        for j in jobs:
            recs.append(run_c_job(j))
            on_trial(recs[-1])
    else:
        ms = mp.get_all_start_methods()
        ctx_mp = mp.get_context("forkserver") if "forkserver" in ms else mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx_mp, initializer=_init) as pool:
            for f in as_completed([pool.submit(run_c_job, j) for j in jobs]):
                recs.append(f.result())
                on_trial(recs[-1])
    recs.sort(key=lambda r: (r["world"], r["method"], r["seed"]))
    rows = []
    for w in worlds:
        for m in methods:
            rs = [r for r in recs if r["world"] == w and r["method"] == m]
            ok = [x for r in rs for x in r["success"]]
            fails: dict[str, int] = {}
            for r in rs:
                for good, why in zip(r["success"], r["reasons"]):
                    if not good:
                        fails[why] = fails.get(why, 0) + 1
            fd = [x for r in rs for x in r["final_distance_m"]]
            rows.append({
                "experiment": "C", "world": w, "condition": "same-light", "method": m,
                "task": f"{WORLDS[w]['room']} -> {WORLDS[w]['end']} -> {WORLDS[w]['room']}",
                "trials": len(rs), "tasks": len(ok),
                "success_rate": round(float(np.mean(ok)), 4),
                "collisions": int(sum(r["collisions"] for r in rs)),
                "failures": dict(sorted(fails.items())),
                "final_distance_m_median": round(float(np.median(fd)), 4),
                "final_distance_m_max": round(float(np.max(fd)), 4),
                "deviation_at_turns_m_median": round(float(np.median([r["deviation_at_turns_m"] for r in rs])), 4),
                "deviation_at_turns_m_max": round(float(np.max([r["deviation_at_turns_m"] for r in rs])), 4),
                "max_deviation_m_median": round(float(np.median([r["max_deviation_m"] for r in rs])), 4),
                "nodes_after_merge": len(ctxs[w]["map"].topomap),
                "nodes_before_merge": int(ctxs[w]["map"].topomap.attrs.get("nodes_before_merge", 0)),
                "paths": [r["xy"] for r in rs[:10]],
                "taught": np.round(ctxs[w]["teach"].truth[::5, :2], 3).tolist(),
                "records": [{k: v for k, v in r.items() if k != "xy"} for r in rs],
            })  # fmt: skip
    return rows


# -- the whole bench -----------------------------------------------------------------------------------------
def run_bench(
    out: Path,
    *,
    experiments: Sequence[str] = EXPERIMENTS,
    worlds: Sequence[str] = tuple(WORLDS),
    conditions: Sequence[str] = CONDITIONS,
    descriptors: Sequence[str] = DESCRIPTORS,
    methods: Sequence[str] = METHODS,
    b_trials: int = 20,
    c_trials: int = 10,
    workers: int = 2,
    progress: Callable[[str], None] = lambda s: None,
    on_trial: Callable[[dict], None] = lambda r: None,
) -> dict[str, Any]:
    """Run the chosen experiments; the results document (also written to ``out/image-mcl-bench.json``)."""
    from threadpoolctl import threadpool_limits

    for name, given, known in (("experiment", experiments, EXPERIMENTS), ("world", worlds, WORLDS),
                               ("condition", conditions, CONDITIONS), ("descriptor", descriptors, DESCRIPTORS),
                               ("method", methods, METHODS)):  # fmt: skip
        bad = [g for g in given if g not in known]
        if bad or not given:
            raise ConfigError(f"unknown {name}(s) {', '.join(bad) or '(none given)'}; known: {', '.join(known)}")
    if b_trials < 1 or c_trials < 1:
        raise ConfigError("trials must be >= 1")
    ctxs = {w: prepare(out, w, progress) for w in worlds}
    results: list[dict[str, Any]] = []
    with threadpool_limits(1):
        for w in worlds:
            if "A" in experiments:
                progress(f"{w}: A (retrieval, {len(conditions)} conditions)")
                results.extend(experiment_a(ctxs[w], w, conditions, descriptors))
            if "B" in experiments:
                progress(f"{w}: B ({b_trials} global starts)")
                results.append(experiment_b(ctxs[w], w, b_trials, B_LENGTH))
    if "C" in experiments:
        progress(f"C: {len(worlds) * len(methods) * c_trials} trials of 2 tasks")
        results.extend(experiment_c(ctxs, worlds, methods, c_trials, workers, on_trial))
    doc = {
        "format": "toponav.bench.image-mcl",
        "version": 1,
        "camera": {"kind": "pinhole", "hfov_deg": 60.0, "width": 160, "height": 120},
        "worlds": {w: {"route": WORLDS[w]["route"], "map_nodes": len(ctxs[w]["map"].topomap),
                       "nodes_before_merge": int(ctxs[w]["map"].topomap.attrs.get("nodes_before_merge", 0)),
                       "map_images": len(ctxs[w]["map"].poses),
                       "teach_length_m": round(float(ctxs[w]["teach"].odometry_travel()[-1]), 2)} for w in worlds},
        "success_radius_m": SUCCESS_RADIUS,
        "paper": PAPER,
        "results": results,
    }  # fmt: skip
    import json

    atomic_write_text(out / "image-mcl-bench.json", json.dumps(doc, indent=1))
    return doc


def public(doc: dict[str, Any]) -> dict[str, Any]:
    """The results document without the bulky per-trial traces and paths (what ``--json`` writes)."""
    rows = [{k: v for k, v in r.items() if k not in ("traces", "paths", "taught")} for r in doc["results"]]
    return {**doc, "results": rows}


__all__ = ["CONDITIONS", "DESCRIPTORS", "EXPERIMENTS", "FRONT_CAMERA", "METHODS", "WORLDS", "deviation_at_turns",
           "experiment_a", "experiment_b", "experiment_c", "prepare", "public", "run_bench", "scenario_doc",
           "turn_points"]  # fmt: skip
