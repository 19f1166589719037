"""``toponav bench qualitative``: the qualitative-localization paper's experiments on the teach floor.

The world is :func:`toponav.sim.worlds.teach_floor.teach_floor`; the camera a
320 x 240 forward pinhole of 90 deg (the paper's wide-angle Canon on a
Pioneer). Teach runs are driven on the fly by the scripted teacher under the
nominal lighting (``prior: {kind: teach, route: [...]}``).

- **A, loop closures**: three teach runs with revisits, of about 38, 82 and
  98 m (:data:`SEQUENCES`, named after the paper's Museum, Gostai and Lab
  sequences). Condition ``mapping``: the closures the map builder accepts
  on the run itself (the paper's Table I), scored against the true poses:
  a node is a true revisit when an earlier node (more than
  ``exclude_recent`` nodes back) lies within 0.5 m and 20 deg; a closure is
  false when it puts the robot more than 1 m from where it is, or its
  heading (the place's, turned by the image shift) more than 15 deg off. Conditions
  ``same-light``, ``daylight``, ``people``: the ``qualitative`` navigator
  replays the run's route in those conditions and every processed image is
  scored (a true revisit when a map node lies within 0.5 m and 20 deg of
  the true pose; false as above). ``missed_pct`` = missed / true revisits,
  ``false_pct`` = false / accepted closures, ``ms_per_image`` end to end
  (ORB, words, filter, RANSAC) in CPU time of the thread (the machines these
  run on are shared; wall time there says more about the other jobs).
- **B, the Fig. 4 replay** (:data:`REPLAY`, about 26 m, into the kitchen and
  back) with the odometry noise raised :data:`ODOM_FACTOR` times:
  ``qualitative``, the same navigator with vision off
  (``qualitative-vision-off``) and ``metric`` (MCL on the true map).
  Success: every task reached (within 0.5 m) without collision;
  ``max_deviation_m`` the largest distance from the taught path over the seeds.
- **C, the shortcut** (:data:`SHORTCUT`): the teacher drives east, back west
  and east again; the task is the last place. Success: reached, and the true
  path shorter than 60 % of the taught one (the loop skipped through a
  closure edge).
- **D, robustness** on the B replay (same raised noise): ``daylight``,
  ``people`` (four walking), ``blackout`` (the camera black for 2 s at 15 s).

Records are pure functions of the seeds.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.fileio import atomic_write_text
from toponav.eval.scenario import ScenarioModel, scenario_from_model
from toponav.io.ros_map import save_ros_map
from toponav.sim.camera import DAYLIGHT
from toponav.sim.worlds.teach_floor import teach_floor

SEQUENCES: dict[str, list[str]] = {
    "museum": ["hall-west", "hall-15", "hall-3", "hall-15"],
    "gostai": ["hall-west", "hall-east", "hall-west", "hall-east", "hall-9"],
    "lab": [
        "hall-west",
        "hall-12",
        "lab-desk",
        "lab-bench",
        "lab-desk",
        "hall-12",
        "hall-west",
        "hall-15",
        "office-3",
        "hall-15",
        "hall-east",
        "hall-west",
        "hall-15",
    ],
}
"""The loop-closure sequences (teach routes with revisits)."""
REPLAY = ["hall-west", "hall-9", "kitchen", "hall-9", "hall-21"]
SHORTCUT = ["hall-west", "hall-12", "hall-3", "hall-15"]
ODOM_FACTOR = 4.0
CAMERA = {"kind": "pinhole", "width": 320, "height": 240, "n_cameras": 1, "hfov_deg": 90.0, "vfov_deg": 70.0,
          "every": 2}  # fmt: skip
SUCCESS_RADIUS = 0.5
MAX_DEVIATION = 0.3
SHORTCUT_RATIO = 0.6
BLACKOUT = (15.0, 17.0)
CONDITIONS_A = ("mapping", "same-light", "daylight", "people")
CONDITIONS_D = ("daylight", "people", "blackout")
METHODS_B = ("qualitative", "qualitative-vision-off", "metric")
PAPER_TABLE = [
    {"sequence": "museum", "images": 112, "distance_m": 38, "true_closures": 14, "missed_pct": 7.0,
     "false_pct": 0.0, "ms_per_image": 19.0},
    {"sequence": "gostai", "images": 169, "distance_m": 82, "true_closures": 25, "missed_pct": 0.0,
     "false_pct": 3.84, "ms_per_image": 15.0},
    {"sequence": "lab", "images": 350, "distance_m": 98, "true_closures": 9, "missed_pct": 22.0,
     "false_pct": 11.0, "ms_per_image": 16.0},
]  # fmt: skip
"""The paper's Table I (new LCDS; 320 x 240 images, Xeon 3 GHz)."""

