"""``toponav bench teach``: the visual path-control paper's experiment, beside the ``metric`` method.

The world is :func:`toponav.sim.worlds.teach_floor.teach_floor` (7 rooms off
one corridor, 15 named places, 6 corridor segments). The scripted teacher
drives one tour over every edge at night (:data:`~toponav.sim.worlds.teach_floor.TOUR`);
its frames' SIFT features are saved with the run. Missions: the paper's
three (a long one across the floor; one that turns right just after leaving
a room; one the paper repeated by day) and a seeded sample of the other named
pairs (``pairs="all"``: every pair). Conditions:

- ``same-light``: the teach run's night lighting;
- ``daylight``: sun through roof lights (the paper's failure after teaching at night);
- ``offset-start``: the robot starts 15 cm to the side of the place and turned by 15 deg;
- ``people``: four people walk the floor (the lidar and the camera see them).

Each (method, condition, mission, seed) is one trial of a one-task scenario;
``place-graph`` gets the teach run (``prior: {kind: teach, run: ...}``),
``metric`` the world map as its grid. Per (method, condition): missions,
success rate (within 0.5 m of the goal), the 90th percentile of the
per-segment maximum deviation from the taught path, collisions and LOST
events. Records are pure functions of the seeds.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.fileio import atomic_write_text
from toponav.core.rng import make_rng
from toponav.core.types import CameraSpec, RobotSpec
from toponav.eval.scenario import ScenarioModel, scenario_from_model
from toponav.io.ros_map import save_ros_map
from toponav.io.teach_run import is_teach_run, save_teach_run
from toponav.sim.camera import DAYLIGHT
from toponav.sim.teacher import teach
from toponav.sim.world import World
from toponav.sim.worlds.teach_floor import TOUR, teach_floor

CONDITIONS = ("same-light", "daylight", "offset-start", "people")
METHODS = ("place-graph", "metric")
PAPER_MISSIONS = (
    ("office-1", "meeting", "long: across the whole floor"),
    ("kitchen", "lab-bench", "turns right just after the kitchen door"),
    ("office-3", "office-1", "the one the paper repeated by day"),
)
SUCCESS_RADIUS = 0.5
TIME_LIMIT_S = 400.0
OFFSET = (0.0, 0.15, np.deg2rad(15.0))


def missions(pairs: int | str, seed: int = 0) -> list[tuple[str, str, str]]:
    """The paper's three missions plus ``pairs`` sampled named pairs (``"all"``: every ordered pair)."""
    names = sorted(set(TOUR))
    out = list(PAPER_MISSIONS)
    taken = {(a, b) for a, b, _ in out}
    rest = [(a, b) for a, b in itertools.permutations(names, 2) if (a, b) not in taken]
    if pairs == "all":
        pick = rest
    else:
        idx = make_rng(seed).choice(len(rest), size=min(int(pairs), len(rest)), replace=False)
        pick = [rest[i] for i in sorted(idx)]
    return out + [(a, b, "named pair") for a, b in pick]


def prepare(out: Path, progress: Callable[[str], None] = lambda s: None) -> tuple[Path, dict[str, Any]]:
    """Write the world and the night teach run (with features) under ``out``; reuse a run already there."""
    from toponav.vision.camera_model import camera_model
    from toponav.vision.features import FeatureExtractor

    g = teach_floor(0)
    world_dir = out / "world"
    save_ros_map(g.world, world_dir / "world.yaml")
    run_dir = out / "teach-run"
    if not is_teach_run(run_dir):
        progress("teaching the tour at night")
        run = teach(
            World(g.world),
            RobotSpec(camera=CameraSpec()),
            {k: np.array(v) for k, v in g.places.items()},
            TOUR,
            make_rng(0),
            meta={"world": "teach-floor", "lighting": "nominal", "seed": 0},
        )
        progress(f"features of {len(run)} frames")
        fx = FeatureExtractor(camera=camera_model(run.camera))
        run = run.with_features([fx(im) for im in run.images])
        save_teach_run(run, run_dir)
    return world_dir / "world.yaml", dict(g.places)


