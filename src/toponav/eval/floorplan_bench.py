"""The floor-plan experiment: ``topometric`` against ``metric`` in buildings that differ from their plans.

The experiment of cognitive navigation using a floor plan, reproduced in
simulation. Each *world* is a plan and the building it stands for, built by
:func:`toponav.sim.perturb.perturb_plan`: walls 0.2..0.5 m off, a door closed
(one no route needs, in sight of a route), furniture and cubicles the plan
lacks, a scale error of 1 %, and people walking
(:mod:`toponav.sim.people`). Each *route* is a start and a sequence of goal
places (chained tasks) of at least 100 m through at least 4 junctions. Both
methods get the same plan (``metric`` takes it as an exact map), the same
start pose in the plan frame, the same goals by name and plan position, and
run the same seeds; a task succeeds when the true robot comes within
``success_radius`` of the goal's world position, in time, without a
collision (see :mod:`toponav.eval.runner`).

Worlds (:data:`WORLDS`):

``hospital-section``
    The real CAD plan ``stage-floorplans/hospital_section.png`` (49 x 20 m,
    read at run time from the data folder, imported with
    :func:`~toponav.maps.floorplan.import_floorplan`); furniture and cubicle
    clusters generated.
``office-loop``, ``office-comb``, ``office-open``
    The bundled generated offices: the plan is the architect's plan, the
    furniture and cubicles are the generator's own.

:func:`run_bench` runs the experiment and returns its document (JSON-ready);
:func:`write_figures` draws, for each route, the trajectories of both
methods over the world (truth) and over the plan (belief).
"""

from __future__ import annotations

import math
import os
import zlib
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from toponav.core.errors import ConfigError, ScenarioError
from toponav.core.rng import make_rng
from toponav.eval.runner import RunResult, TrialResult, run_scenario
from toponav.eval.scenario import (
    LimitsModel,
    PeopleModel,
    PlaceModel,
    PriorModel,
    Scenario,
    ScenarioModel,
    StartModel,
    WorldModel,
    scenario_from_model,
)
from toponav.io.ros_map import load_ros_map, save_ros_map
from toponav.maps.grid import OccupancyGrid
from toponav.planning.route import plan_route
from toponav.sim.perturb import PerturbConfig, PerturbedWorld, perturb_plan
from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap
from toponav.topology.graph import TopoMap

FORMAT = "toponav.bench.floorplan"
METHODS = ("topometric", "metric")
DEFAULT_WORLDS = ("hospital-section", "office-loop", "office-comb", "office-open")
QUICK_WORLD = "office-loop"
"""The world ``toponav bench floorplan --quick`` runs (unless ``--worlds`` names others)."""
ROBOT_RADIUS = 0.25


def default_data_dir() -> Path:
    """The shared data folder when ``--data`` is not given: ``$TOPONAV_DATA`` when set, else
    ``../shared/data`` from the working directory when it exists, else ``../shared/data`` beside
    the source checkout (an editable install run from elsewhere)."""
    env = os.environ.get("TOPONAV_DATA")
    if env:
        return Path(env)
    here = Path.cwd().parent / "shared" / "data"
    if here.is_dir():
        return here
    return Path(__file__).resolve().parents[3].parent / "shared" / "data"


@dataclass(frozen=True)
class BenchWorld:
    """A world of the experiment: where its plan comes from, its routes, its people."""

    name: str
    description: str
    source: str
    routes: dict[str, tuple[str, ...]]
    people: int
    load: Callable[[Path], tuple[OccupancyGrid, dict[str, np.ndarray], np.ndarray | None, str]]
    perturb: PerturbConfig = PerturbConfig()


def _load_generated(name: str) -> Callable[[Path], tuple]:
    def load(_data: Path):
        from toponav.sim.worlds import world_path

        d = world_path(name)
        plan = load_ros_map(d / "plan.yaml")
        world = load_ros_map(d / "world.yaml")
        doc = yaml.safe_load((d / "scenario.yaml").read_text())
        places = {k: np.array(v["prior"], dtype=np.float64) for k, v in doc["places"].items()}
        clutter = world.occupied & plan.free
        return plan, places, clutter, f"bundled world {name} (plan.yaml, furniture of world.yaml)"

    return load


HOSPITAL_SECTION_RESOLUTION = 0.0455
"""m/pixel of ``hospital_section.png``: it is a pixel-for-pixel crop of ``hospital.png`` (template
matching finds it at scale 1.0), whose scale bar gives 0.0455 m/pixel (a 49 x 20 m section). Its
Stage world file's ``size [40 18]`` squeezes it by 19 % in x and 10 % in y, to doors of 0.6 m."""

