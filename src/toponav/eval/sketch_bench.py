"""``toponav bench sketch``: the sketch paper's experiment, reproduced in simulation.

For each world, four sketches are drawn as four people of different skill
might (:func:`toponav.sim.sketch_synth.synthesize_sketch`); on each sketch the
robot is sent along a sequence of rooms, one path at a time, each path from a
known start pose (the paper gives the robot a fresh pose guess after every
failure, so every path is an attempt of its own). Every path runs ``trials``
times with ``sketch`` and with ``metric`` (MCL taking the sketch as exact).
The result is the paper's Table I per world (path, length, success/attempts
per sketch, average), the scale-estimation error where the true local scale is
known, and a check that each trajectory is topologically consistent with the
sketch: the true path, drawn on the sketch, winds around every drawn obstacle
as the sketch's own shortest path does.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage

from toponav.core.errors import ConfigError, NoRoute
from toponav.core.fileio import atomic_write_text
from toponav.core.se2 import wrap_angle
from toponav.eval.runner import RunResult, run_scenario
from toponav.eval.scenario import ScenarioModel, scenario_from_model
from toponav.io.ros_map import load_ros_map
from toponav.maps.grid import OccupancyGrid
from toponav.maps.sketch import dominant_direction
from toponav.planning.grid_search import GridPlanner
from toponav.sim.sketch_synth import Sketch, synthesize_sketch, write_sketch_scenario
from toponav.sim.worlds import world_path

METHODS = ("sketch", "metric")

#: The robot of the bench: a 0.25 m disc with a 270-degree, 10 m lidar (Hokuyo-like).
ROBOT = {"radius": 0.25, "max_speed": 0.5, "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0}}


@dataclass(frozen=True)
class SketchSpec:
    """One drawn sketch: its label in the table, quality and seed."""

    label: str
    quality: str
    seed: int


#: Four sketches of a world, as four people might draw it.
SKETCHES = (
    SketchSpec("A", "good", 1),
    SketchSpec("B", "good", 2),
    SketchSpec("C", "fair", 3),
    SketchSpec("D", "poor", 4),
)


@dataclass(frozen=True)
class BenchWorld:
    """A world of the bench: its map, the walls a person would draw, the rooms to visit in order."""

    name: str
    world_yaml: Path
    walls_yaml: Path | None
    places: dict[str, tuple[float, float]]
    route: tuple[str, ...]
    description: str = ""


#: Rooms of the Willow Garage office map (0.05 m/cell, origin at its lower-left corner), in visiting order.
WILLOW_PLACES = {
    "north-corridor": (15.0, 39.7),
    "lobby": (28.0, 35.7),
    "north-west-lab": (11.2, 32.5),
    "meeting-room": (17.0, 22.2),
    "mid-corridor": (27.5, 17.45),
    "east-lab": (42.5, 16.2),
    "south-east-office": (45.0, 3.0),
    "east-corridor": (50.75, 27.2),
}

OFFICE_ROUTE = ("lobby", "lab-1", "office-106", "meeting-e", "office-104", "meeting-c", "lab-3", "office-108")


def bench_worlds(data_dir: Path | None, out_dir: Path) -> tuple[list[BenchWorld], list[str]]:
    """The bench's worlds: the bundled office-loop, and Willow Garage when ``data_dir`` holds it.

    Returns the worlds and notes on any left out.
    """
    notes: list[str] = []
    d = world_path("office-loop")
    office_places = yaml.safe_load((d / "places.yaml").read_text())["places"]
    worlds = [
        BenchWorld(
            "office-loop",
            d / "world.yaml",
            d / "plan.yaml",
            {k: tuple(office_places[k]) for k in OFFICE_ROUTE},
            OFFICE_ROUTE,
            "generated 44 x 26 m office; the sketch draws the plan's walls, the world adds furniture",
        )
    ]
    pgm = None if data_dir is None else Path(data_dir) / "willow-garage" / "willow-full-0.05.pgm"
    if pgm is not None and pgm.is_file():
        wdir = out_dir / "willow-garage"
        wdir.mkdir(parents=True, exist_ok=True)
        yml = wdir / "world.yaml"
        atomic_write_text(
            yml,
            yaml.safe_dump(
                {
                    "image": str(pgm.resolve()),
                    "mode": "trinary",
                    "resolution": 0.05,
                    "origin": [0.0, 0.0, 0.0],
                    "negate": 0,
                    "occupied_thresh": 0.65,
                    "free_thresh": 0.196,
                },
                sort_keys=False,
            ),
        )
        worlds.append(
            BenchWorld(
                "willow-garage",
                yml,
                None,
                dict(WILLOW_PLACES),
                tuple(WILLOW_PLACES),
                "real SLAM map of the Willow Garage office (58 x 47 m); the sketch draws its large walls",
            )
        )
    else:
        notes.append(f"willow-garage left out: {pgm if pgm is not None else 'no --data folder'} not found")
    return worlds, notes


# -- topology check ----------------------------------------------------------------------
def islands(sketch: OccupancyGrid) -> np.ndarray:
    """One point ``(K, 2)`` [m] inside each drawn obstacle that free space surrounds (not the outer walls)."""
    blocked = ~sketch.free
    labels, n = ndimage.label(blocked, structure=np.ones((3, 3), dtype=bool))
    border = set(np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])).tolist())
    pts = []
    for k in range(1, n + 1):
        if k in border:
            continue
        rc = np.argwhere(labels == k)
        if len(rc) < 4:
            continue
        pts.append(sketch.geometry.cell_to_world(rc[len(rc) // 2]))
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def winding_numbers(loop: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Winding number of the closed polyline ``loop`` ``(M, 2)`` around each of ``points`` ``(K, 2)``."""
    if len(points) == 0 or len(loop) < 3:
        return np.zeros(len(points), dtype=np.int64)
    v = loop[None, :, :] - points[:, None, :]
    ang = np.arctan2(v[..., 1], v[..., 0])
    d = np.diff(np.concatenate([ang, ang[:, :1]], axis=1), axis=1)
    d = (d + np.pi) % (2 * np.pi) - np.pi
    return np.rint(d.sum(axis=1) / (2 * np.pi)).astype(np.int64)