def scenario_doc(
    method: str, condition: str, start: str, goal: str, places: dict, world_yaml: Path, run_dir: Path
) -> dict[str, Any]:
    """The one-task scenario document of a mission."""
    camera: dict[str, Any] = {"every": 2}
    if condition == "daylight":
        camera["lighting"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in DAYLIGHT.__dict__.items()}
    doc: dict[str, Any] = {
        "name": f"teach-{method}-{condition}-{start}-{goal}",
        "world": {"map": str(world_yaml)},
        "tasks": [goal],
        "method": method,
        "robot": {"radius": 0.25, "camera": camera} if method != "metric" else {"radius": 0.25},
        "limits": {"time_per_task_s": TIME_LIMIT_S},
        "success_radius": SUCCESS_RADIUS,
        "trials": 1,
    }
    if condition == "people":
        doc["world"]["people"] = {"count": 4}
    if method == "metric":
        doc["prior"] = {"kind": "grid", "map": str(world_yaml)}
        doc["places"] = {n: {"prior": list(xy), "world": list(xy)} for n, xy in places.items()}
    else:
        doc["prior"] = {"kind": "teach", "run": str(run_dir)}
        doc["places"] = {n: {"world": list(xy)} for n, xy in places.items()}
    doc["start"] = {"place": start, "theta": 0.0}
    return doc


_WORKER: dict[str, Any] = {}


def _init(world_yaml: str, run_dir: str, places: dict) -> None:
    import signal

    import numba

    numba.set_num_threads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER.update(world_yaml=Path(world_yaml), run_dir=Path(run_dir), places=places, world=None)


def run_job(job: tuple[str, str, str, str, int]) -> dict[str, Any]:
    """One trial: ``(method, condition, start, goal, seed)`` -> its task record, labelled."""
    from toponav.eval.runner import run_trial
    from toponav.eval.scenario import Scenario

    method, condition, start, goal, seed = job
    w = _WORKER
    doc = scenario_doc(method, condition, start, goal, w["places"], w["world_yaml"], w["run_dir"])
    model = ScenarioModel.model_validate(doc)
    sc: Scenario = scenario_from_model(model, w["world_yaml"].parent / "bench.yaml")
    if condition == "offset-start":
        # Placed 15 cm to the side of the place and turned by 15 deg; told only the place's name (or, for
        # `metric`, the pose it was meant to be put at).
        from dataclasses import replace

        dx, dy, dth = OFFSET
        true_pose = sc.start_world + np.array([dx, dy, dth])
        sc = replace(sc, start_world=true_pose)
    if not sc.teach_runs:  # `metric` is scored against the same taught path
        from dataclasses import replace

        from toponav.eval.teach_prior import load_cached

        sc = replace(sc, teach_runs=(load_cached(w["run_dir"]),))
    if w["world"] is None:
        w["world"] = World(sc.world)
    res = run_trial(sc, seed, w["world"])
    rec = dict(res.records[0])
    rec.update(method_name=method, condition=condition, mission=f"{start} -> {goal}")
    rec["truth_xy"] = res.truth[:, :2][::5].round(3).tolist()
    return rec


