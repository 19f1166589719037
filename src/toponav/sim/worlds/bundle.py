"""Export generated buildings as files: ROS maps, places and a ready-to-run scenario.

The bundled worlds in ``toponav/sim/worlds/data/<name>/`` are made by this
module; regenerate them (bit-identical for the same code) with::

    python -m toponav.sim.worlds.bundle

Each folder holds ``world.yaml``/``world.pgm`` (the ground truth),
``plan.yaml``/``plan.pgm`` (the architectural plan: walls and doors only),
``places.yaml`` (named places, world frame) and ``scenario.yaml`` (the
``metric`` baseline on the exact world map, see ``docs/design.md``,
"Scenario files").
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml

from toponav.core.fileio import atomic_write_text
from toponav.io.ros_map import save_ros_map
from toponav.sim.worlds.catalog import DATA_DIR
from toponav.sim.worlds.generators import GENERATORS, GeneratedWorld, WorldGenerationError, generate

BUNDLE_SEED = 0
"""Seed of every bundled world."""
N_TASKS = 5
MIN_ROUTE = 60.0  # [m], lower bound (straight lines) on the scenario's total route


def choose_tasks(places: dict[str, tuple[float, float]], n: int = N_TASKS) -> list[str]:
    """``n`` places to visit in order from the first place, spread over the building.

    Each next task is the place farthest (straight line) from the current one
    among those not yet visited; ties go to the earlier name in ``places``.
    """
    names = list(places)
    xy = np.array([places[k] for k in names], dtype=np.float64)
    used = {0}
    cur = 0
    tasks = []
    for _ in range(min(n, len(names) - 1)):
        d = np.hypot(*(xy - xy[cur]).T)
        d[list(used)] = -1.0
        cur = int(np.argmax(d))
        used.add(cur)
        tasks.append(names[cur])
    return tasks


def route_lower_bound(places: dict[str, tuple[float, float]], start: str, tasks: list[str]) -> float:
    """Sum [m] of straight-line legs from ``start`` through ``tasks``: a lower bound on the route."""
    seq = [start, *tasks]
    return float(sum(math.dist(places[a], places[b]) for a, b in zip(seq[:-1], seq[1:])))


def _xy(p) -> list[float]:
    return [round(float(p[0]), 3), round(float(p[1]), 3)]


def scenario_dict(gw: GeneratedWorld) -> dict:
    """The scenario of a generated world (``metric`` method on the exact world map)."""
    start = next(iter(gw.places))
    tasks = choose_tasks(gw.places)
    route = route_lower_bound(gw.places, start, tasks)
    if route < MIN_ROUTE:
        raise WorldGenerationError(f"{gw.name}: task route {route:.1f} m is shorter than {MIN_ROUTE} m")
    return {
        "name": gw.name,
        "description": gw.description,
        "world": {"map": "world.yaml"},
        "prior": {"kind": "grid", "map": "world.yaml"},
        "places": {k: {"prior": _xy(p), "world": _xy(p)} for k, p in gw.places.items()},
        "start": {"place": start, "theta": 0.0},
        "tasks": tasks,
        "method": "metric",
        "robot": {
            "radius": 0.25,
            "max_speed": 0.6,
            "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0},
        },
        "trials": 5,
        "limits": {"time_per_task_s": 300},
        "success_radius": 0.5,
    }


DEMO_TASKS = 3
DEMO_TRIALS = 2


def demo_dict(gw: GeneratedWorld) -> dict:
    """The short scenario ``toponav demo`` runs: the first tasks of the world's scenario, two trials."""
    doc = scenario_dict(gw)
    doc["name"] = f"{gw.name}-demo"
    doc["tasks"] = doc["tasks"][:DEMO_TASKS]
    doc["trials"] = DEMO_TRIALS
    return doc


def _dump(doc: dict) -> str:
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def export_generated(gw: GeneratedWorld, dest_dir: str | Path) -> Path:
    """Write a generated world's files into ``dest_dir`` (created if needed).

    Writes ``world.yaml``/``world.pgm``, ``plan.yaml``/``plan.pgm``,
    ``places.yaml`` (``frame: world`` and ``places: {name: [x, y]}`` [m]) and
    ``scenario.yaml`` and ``demo.yaml`` (its first tasks, two trials).

    Returns
    -------
    pathlib.Path
        The path of ``scenario.yaml``.
    """
    dest = Path(dest_dir)
    dest.mkdir(parents=True, exist_ok=True)
    save_ros_map(gw.world, dest / "world.yaml")
    save_ros_map(gw.plan, dest / "plan.yaml")
    places = {
        "name": gw.name,
        "seed": int(gw.seed),
        "frame": "world",
        "places": {k: _xy(p) for k, p in gw.places.items()},
        "rooms": dict(gw.rooms),
    }
    atomic_write_text(dest / "places.yaml", _dump(places))
    scenario_path = dest / "scenario.yaml"
    atomic_write_text(scenario_path, _dump(scenario_dict(gw)))
    atomic_write_text(dest / "demo.yaml", _dump(demo_dict(gw)))
    return scenario_path


def regenerate(data_dir: str | Path = DATA_DIR, seed: int = BUNDLE_SEED) -> list[Path]:
    """Regenerate every registered layout into ``data_dir/<name>/``; return the scenario paths."""
    out = []
    for name in GENERATORS.names():
        out.append(export_generated(generate(name, seed), Path(data_dir) / name))
    return out


def main() -> int:
    """Entry point of ``python -m toponav.sim.worlds.bundle``."""
    regenerate()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