def topologically_consistent(path_a: np.ndarray, path_b: np.ndarray, obstacle_points: np.ndarray) -> bool:
    """Whether two paths with common ends pass every obstacle on the same side (same homotopy class)."""
    loop = np.vstack([path_a, path_b[::-1]])
    if len(loop) > 2000:
        loop = loop[np.linspace(0, len(loop) - 1, 2000).astype(int)]
    return bool(np.all(winding_numbers(loop, obstacle_points) == 0))


# -- the experiment ------------------------------------------------------------------------
@dataclass
class PathRun:
    """Results of one path (i -> i+1) of one sketch and method."""

    world: str
    sketch: str
    method: str
    start: str
    goal: str
    length_m: float
    result: RunResult
    consistent: list[bool] = field(default_factory=list)
    scale_errors: list[float] = field(default_factory=list)


QUICK_WORLD = "office-loop"
"""The world ``toponav bench sketch --quick`` runs (unless ``--worlds`` names others)."""


def _world_path(planner: GridPlanner, a, b) -> np.ndarray:
    try:
        return planner.plan(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    except NoRoute as err:
        raise ConfigError(f"bench route: {err}") from None


def _heading(path: np.ndarray, ahead: float = 1.0) -> float:
    d = np.hypot(*(path - path[0]).T)
    i = int(np.searchsorted(d, ahead))
    p = path[min(i, len(path) - 1)]
    return float(math.atan2(p[1] - path[0, 1], p[0] - path[0, 0]))


def true_scales(sketch: Sketch, xy: np.ndarray, phi: float) -> np.ndarray:
    """True local scales ``(N, 2)`` at world points ``xy`` along the axes a navigator with direction ``phi`` uses.

    The navigator's scale axes follow the sketch's detected dominant direction; when that is a quarter turn
    off the warp's own axes, its a is the warp's b.
    """
    true = sketch.warp.local_scale(xy)
    return true[:, ::-1] if abs(wrap_angle(2 * (phi - sketch.warp.rotation))) / 2 > np.pi / 4 else true


def _scale_errors(
    sketch: Sketch, phi: float, truth: np.ndarray, traces: dict[str, np.ndarray], after_m: float
) -> list[float]:
    """Relative errors of the estimated (a, b) against the true local scale, after ``after_m`` of travel."""
    if "scale_a" not in traces or len(truth) < 2:
        return []
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(truth[:, :2], axis=0).T))])
    keep = travelled >= after_m
    if not keep.any():
        return []
    est = np.stack([traces["scale_a"], traces["scale_b"]], axis=-1)[keep]
    true = true_scales(sketch, truth[keep, :2], phi)
    ok = np.all(np.isfinite(est), axis=1)
    return (np.abs(est[ok] / true[ok] - 1.0)).ravel().tolist()