def run_bench(
    out: Path,
    *,
    trials: int = 10,
    pairs: int | str = 6,
    methods: tuple[str, ...] = METHODS,
    conditions: tuple[str, ...] = CONDITIONS,
    workers: int = 2,
    progress: Callable[[str], None] = lambda s: None,
    on_record: Callable[[dict[str, Any]], None] = lambda r: None,
) -> dict[str, Any]:
    """Run the experiment; the results document (see :func:`summarize`)."""
    world_yaml, places = prepare(out, progress)
    run_dir = out / "teach-run"
    # Teach-run places (and the scenario check) need the run loaded once here too.
    ms = missions(pairs)
    jobs = [(m, c, a, b, s) for m in methods for c in conditions for a, b, _ in ms for s in range(trials)]
    progress(f"{len(jobs)} trials")
    records: list[dict[str, Any]] = []
    partial = out / "records.jsonl"  # each trial's record as it finishes (a long run can be read before its end)
    partial.write_text("")
    inner = on_record

    def on_record(rec: dict[str, Any]) -> None:
        with partial.open("a") as f:
            f.write(_dumps_line(rec) + "\n")
        inner(rec)

    if workers <= 1:
        _init(str(world_yaml), str(run_dir), places)
        for j in jobs:
            rec = run_job(j)
            records.append(rec)
            on_record(rec)
    else:
        methods_mp = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver") if "forkserver" in methods_mp else mp.get_context("spawn")
        with ProcessPoolExecutor(
            workers, mp_context=ctx, initializer=_init, initargs=(str(world_yaml), str(run_dir), places)
        ) as pool:
            futs = [pool.submit(run_job, j) for j in jobs]
            for f in as_completed(futs):
                rec = f.result()
                records.append(rec)
                on_record(rec)
    order = {j: i for i, j in enumerate(jobs)}
    records.sort(key=lambda r: order[(r["method_name"], r["condition"], *r["mission"].split(" -> "), r["seed"])])
    doc = summarize(records, ms, trials)
    atomic_write_text(out / "teach-bench.json", _dumps(doc))
    return doc


def summarize(records: list[dict[str, Any]], ms: list, trials: int) -> dict[str, Any]:
    """``{"results": [{"method", "condition", "missions", "success_rate", "max_deviation_m_p90",
    "segments_within_25cm", "collisions", "lost_events", "recoveries"}], "missions": [...], "records": [...]}``."""
    rows = []
    keys = sorted(
        {(r["method_name"], r["condition"]) for r in records},
        key=lambda k: (METHODS.index(k[0]) if k[0] in METHODS else 9, CONDITIONS.index(k[1])),
    )
    for method, cond in keys:
        rs = [r for r in records if r["method_name"] == method and r["condition"] == cond]
        seg = [s["max_m"] for r in rs for s in r.get("teach", {}).get("segments", [])]
        rows.append(
            {
                "method": method,
                "condition": cond,
                "missions": len(rs),
                "success_rate": round(sum(r["success"] for r in rs) / len(rs), 4),
                "max_deviation_m_p90": round(float(np.percentile(seg, 90)), 4) if seg else None,
                "segments_within_25cm": round(float(np.mean(np.array(seg) <= 0.25)), 4) if seg else None,
                "collisions": int(sum(r["collisions"] for r in rs)),
                "lost_events": int(sum(r.get("method", {}).get("lost_events", 0) for r in rs)),
                "recoveries": int(sum(r.get("method", {}).get("recoveries", 0) for r in rs)),
                "failures": dict(sorted(_count(r["reason"] for r in rs if not r["success"]).items())),
            }
        )
    return {
        "format": "toponav.bench.teach",
        "version": 1,
        "world": "teach-floor",
        "trials": trials,
        "success_radius_m": SUCCESS_RADIUS,
        "missions": [{"from": a, "to": b, "what": w} for a, b, w in ms],
        "results": rows,
        "records": [{k: v for k, v in r.items() if k != "truth_xy"} for r in records],
        "trajectories": [
            {
                "method": r["method_name"],
                "condition": r["condition"],
                "mission": r["mission"],
                "seed": r["seed"],
                "xy": r["truth_xy"],
            }
            for r in records
            if r["seed"] == 0 and r.get("truth_xy") and r["mission"] in {f"{a} -> {b}" for a, b, _ in PAPER_MISSIONS}
        ],
    }


def _count(items) -> dict[str, int]:
    out: dict[str, int] = {}
    for i in items:
        out[i] = out.get(i, 0) + 1
    return out


def _dumps_line(rec: dict) -> str:
    import json

    return json.dumps(rec)


def _dumps(doc: dict) -> str:
    import json

    return json.dumps(doc, indent=1)


__all__ = ["CONDITIONS", "METHODS", "PAPER_MISSIONS", "missions", "run_bench", "scenario_doc", "summarize"]