HOSPITAL_SECTION_PLACES = {
    "ward-west": (3.4, 7.0),
    "ward-east": (44.4, 17.3),
    "theatre-south": (27.0, 1.4),
    "office-north": (11.1, 17.5),
    "room-southwest": (13.8, 5.7),
    "room-northeast": (41.4, 17.7),
    "lab-centre": (19.5, 10.2),
    "store-south": (35.7, 1.7),
}


def _load_hospital_section(data: Path):
    from toponav.maps.floorplan import import_floorplan

    path = data / "stage-floorplans" / "hospital_section.png"
    if not path.is_file():
        raise ConfigError(f"{path}: plan image not found (give the data folder with --data)")
    fp = import_floorplan(path, HOSPITAL_SECTION_RESOLUTION)
    places = {k: np.array(v, dtype=np.float64) for k, v in HOSPITAL_SECTION_PLACES.items()}
    return fp.grid, places, None, f"real plan {path.name} at {HOSPITAL_SECTION_RESOLUTION:.5f} m/px"


WORLDS: dict[str, BenchWorld] = {
    "hospital-section": BenchWorld(
        "hospital-section",
        "49 x 20 m hospital section, real CAD plan; generated cubicles and furniture",
        "stage-floorplans/hospital_section.png",
        {
            "west-east-south-north": ("ward-west", "ward-east", "theatre-south", "office-north", "ward-west"),
            "southwest-northeast-lab": ("room-southwest", "room-northeast", "lab-centre", "store-south", "ward-west"),
        },
        people=8,
        load=_load_hospital_section,
    ),
    "office-loop": BenchWorld(
        "office-loop",
        "44 x 26 m generated office, corridor loop",
        "bundled office-loop",
        {
            "loop-a": ("lobby", "lab-3", "lab-1", "office-109", "office-106"),
        },
        people=6,
        load=_load_generated("office-loop"),
    ),
    "office-comb": BenchWorld(
        "office-comb",
        "48 x 28 m generated office, main corridor with four wings",
        "bundled office-comb",
        {
            "comb-a": ("lobby", "meeting-f", "kitchen", "office-122", "corridor-west-end"),
        },
        people=6,
        load=_load_generated("office-comb"),
    ),
    "office-open": BenchWorld(
        "office-open",
        "46 x 30 m generated office, open-plan cubicles",
        "bundled office-open",
        {
            "open-a": ("lobby", "office-108", "open-plan-west", "office-106", "office-101"),
        },
        people=6,
        load=_load_generated("office-open"),
    ),
}


@dataclass(frozen=True)
class BenchConfig:
    """What :func:`run_bench` runs.

    Parameters
    ----------
    worlds
        World names (:data:`WORLDS`).
    methods
        Navigation methods compared.
    trials
        Trials (seeds ``0..trials-1``) per method and route.
    routes
        Optional ``world -> {route name: places}`` replacing the worlds' own routes.
    max_legs
        Keep only the first this many legs of each route (None: all).
    workers
        Worker processes per run (None: all cores).
    executor
        Where the trials run (:mod:`toponav.eval.executors`); None: local worker processes.
    seed
        Seed of the worlds' perturbations (the trials' seeds are their own).
    data_dir
        The shared data folder (real plans); None: :func:`default_data_dir`.
    people
        People per world, overriding the worlds' own counts (0: nobody).
    time_per_task_s
        Simulated time limit per task [s].
    success_radius
        Goal radius [m] in the world frame (the scenario default, 1 m: the plan is 1 % off in
        scale, 0.4 m across a 40 m building, and the goals are rooms).
    perturb
        Overrides of the worlds' :class:`~toponav.sim.perturb.PerturbConfig` fields.
    """

    worlds: tuple[str, ...] = DEFAULT_WORLDS
    methods: tuple[str, ...] = METHODS
    trials: int = 10
    routes: Mapping[str, Mapping[str, Sequence[str]]] | None = None
    max_legs: int | None = None
    workers: int | None = None
    executor: Any = None
    seed: int = 0
    data_dir: Path | None = None
    people: int | None = None
    time_per_task_s: float = 240.0
    success_radius: float = 1.0
    perturb: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for w in self.worlds:
            if w not in WORLDS:
                raise ConfigError(f"unknown world {w!r}; known: {', '.join(WORLDS)}")
        if not self.worlds:
            raise ConfigError("no worlds to run")
        if self.trials < 1:
            raise ConfigError(f"trials must be >= 1, got {self.trials}")
        if self.max_legs is not None and self.max_legs < 1:
            raise ConfigError(f"max_legs must be >= 1, got {self.max_legs}")