REVISIT_M, REVISIT_RAD = 0.5, math.radians(20.0)
FALSE_M, FALSE_RAD = 1.0, math.radians(15.0)


def jobs(trials: int, quick: bool) -> list[tuple[str, str, str, str, int]]:
    """``(experiment, sequence, condition, method, seed)`` for every trial."""
    out: list[tuple[str, str, str, str, int]] = []
    seqs = ["museum"] if quick else list(SEQUENCES)
    for s in seqs:
        for c in CONDITIONS_A:
            out.append(("A", s, c, "qualitative", 0))
    for m in METHODS_B:
        out += [("B", "replay", f"odometry-x{ODOM_FACTOR:g}", m, k) for k in range(trials)]
    out += [("C", "shortcut", "same-light", "qualitative", k) for k in range(trials)]
    for c in CONDITIONS_D:
        out += [("D", "replay", c, "qualitative", k) for k in range(trials)]
    return out


def _route(sequence: str) -> list[str]:
    return {"replay": REPLAY, "shortcut": SHORTCUT}.get(sequence) or SEQUENCES[sequence]


def scenario_doc(experiment: str, sequence: str, condition: str, method: str, world_yaml: Path) -> dict[str, Any]:
    """The scenario document of one trial."""
    g = teach_floor(0)
    route = _route(sequence)
    tasks = [route[-1]] if experiment == "C" else [n for i, n in enumerate(route[1:]) if n != route[i]]
    cam: dict[str, Any] = dict(CAMERA)
    if condition == "daylight":
        cam["lighting"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in DAYLIGHT.__dict__.items()}
    robot: dict[str, Any] = {"radius": 0.25}
    if method != "metric":
        robot["camera"] = cam
    doc: dict[str, Any] = {
        "name": f"qualitative-{experiment}-{sequence}-{condition}-{method}",
        "world": {"map": str(world_yaml)},
        "tasks": tasks,
        "method": "qualitative" if method.startswith("qualitative") else method,
        "robot": robot,
        "limits": {"time_per_task_s": 300.0},
        "success_radius": SUCCESS_RADIUS,
        "trials": 1,
        "start": {"place": route[0], "theta": 0.0},
    }
    if method == "qualitative-vision-off":
        doc["params"] = {"vision": False}
    names = list(dict.fromkeys(route))
    if method == "metric":
        doc["prior"] = {"kind": "grid", "map": str(world_yaml)}
        doc["places"] = {n: {"prior": list(g.places[n]), "world": list(g.places[n])} for n in names}
    else:
        doc["prior"] = {"kind": "teach", "route": route, "seed": 0}
        doc["places"] = {n: {"world": list(g.places[n])} for n in names}
    if condition == "people":
        doc["world"]["people"] = {"count": 4}
    if condition == "blackout":
        doc["faults"] = {"camera_blackout": {"at_s": BLACKOUT[0], "duration_s": BLACKOUT[1] - BLACKOUT[0]}}
    if experiment in ("B", "D"):
        base = ScenarioModel.model_validate(doc).robot.odom_noise
        doc["robot"]["odom_noise"] = [ODOM_FACTOR * a for a in base]
    return doc


def _ang(a):
    return np.abs((np.asarray(a) + np.pi) % (2 * np.pi) - np.pi)


def mapping_closures(qmap, exclude_recent: int) -> dict[str, Any]:
    """The map builder's own closures against the teach run's true poses."""
    run = qmap.runs[0]
    tr = run.truth[qmap.node_frame]
    n = len(tr)
    revisit = np.zeros(n, dtype=bool)
    for i in range(exclude_recent, n):
        d = np.hypot(*(tr[: i - exclude_recent + 1, :2] - tr[i, :2]).T)
        dth = _ang(tr[: i - exclude_recent + 1, 2] - tr[i, 2])
        revisit[i] = bool(np.any((d <= REVISIT_M) & (dth <= REVISIT_RAD)))
    false = 0
    closed = np.zeros(n, dtype=bool)
    for c in qmap.closures:
        d = float(np.hypot(*(tr[c.node, :2] - tr[c.match, :2])))
        if d > FALSE_M or float(_ang(tr[c.match, 2] + c.dtheta - tr[c.node, 2])) > FALSE_RAD:
            false += 1
        else:
            closed[c.node] = True
    n_rev = int(revisit.sum())
    return {
        "images": n,
        "distance_m": round(float(run.odometry_travel()[-1]), 1),
        "true_closures": n_rev,
        "closures": len(qmap.closures),
        "missed_pct": round(100.0 * float(np.sum(revisit & ~closed)) / n_rev, 2) if n_rev else 0.0,
        "false_pct": round(100.0 * false / len(qmap.closures), 2) if qmap.closures else 0.0,
        "ms_per_image": round(float(qmap.ms_per_image), 2),
    }