def run_sketch_bench(
    out_dir: str | Path,
    *,
    data_dir: str | Path | None = None,
    worlds: Sequence[str] | None = None,
    sketches: Sequence[SketchSpec] = SKETCHES,
    methods: Sequence[str] = METHODS,
    trials: int = 10,
    paths: int | None = None,
    workers: int | None = None,
    executor=None,
    figures: bool = True,
    params: dict[str, dict[str, Any]] | None = None,
    progress: Callable[[str, int], None] | None = None,
) -> dict[str, Any]:
    """Run the experiment; write ``sketch_bench.json`` and figures under ``out_dir``; return the document.

    Parameters
    ----------
    worlds
        Names to run (default: all available).
    paths
        Use only the first ``paths`` paths of each route (smoke runs).
    executor
        Where the trials run (:mod:`toponav.eval.executors`); None: local worker processes.
    params
        Method name -> parameters overriding its defaults (as a scenario's ``params``).
    progress
        Called with a description and the number of trials just finished.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    available, notes = bench_worlds(None if data_dir is None else Path(data_dir), out)
    if worlds:
        unknown = sorted(set(worlds) - {w.name for w in available})
        if unknown:
            raise ConfigError(
                f"--worlds: unknown or unavailable {', '.join(unknown)}; available: "
                f"{', '.join(w.name for w in available)}"
            )
        available = [w for w in available if w.name in worlds]
    for m in methods:
        if m not in METHODS:
            raise ConfigError(f"--methods: unknown {m!r}; expected some of {', '.join(METHODS)}")
    if trials < 1:
        raise ConfigError(f"--trials: expected >= 1, got {trials}")

    runs: list[PathRun] = []
    sketches_doc: dict[str, Any] = {}
    for bw in available:
        world = load_ros_map(bw.world_yaml)
        walls = load_ros_map(bw.walls_yaml) if bw.walls_yaml is not None else None
        planner = GridPlanner(world, ROBOT["radius"])
        legs = list(zip(bw.route[:-1], bw.route[1:], strict=True))[: paths or None]
        world_paths = [_world_path(planner, bw.places[a], bw.places[b]) for a, b in legs]
        for spec in sketches:
            sk = synthesize_sketch(world, spec.quality, spec.seed, walls=walls)
            phi = dominant_direction(sk.grid)  # as the navigator finds it
            sdir = out / bw.name / f"sketch-{spec.label}"
            base = write_sketch_scenario(
                sdir,
                sk,
                world_yaml=bw.world_yaml,
                places=bw.places,
                start=bw.route[0],
                tasks=list(bw.route[1:]),
                name=f"{bw.name} sketch {spec.label} ({spec.quality})",
                trials=trials,
                extra={"robot": ROBOT, "limits": {"time_per_task_s": 240}, "success_radius": 1.0},
            )
            doc = yaml.safe_load(base.read_text())
            sketches_doc[f"{bw.name}/{spec.label}"] = {
                "quality": spec.quality,
                "seed": spec.seed,
                "scenario": str(base),
                "rotation_deg": math.degrees(sk.warp.rotation),
                "detected_direction_deg": math.degrees(phi),
            }
            obstacle_pts = islands(sk.grid)
            plan_sketch = GridPlanner(sk.grid, 0.05)
            for (a, b), wpath in zip(legs, world_paths, strict=True):
                th = _heading(wpath)
                start_w = [*bw.places[a], th]
                start_s = [*doc["places"][a]["prior"], float(wrap_angle(sk.warp.heading_to_sketch(th)))]
                length = float(np.sum(np.hypot(*np.diff(wpath, axis=0).T)))
                for method in methods:
                    d = dict(doc)
                    d.update(
                        name=f"{bw.name} sketch {spec.label}: {a} -> {b}",
                        start={"world": start_w, "prior": start_s},
                        tasks=[b],
                        method=method,
                        trials=trials,
                        params=dict((params or {}).get(method, {})),
                    )
                    sc = scenario_from_model(ScenarioModel.model_validate(d), base)
                    res = run_scenario(sc, workers=workers, executor=executor)
                    run = PathRun(bw.name, spec.label, method, a, b, length, res)
                    try:
                        ref = plan_sketch.plan(np.array(start_s[:2]), np.array(doc["places"][b]["prior"]))
                    except NoRoute:
                        ref = None
                    for tr in res.trials:
                        rec = tr.records[0]
                        if ref is not None and rec["success"]:
                            drawn = sk.warp.world_to_sketch(tr.truth[:, :2])
                            run.consistent.append(topologically_consistent(drawn, ref, obstacle_pts))
                        if method == "sketch":
                            run.scale_errors.extend(_scale_errors(sk, phi, tr.truth, tr.traces, 5.0))
                    runs.append(run)
                    if progress:
                        progress(f"{bw.name} {spec.label} {method} {a} -> {b}", trials)
            if figures:
                _figures(sdir, bw, world, sk, phi, [r for r in runs if r.world == bw.name and r.sketch == spec.label])
            # Written after every sketch, so that a long run stopped halfway keeps what it measured.
            doc = _document(runs, sketches_doc, notes, trials)
            atomic_write_text(out / "sketch_bench.json", json.dumps(doc, indent=2) + "\n")
    doc = _document(runs, sketches_doc, notes, trials)
    atomic_write_text(out / "sketch_bench.json", json.dumps(doc, indent=2) + "\n")
    return doc


def _figures(
    sdir: Path, bw: BenchWorld, world: OccupancyGrid, sk: Sketch, phi: float, runs: list[PathRun]
) -> None:
    from toponav.viz.sketch import plot_scale_trace, plot_sketch_runs

    for method in {r.method for r in runs}:
        mine = [r for r in runs if r.method == method]
        truths, ests, ok = [], [], []
        for r in mine:
            for tr in r.result.trials:
                truths.append(tr.truth)
                ests.append(tr.estimate)
                ok.append(bool(tr.records[0]["success"]))
        places_s = {n: sk.warp.world_to_sketch(np.asarray(p, dtype=np.float64)) for n, p in bw.places.items()}
        plot_sketch_runs(
            sdir / f"trajectories_{method}.png",
            world=world,
            sketch=sk.grid,
            places_world={n: np.asarray(p, dtype=np.float64) for n, p in bw.places.items()},
            places_sketch=places_s,
            truths=truths,
            estimates=ests,
            success=ok,
            title=f"{bw.name}, sketch {sk.quality} (seed {sk.seed}): {method}",
        )
    sk_runs = [r for r in runs if r.method == "sketch"]
    if sk_runs:
        # Scale estimates over the whole route, first trial of each path, back to back.
        seg_t, seg_est, seg_true = [], [], []
        t0 = 0.0
        for r in sk_runs:
            tr = r.result.trials[0]
            if "scale_a" not in tr.traces or not len(tr.truth):
                continue
            n, dt = len(tr.truth), r.result.scenario.dt
            seg_t.append(t0 + dt * np.arange(n))
            seg_est.append(np.stack([tr.traces["scale_a"], tr.traces["scale_b"]], axis=-1))
            seg_true.append(true_scales(sk, tr.truth[:, :2], phi))
            t0 += dt * n
        if seg_t:
            true = np.vstack(seg_true)
            plot_scale_trace(
                sdir / "scales.png",
                t=np.concatenate(seg_t),
                estimate=np.vstack(seg_est),
                truth=true,
                title=f"{bw.name}, sketch {sk.quality}: estimated vs true local scale (first trial of each path)",
            )


def _rate(results: list[PathRun]) -> tuple[int, int]:
    s = sum(sum(r["success"] for r in run.result.records) for run in results)
    n = sum(len(run.result.records) for run in results)
    return s, n


def _document(runs: list[PathRun], sketches: dict[str, Any], notes: list[str], trials: int) -> dict[str, Any]:
    rows = []
    for r in runs:
        recs = r.result.records
        succ = [x for x in recs if x["success"]]
        reasons: dict[str, int] = {}
        for x in recs:
            if not x["success"]:
                reasons[x["reason"]] = reasons.get(x["reason"], 0) + 1
        rows.append(
            {
                "world": r.world,
                "sketch": r.sketch,
                "quality": sketches[f"{r.world}/{r.sketch}"]["quality"],
                "method": r.method,
                "path": f"{r.start} -> {r.goal}",
                "length_m": round(r.length_m, 2),
                "successes": len(succ),
                "attempts": len(recs),
                "mean_time_s": float(np.mean([x["time_s"] for x in succ])) if succ else None,
                "mean_path_length_m": float(np.mean([x["path_length_m"] for x in succ])) if succ else None,
                "failures_by_reason": dict(sorted(reasons.items())),
                "topologically_consistent": sum(r.consistent),
                "consistency_checked": len(r.consistent),
                "scale_error_median": float(np.median(r.scale_errors)) if r.scale_errors else None,
            }
        )
    summary: dict[str, Any] = {}
    for world in sorted({r.world for r in runs}):
        for method in sorted({r.method for r in runs}):
            per_sketch = {}
            for label in sorted({r.sketch for r in runs if r.world == world}):
                mine = [r for r in runs if r.world == world and r.method == method and r.sketch == label]
                s, n = _rate(mine)
                errs = [e for r in mine for e in r.scale_errors]
                cons = [c for r in mine for c in r.consistent]
                per_sketch[label] = {
                    "quality": sketches[f"{world}/{label}"]["quality"],
                    "success_rate": s / n if n else None,
                    "successes": s,
                    "attempts": n,
                    "scale_error_median": float(np.median(errs)) if errs else None,
                    "topologically_consistent": (sum(cons) / len(cons)) if cons else None,
                }
            summary.setdefault(world, {})[method] = per_sketch
    by_quality: dict[str, Any] = {}
    for method in sorted({r.method for r in runs}):
        for q in sorted({v["quality"] for v in sketches.values()}):
            mine = [r for r in runs if r.method == method and sketches[f"{r.world}/{r.sketch}"]["quality"] == q]
            s, n = _rate(mine)
            errs = [e for r in mine for e in r.scale_errors]
            by_quality.setdefault(method, {})[q] = {
                "success_rate": s / n if n else None,
                "successes": s,
                "attempts": n,
                "scale_error_median": float(np.median(errs)) if errs else None,
            }
    return {
        "format": "toponav.bench.sketch",
        "version": 1,
        "trials": trials,
        "sketches": sketches,
        "notes": notes,
        "by_quality": by_quality,
        "summary": summary,
        "rows": rows,
    }