@dataclass
class PreparedWorld:
    """A world on disk: plan, truth, topometric map, and the route facts."""

    bench: BenchWorld
    folder: Path
    plan: OccupancyGrid
    perturbed: PerturbedWorld
    places_plan: dict[str, np.ndarray]
    routes: dict[str, tuple[str, ...]]
    route_info: dict[str, dict]
    source: str
    people: int


def _route_facts(tm: TopoMap, pw: PerturbedWorld, route: Sequence[str], leg_offset: int) -> dict:
    from toponav.sim.world import World

    legs = pw.legs[leg_offset : leg_offset + len(route) - 1]
    length = float(sum(np.hypot(*np.diff(p, axis=0).T).sum() for p in legs))
    plan_world, true_world = World(pw.plan), World(pw.world)
    narrow_plan = min(float(np.min(plan_world.clearance(p))) for p in legs)
    narrow_world = min(float(np.min(true_world.clearance(pw.transform.point(p)))) for p in legs)
    junctions: list[str] = []
    for a, b in zip(route[:-1], route[1:], strict=True):
        r = plan_route(tm, tm.place(a), tm.place(b), heuristic=False)
        for n in r.nodes:
            if tm.node(n).kind == "junction" and n not in junctions:
                junctions.append(n)
    return {
        "places": list(route),
        "legs": len(route) - 1,
        "length_m": round(length, 2),
        "junctions": len(junctions),
        # Twice the least clearance along the plan's shortest paths: the narrowest passage [m].
        "narrowest_plan_m": round(2 * narrow_plan, 3),
        "narrowest_world_m": round(2 * narrow_world, 3),
    }


def prepare_world(name: str, cfg: BenchConfig, out: Path) -> PreparedWorld:
    """Load a world's plan, perturb it, write plan, truth and topometric map under ``out / name``."""
    bw = WORLDS[name]
    data = Path(cfg.data_dir) if cfg.data_dir is not None else default_data_dir()
    plan, places, clutter, source = bw.load(data)
    routes = dict(bw.routes)
    if cfg.routes and name in cfg.routes:
        routes = {k: tuple(v) for k, v in cfg.routes[name].items()}
    if cfg.max_legs is not None:
        routes = {k: tuple(v[: cfg.max_legs + 1]) for k, v in routes.items()}
    used = sorted({p for r in routes.values() for p in r})
    for p in used:
        if p not in places:
            raise ConfigError(f"world {name}: unknown place {p!r}; known: {', '.join(sorted(places))}")
    places = {p: places[p] for p in used}
    pcfg = bw.perturb
    if cfg.perturb:
        try:
            pcfg = replace(pcfg, **dict(cfg.perturb))
        except TypeError as err:
            raise ConfigError(f"perturb: {err}") from None
    tm = build_floorplan_topomap(plan, places, FloorPlanGraphConfig(robot_radius=ROBOT_RADIUS))
    doors = [(float(n.xy[0]), float(n.xy[1]), 1.0) for n in tm.nodes if n.kind == "door"]
    for e in tm.edges:
        doors.extend((float(x), float(y), float(w)) for x, y, w in e.attrs.get("doors", []))
    seed = [cfg.seed, zlib.crc32(name.encode())]
    pw = perturb_plan(plan, places, list(routes.values()), make_rng(seed), pcfg, clutter=clutter, doors=doors)
    folder = out / "worlds" / name
    folder.mkdir(parents=True, exist_ok=True)
    save_ros_map(plan, folder / "plan.yaml")
    save_ros_map(pw.world, folder / "world.yaml")
    tm.save(folder / "topomap.json")
    info = {}
    off = 0
    for rname, route in routes.items():
        info[rname] = _route_facts(tm, pw, route, off)
        off += len(route) - 1
    people = bw.people if cfg.people is None else int(cfg.people)
    return PreparedWorld(bw, folder, plan, pw, places, routes, info, source, people)