def replay_closures(qmap, res) -> dict[str, Any]:
    """Closures the navigator accepted on a replay, against the true poses of each processed image."""
    run = qmap.runs[0]
    nodes = run.truth[qmap.node_frame]
    proc = np.asarray(res.traces.get("processed", []), dtype=np.float64) == 1.0
    cnode = np.asarray(res.traces.get("closure_node", []), dtype=np.float64)
    cdth = np.asarray(res.traces.get("closure_dtheta", np.zeros(len(cnode))), dtype=np.float64)
    truth = res.truth
    n_rev = missed = false = closures = 0
    for k in np.flatnonzero(proc):
        p = truth[k]
        d = np.hypot(*(nodes[:, :2] - p[:2]).T)
        rev = bool(np.any((d <= REVISIT_M) & (_ang(nodes[:, 2] - p[2]) <= REVISIT_RAD)))
        c = int(cnode[k]) if np.isfinite(cnode[k]) else -1
        ok = False
        if c >= 0:
            closures += 1
            if d[c] > FALSE_M or float(_ang(nodes[c, 2] + cdth[k] - p[2])) > FALSE_RAD:
                false += 1
            else:
                ok = True
        if rev:
            n_rev += 1
            missed += int(not ok)
    return {
        "images": int(proc.sum()),
        "true_closures": n_rev,
        "closures": closures,
        "missed_pct": round(100.0 * missed / n_rev, 2) if n_rev else 0.0,
        "false_pct": round(100.0 * false / closures, 2) if closures else 0.0,
        "closure_rate": round(closures / max(int(proc.sum()), 1), 4),
    }


_WORKER: dict[str, Any] = {}


def _init(world_yaml: str) -> None:
    import signal

    import cv2
    import numba

    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER.update(world_yaml=Path(world_yaml), world=None)


def run_job(job: tuple[str, str, str, str, int]) -> dict[str, Any]:
    """One trial (or, for A ``mapping``, one map build) -> its labelled record."""
    from toponav.eval.runner import run_trial
    from toponav.navigation.qualitative import QualitativeConfig, qualitative_map
    from toponav.sim.world import World

    experiment, sequence, condition, method, seed = job
    wy = _WORKER["world_yaml"]
    doc = scenario_doc(experiment, sequence, "same-light" if condition == "mapping" else condition, method, wy)
    sc = scenario_from_model(ScenarioModel.model_validate(doc), wy.parent / "bench.yaml")
    rec: dict[str, Any] = {"experiment": experiment, "sequence": sequence, "condition": condition,
                           "method": method, "seed": seed}  # fmt: skip
    cfg = QualitativeConfig()
    if condition == "mapping":
        qmap = qualitative_map(sc.teach_runs, cfg.map_config())
        rec.update(mapping_closures(qmap, int(cfg.map_config().closure.exclude_recent)))
        rec["map_closures"] = [[c.node, c.match] for c in qmap.closures]
        return rec
    if _WORKER["world"] is None:
        _WORKER["world"] = World(sc.world)
    if not sc.teach_runs:  # `metric`: scored against the same taught path
        from dataclasses import replace

        qdoc = scenario_doc(experiment, sequence, condition, "qualitative", wy)
        qsc = scenario_from_model(ScenarioModel.model_validate(qdoc), wy.parent / "bench.yaml")
        sc = replace(sc, teach_runs=qsc.teach_runs)
    res = run_trial(sc, seed, _WORKER["world"])
    recs = res.records
    rec["success"] = bool(all(r["success"] for r in recs))
    rec["reasons"] = [r["reason"] for r in recs]
    devs = [r.get("teach", {}).get("max_deviation_m") for r in recs]
    devs = [d for d in devs if d is not None]
    rec["max_deviation_m"] = round(float(max(devs)), 4) if devs else None
    rec["path_length_m"] = round(float(sum(r["path_length_m"] for r in recs)), 3)
    rec["taught_length_m"] = round(float(sc.teach_runs[0].odometry_travel()[-1]), 3) if sc.teach_runs else None
    figs = [r.get("method", {}) for r in recs]
    n_img = sum(f.get("images", 0.0) for f in figs)
    if n_img:
        rec["ms_per_image"] = round(sum(f.get("ms_per_image", 0.0) * f.get("images", 0.0) for f in figs) / n_img, 2)
        rec["closure_rate"] = round(sum(f.get("closures", 0.0) for f in figs) / n_img, 4)
    if method == "qualitative" and sc.teach_runs:
        qmap = qualitative_map(sc.teach_runs, cfg.map_config())
        if experiment == "A":
            rec.update(replay_closures(qmap, res))
        if experiment == "C":
            rec["shortcut"] = bool(rec["path_length_m"] < SHORTCUT_RATIO * rec["taught_length_m"])
            rec["success"] = bool(rec["success"] and rec["shortcut"])
    if experiment in ("B", "D") and rec["max_deviation_m"] is not None:
        rec["within_deviation"] = bool(rec["max_deviation_m"] <= MAX_DEVIATION)
    rec["xy"] = res.truth[::10, :2].round(3).tolist()
    if sc.teach_runs and sc.teach_runs[0].truth is not None and seed == 0:
        rec["taught_xy"] = sc.teach_runs[0].truth[::10, :2].round(3).tolist()
    return rec