def _start_theta(pw: PerturbedWorld, leg: int) -> float:
    """Heading along the first metre of a leg's shortest path (plan frame; no rotation to the world)."""
    p = pw.legs[leg]
    d = np.hypot(*(p - p[0]).T)
    k = int(np.argmax(d >= 1.0)) if (d >= 1.0).any() else len(p) - 1
    v = p[k] - p[0]
    return float(math.atan2(v[1], v[0]))


def route_scenario(pwd: PreparedWorld, route: str, method: str, cfg: BenchConfig) -> Scenario:
    """The scenario of one route for one method, written beside the world's maps."""
    places = pwd.routes[route]
    offset = 0
    for r, p in pwd.routes.items():
        if r == route:
            break
        offset += len(p) - 1
    pw = pwd.perturbed
    model = ScenarioModel(
        name=f"{pwd.bench.name}/{route}",
        description=pwd.bench.description,
        world=WorldModel(map="world.yaml", people=PeopleModel(count=pwd.people) if pwd.people > 0 else None),
        prior=PriorModel(kind="floorplan", map="plan.yaml", topomap="topomap.json"),
        places={
            n: PlaceModel(
                prior=tuple(round(float(v), 4) for v in pwd.places_plan[n]),
                world=tuple(round(float(v), 4) for v in pw.places[n]),
            )
            for n in dict.fromkeys(places)
        },
        start=StartModel(place=places[0], theta=round(_start_theta(pw, offset), 4)),
        tasks=list(places[1:]),
        method=method,
        trials=cfg.trials,
        limits=LimitsModel(time_per_task_s=cfg.time_per_task_s),
        success_radius=cfg.success_radius,
    )
    path = pwd.folder / f"{route}.yaml"
    path.write_text(yaml.safe_dump(model.model_dump(mode="json", exclude_none=True), sort_keys=False))
    try:
        return scenario_from_model(model, path)
    except ScenarioError as err:
        raise ConfigError(f"world {pwd.bench.name}, route {route}: {err}") from None


# -- results ---------------------------------------------------------------------------------
def _trial_doc(world: str, route: str, method: str, t: TrialResult) -> dict:
    legs = t.records
    return {
        "world": world,
        "route": route,
        "method": method,
        "seed": t.seed,
        "success": all(r["success"] for r in legs),
        "legs_succeeded": sum(int(r["success"]) for r in legs),
        "time_s": round(float(sum(r["time_s"] for r in legs)), 3),
        "path_length_m": round(float(sum(r["path_length_m"] for r in legs)), 3),
        "collisions": int(sum(r["collisions"] for r in legs)),
        "legs": legs,
    }


def summarize_trials(trials: Sequence[dict]) -> dict:
    """Route and leg success, mean time and path length of the successful routes, failures by reason."""
    n = len(trials)
    ok = [t for t in trials if t["success"]]
    legs = [leg for t in trials for leg in t["legs"]]
    reasons = Counter(leg["reason"] for leg in legs if not leg["success"])
    return {
        "trials": n,
        "route_success_rate": len(ok) / n if n else 0.0,
        "legs": len(legs),
        "leg_success_rate": (sum(int(leg["success"]) for leg in legs) / len(legs)) if legs else 0.0,
        "mean_time_s": float(np.mean([t["time_s"] for t in ok])) if ok else None,
        "mean_path_length_m": float(np.mean([t["path_length_m"] for t in ok])) if ok else None,
        "failures_by_reason": dict(sorted(reasons.items())),
        "collisions": int(sum(t["collisions"] for t in trials)),
    }


@dataclass
class BenchRun:
    """Everything :func:`run_bench` measured: the document and, for the figures, the raw trials."""

    doc: dict
    worlds: dict[str, PreparedWorld]
    results: dict[tuple[str, str, str], RunResult]


def run_bench(
    cfg: BenchConfig,
    out: Path,
    *,
    on_start: Callable[[int], None] | None = None,
    on_trial: Callable[[str], None] | None = None,
) -> BenchRun:
    """Prepare every world and run every (route, method, trial).

    ``on_start(total_trials)`` is called once the worlds are ready;
    ``on_trial(label)`` as each trial ends.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    prepared = {w: prepare_world(w, cfg, out) for w in cfg.worlds}
    jobs = [(w, r, m) for w, pwd in prepared.items() for r in pwd.routes for m in cfg.methods]
    if on_start:
        on_start(len(jobs) * cfg.trials)
    results: dict[tuple[str, str, str], RunResult] = {}
    trial_docs: list[dict] = []
    for w, r, m in jobs:
        sc = route_scenario(prepared[w], r, m, cfg)
        label = f"{w} · {r} · {m}"
        res = run_scenario(
            sc,
            workers=cfg.workers,
            on_trial=(lambda _t, lab=label: on_trial(lab)) if on_trial else None,
            executor=cfg.executor,
        )
        results[(w, r, m)] = res
        trial_docs.extend(_trial_doc(w, r, m, t) for t in res.trials)
    summary = []
    for w, pwd in prepared.items():
        for r in pwd.routes:
            for m in cfg.methods:
                rows = [t for t in trial_docs if (t["world"], t["route"], t["method"]) == (w, r, m)]
                summary.append({"world": w, "route": r, "method": m, **summarize_trials(rows)})
    per_world = []
    for w in prepared:
        for m in cfg.methods:
            rows = [t for t in trial_docs if t["world"] == w and t["method"] == m]
            per_world.append({"world": w, "method": m, **summarize_trials(rows)})
    doc = {
        "format": FORMAT,
        "version": 1,
        "config": {
            "worlds": list(cfg.worlds),
            "methods": list(cfg.methods),
            "trials": cfg.trials,
            "seeds": list(range(cfg.trials)),
            "perturbation_seed": cfg.seed,
            "max_legs": cfg.max_legs,
            "time_per_task_s": cfg.time_per_task_s,
            "success_radius_m": cfg.success_radius,
        },
        "worlds": {
            w: {
                "description": pwd.bench.description,
                "source": pwd.source,
                "people": pwd.people,
                "perturbation": pwd.perturbed.summary(),
                "routes": pwd.route_info,
                "files": {
                    k: str((pwd.folder / f).relative_to(out))
                    for k, f in (
                        ("plan", "plan.yaml"),
                        ("world", "world.yaml"),
                        ("topomap", "topomap.json"),
                    )
                },  # fmt: skip
            }
            for w, pwd in prepared.items()
        },
        "summary": summary,
        "per_world": per_world,
        "trials": trial_docs,
    }
    return BenchRun(doc, prepared, results)


# -- figures ---------------------------------------------------------------------------------
_COLOURS = {"topometric": "tab:blue", "metric": "tab:orange"}


def write_figures(run: BenchRun, out: Path) -> list[Path]:
    """One PNG per (world, route): both methods' true paths over the world (with the plan's walls,
    the closed door, the people's walks) and their beliefs over the plan. Returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D

    from toponav.viz.maps import known_bounds, plot_grid, save_figure

    out = Path(out)
    written = []
    methods = run.doc["config"]["methods"]
    for w, pwd in run.worlds.items():
        pw = pwd.perturbed
        tf = pw.transform
        wb = known_bounds(pw.world, 0.5)
        aspect = (wb[3] - wb[2]) / max(wb[1] - wb[0], 1e-9)
        leg0 = 0
        for rname, route in pwd.routes.items():
            fig, axes = plt.subplots(2, 1, figsize=(12, 2 * 12 * aspect + 1.6), layout="constrained")
            ax_w, ax_p = axes
            plot_grid(ax_w, pw.world)
            # The plan's walls drawn in the world frame where the world is free: walls off, the scale error.
            wgeo = pw.world.geometry
            rr, cc = np.nonzero(pw.world.free)
            src = pwd.plan.geometry.world_to_cell(tf.inverse_point(wgeo.cell_to_world(np.stack([rr, cc], -1))))
            ok = pwd.plan.geometry.contains(src)
            ghost = np.zeros(pw.world.shape, dtype=bool)
            ghost[rr[ok], cc[ok]] = pwd.plan.occupied[src[ok, 0], src[ok, 1]]
            xmin, xmax, ymin, ymax = wgeo.bounds()
            ax_w.imshow(
                np.where(ghost, 1.0, np.nan), cmap=ListedColormap(["red"]), vmin=0, vmax=1, origin="lower",
                extent=(xmin, xmax, ymin, ymax), interpolation="nearest", alpha=0.8,
            )  # fmt: skip
            plot_grid(ax_p, pwd.plan)
            door = pw.closed_door
            if door is not None:
                leaf = np.array(door["leaf"])
                lw = tf.point(leaf)
                ax_w.plot(lw[:, 0], lw[:, 1], "-", color="magenta", lw=4, zorder=6)
                ax_p.plot(leaf[:, 0], leaf[:, 1], ":", color="magenta", lw=3, zorder=6)
            for k in range(len(route) - 1):
                p = pw.legs[leg0 + k]
                ax_p.plot(p[:, 0], p[:, 1], "--", color="tab:green", lw=1.0, zorder=3)
            people_drawn = False
            for m in methods:
                res = run.results.get((w, rname, m))
                if res is None:
                    continue
                col = _COLOURS.get(m, "tab:purple")
                for t in res.trials:
                    ok = all(r["success"] for r in t.records)
                    tr, est = t.truth, t.estimate
                    if len(tr):
                        ax_w.plot(tr[:, 0], tr[:, 1], "-", color=col, lw=0.9, alpha=0.6, zorder=4)
                        if not ok:
                            ax_w.plot(tr[-1, 0], tr[-1, 1], "x", color=col, ms=9, mew=2, zorder=7)
                    good = np.isfinite(est[:, 0]) if len(est) else np.zeros(0, bool)
                    if good.any():
                        e = np.where(good[:, None], est, np.nan)
                        ax_p.plot(e[:, 0], e[:, 1], "-", color=col, lw=0.9, alpha=0.6, zorder=4)
                    for c in t.collisions:
                        ax_w.plot(c[1], c[2], "x", color="red", ms=10, mew=2.5, zorder=8)
                    if not people_drawn and t.people.size:
                        pp = t.people
                        for i in range(pp.shape[1]):
                            ax_w.plot(pp[:, i, 0], pp[:, i, 1], "-", color="0.55", lw=0.5, alpha=0.7, zorder=3)
                        # Where everyone stood halfway through the trial.
                        mid = pp[len(pp) // 2]
                        for xy in mid:
                            ax_w.add_patch(plt.Circle(xy, 0.25, color="tab:red", alpha=0.8, zorder=5))
                        people_drawn = True
            for name in dict.fromkeys(route):
                pw_xy = pw.places[name]
                pp_xy = pwd.places_plan[name]
                for ax, xy in ((ax_w, pw_xy), (ax_p, pp_xy)):
                    ax.plot(xy[0], xy[1], "*", color="crimson", ms=11, zorder=9)
                    ax.annotate(name, xy, fontsize=7, xytext=(4, 4), textcoords="offset points", zorder=9)
            s0 = pw.places[route[0]]
            ax_w.plot(s0[0], s0[1], "s", color="tab:green", ms=8, zorder=9)
            info = pwd.route_info[rname]
            rows = {(d["method"]): d for d in run.doc["summary"] if d["world"] == w and d["route"] == rname}
            res_txt = ", ".join(
                f"{m} {100 * rows[m]['leg_success_rate']:.0f} % legs"
                f" / {100 * rows[m]['route_success_rate']:.0f} % routes"
                for m in methods if m in rows
            )  # fmt: skip
            ax_w.set_title(
                f"world (truth): true paths; plan walls where the world is free in red (scale {tf.scale:.3f}),"
                f" closed door magenta,"
                f" people grey / red", fontsize=9,
            )  # fmt: skip
            ax_p.set_title("plan (what the robot is given): believed paths; shortest route dashed green", fontsize=9)
            handles = [Line2D([], [], color=_COLOURS.get(m, "tab:purple"), label=m) for m in methods]
            handles += [
                Line2D([], [], color="tab:green", ls="--", label="route on the plan"),
                Line2D([], [], color="magenta", lw=3, label="closed door"),
                Line2D([], [], color="k", marker="x", ls="", label="failed trial ends"),
            ]
            ax_p.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=5, fontsize=8)
            ax_w.set_xlim(wb[0], wb[1])
            ax_w.set_ylim(wb[2], wb[3])
            pb = known_bounds(pwd.plan, 0.5)
            ax_p.set_xlim(pb[0], pb[1])
            ax_p.set_ylim(pb[2], pb[3])
            fig.suptitle(
                f"{w} · {rname}: {info['length_m']:.0f} m, {info['junctions']} junctions, "
                f"{run.doc['config']['trials']} trials · {res_txt}", fontsize=10,
            )  # fmt: skip
            path = out / f"{w}__{rname}.png"
            save_figure(fig, path)
            plt.close(fig)
            written.append(path)
            leg0 += len(route) - 1
    return written


__all__ = [
    "DEFAULT_WORLDS",
    "METHODS",
    "WORLDS",
    "BenchConfig",
    "BenchRun",
    "BenchWorld",
    "PreparedWorld",
    "default_data_dir",
    "prepare_world",
    "route_scenario",
    "run_bench",
    "summarize_trials",
    "write_figures",
]