def summarize(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One result row per (experiment, sequence, condition, method)."""
    keys = list(dict.fromkeys((r["experiment"], r["sequence"], r["condition"], r["method"]) for r in records))
    rows = []
    for key in keys:
        rs = [r for r in records if (r["experiment"], r["sequence"], r["condition"], r["method"]) == key]
        e = key[0]
        row: dict[str, Any] = dict(zip(("experiment", "sequence", "condition", "method"), key))
        row["trials"] = len(rs)
        row["missed_pct"] = rs[0].get("missed_pct") if e == "A" else None
        row["false_pct"] = rs[0].get("false_pct") if e == "A" else None
        ms = [r["ms_per_image"] for r in rs if r.get("ms_per_image") is not None]
        row["ms_per_image"] = round(float(np.mean(ms)), 2) if ms else None
        row["success_rate"] = None if key[2] == "mapping" else round(sum(r["success"] for r in rs) / len(rs), 4)
        devs = [r["max_deviation_m"] for r in rs if r.get("max_deviation_m") is not None]
        row["max_deviation_m"] = round(float(max(devs)), 4) if devs else None
        cr = [r["closure_rate"] for r in rs if r.get("closure_rate") is not None]
        row["closure_rate"] = round(float(np.mean(cr)), 4) if cr else None
        if e == "A":
            for k in ("images", "true_closures", "closures", "distance_m"):
                if k in rs[0]:
                    row[k] = rs[0][k]
        if e in ("B", "D"):
            row["within_deviation_rate"] = round(sum(bool(r.get("within_deviation")) for r in rs) / len(rs), 4)
        if e == "C":
            row["shortcut_rate"] = round(sum(bool(r.get("shortcut")) for r in rs) / len(rs), 4)
        rows.append(row)
    return rows


def run_bench(
    out: Path,
    *,
    trials: int = 10,
    quick: bool = False,
    workers: int = 2,
    progress: Callable[[str], None] = lambda s: None,
    on_record: Callable[[dict[str, Any]], None] = lambda r: None,
) -> dict[str, Any]:
    """Run the experiments; the results document, also written to ``out/qualitative-bench.json``."""
    out.mkdir(parents=True, exist_ok=True)
    world_yaml = out / "world" / "world.yaml"
    save_ros_map(teach_floor(0).world, world_yaml)
    js = jobs(trials, quick)
    progress(f"{len(js)} trials")
    records: list[dict[str, Any]] = []
    partial = out / "records.jsonl"  # each trial's record as it finishes (a long run can be read before its end)
    partial.write_text("")
    inner = on_record

    def on_record(rec: dict[str, Any]) -> None:
        with partial.open("a") as f:
            f.write(json.dumps({k: v for k, v in rec.items() if k not in ("xy", "taught_xy")}) + "\n")
        inner(rec)

    if workers <= 1:
        _init(str(world_yaml))
        for j in js:
            rec = run_job(j)
            records.append(rec)
            on_record(rec)
    else:
        names = mp.get_all_start_methods()
        ctx = mp.get_context("forkserver") if "forkserver" in names else mp.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init, initargs=(str(world_yaml),)) as pool:
            futs = [pool.submit(run_job, j) for j in js]
            for f in as_completed(futs):
                rec = f.result()
                records.append(rec)
                on_record(rec)
    order = {j: i for i, j in enumerate(js)}
    records.sort(key=lambda r: order[(r["experiment"], r["sequence"], r["condition"], r["method"], r["seed"])])
    doc = {
        "format": "toponav.bench.qualitative",
        "version": 1,
        "world": "teach-floor",
        "camera": {k: v for k, v in CAMERA.items() if k != "every"},
        "trials": trials,
        "quick": quick,
        "odometry_factor": ODOM_FACTOR,
        "paper": PAPER_TABLE,
        "results": summarize(records),
        "records": [{k: v for k, v in r.items() if k not in ("xy", "taught_xy")} for r in records],
        "taught": list(
            {
                r["sequence"]: {"sequence": r["sequence"], "xy": r["taught_xy"]} for r in records if r.get("taught_xy")
            }.values()
        ),
        "trajectories": [
            {k: r[k] for k in ("experiment", "sequence", "condition", "method", "seed", "xy")}
            for r in records
            if r.get("xy") and r["seed"] == 0
        ],
    }
    atomic_write_text(out / "qualitative-bench.json", json.dumps(doc, indent=1))
    tables = markdown(doc)
    atomic_write_text(out / "qualitative-bench.md", "\n\n".join(f"### {k}\n\n{v}" for k, v in tables.items()) + "\n")
    return doc


def _v(x, fmt: str = "{:.1f}") -> str:
    return "-" if x is None else fmt.format(x)


def markdown(doc: dict[str, Any]) -> dict[str, str]:
    """Markdown tables of a results document, by experiment (``"A"`` .. ``"D"``): A beside the paper's Table I."""
    rows = doc["results"]
    paper = {p["sequence"]: p for p in doc.get("paper", PAPER_TABLE)}
    out: dict[str, str] = {}
    lines = [
        "| sequence | condition | images | distance [m] | true closures | missed % | false % | ms / image"
        " | paper: images / m / true | paper: missed % | paper: false % | paper: ms / image |",
        "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for r in (r for r in rows if r["experiment"] == "A"):
        p = paper.get(r["sequence"], {})
        mapping = r["condition"] == "mapping"
        lines.append(
            f"| {r['sequence']} | {r['condition']} | {r.get('images', '-')} | {r.get('distance_m', '-')}"
            f" | {r.get('true_closures', '-')} | {_v(r['missed_pct'])} | {_v(r['false_pct'])} | {_v(r['ms_per_image'])}"
            + (
                f" | {p['images']} / {p['distance_m']} / {p['true_closures']} | {p['missed_pct']:g}"
                f" | {p['false_pct']:g} | {p['ms_per_image']:g} |"
                if mapping and p
                else " | | | | |"
            )
        )
    out["A"] = "\n".join(lines)
    for e, extra in (("B", "within_deviation_rate"), ("C", "shortcut_rate"), ("D", "within_deviation_rate")):
        head = {"within_deviation_rate": "within 0.3 m", "shortcut_rate": "shortcut taken"}[extra]
        lines = [
            f"| sequence | condition | method | seeds | success | {head} | max deviation [m] | closure rate"
            " | ms / image |",
            "|---|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for r in (r for r in rows if r["experiment"] == e):
            lines.append(
                f"| {r['sequence']} | {r['condition']} | {r['method']} | {r['trials']}"
                f" | {_v(r['success_rate'], '{:.0%}')} | {_v(r.get(extra), '{:.0%}')}"
                f" | {_v(r['max_deviation_m'], '{:.3f}')}"
                f" | {_v(r.get('closure_rate'), '{:.0%}')} | {_v(r['ms_per_image'])} |"
            )
        out[e] = "\n".join(lines)
    return out


__all__ = [
    "CONDITIONS_A",
    "CONDITIONS_D",
    "METHODS_B",
    "PAPER_TABLE",
    "REPLAY",
    "SEQUENCES",
    "SHORTCUT",
    "jobs",
    "mapping_closures",
    "markdown",
    "replay_closures",
    "run_bench",
    "run_job",
    "scenario_doc",
    "summarize",
]
