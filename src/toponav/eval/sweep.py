"""Parameter sweeps: one scenario, a grid of overridden fields, every trial of every variant.

``toponav sweep SCENARIO --set params.x=1,2,3 --set robot.lidar.beams=180,360
--trials N`` runs the 3 x 2 grid of variants, each with seeds ``0..N-1`` (or
``--seed S..``), and writes one table. A ``--set KEY=V1,V2,...`` names a
field of the scenario YAML by its dotted path (``params.particles``,
``robot.lidar.beams``, ``success_radius``, ``world.people.count``); each value
is read as YAML (``180`` is a number, ``true`` a boolean, ``likelihood_field``
a string), and every variant is validated like a scenario file, so a bad key
or value is one clear error naming the ``--set`` it came from.

The trials of all variants go to one executor
(:mod:`toponav.eval.executors`): on Ray they all run at once; locally each
variant gets the compile-once-then-fork pool in turn. The variants' records
and summaries are the same bit for bit whatever the executor.
"""

from __future__ import annotations

import copy
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from toponav.core.config import MAX_TRIALS
from toponav.core.errors import ScenarioError
from toponav.eval.metrics import summarize
from toponav.eval.scenario import Scenario, ScenarioModel, _format_validation_error, scenario_from_model

MAX_VARIANTS = 1000


@dataclass(frozen=True)
class SweepAxis:
    """One ``--set``: a dotted field path and the values it takes."""

    key: str
    values: tuple[Any, ...]


def parse_set(text: str) -> SweepAxis:
    """``"params.x=1,2,3"`` -> ``SweepAxis("params.x", (1, 2, 3))`` (values read as YAML)."""
    key, sep, rest = text.partition("=")
    key = key.strip()
    parts = [p.strip() for p in rest.split(",")]
    if not sep or not key or not rest.strip() or any(not p for p in parts):
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE[,VALUE...], e.g. params.particles=500,1000")
    if any(not k for k in key.split(".")):
        raise ScenarioError(f"--set {text!r}: {key!r} is not a dotted field path")
    values = []
    for p in parts:
        try:
            values.append(yaml.safe_load(p))
        except yaml.YAMLError:
            raise ScenarioError(f"--set {text!r}: {p!r} is not a value") from None
    return SweepAxis(key, tuple(values))


def _assign(doc: dict, key: str, value: Any, origin: str) -> None:
    node = doc
    parts = key.split(".")
    for i, k in enumerate(parts[:-1]):
        nxt = node.get(k)
        if nxt is None:
            nxt = node[k] = {}
        if not isinstance(nxt, dict):
            where = ".".join(parts[: i + 1])
            raise ScenarioError(f"--set {origin}: {where} is not a mapping in the scenario")
        node = nxt
    node[parts[-1]] = value


@dataclass
class Variant:
    """One point of the grid: its assignments and the scenario they make."""

    assignments: dict[str, Any]
    scenario: Scenario


def build_variants(
    path: str | Path,
    axes: Sequence[SweepAxis],
    *,
    trials: int | None = None,
    seed: int | None = None,
    max_trials: int = MAX_TRIALS,
) -> list[Variant]:
    """Every combination of the axes' values applied to the scenario at ``path``, validated."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    if not axes:
        raise ScenarioError("sweep: give at least one --set KEY=V1,V2,...")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"sweep: a key is set twice: {', '.join(keys)}")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError:
        raise ScenarioError(f"{path}: not valid YAML") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: expected a mapping of scenario fields at the top level")
    n = 1
    for a in axes:
        n *= len(a.values)
    if n > MAX_VARIANTS:
        raise ScenarioError(f"sweep: {n} variants, more than {MAX_VARIANTS}")
    out = []
    for combo in itertools.product(*(a.values for a in axes)):
        doc = copy.deepcopy(raw)
        assignments = dict(zip(keys, combo))
        for k, v in assignments.items():
            _assign(doc, k, v, f"{k}={v}")
        label = ", ".join(f"{k}={v}" for k, v in assignments.items())
        try:
            model = ScenarioModel.model_validate(doc)
        except ValidationError as err:
            raise ScenarioError(f"--set {label}: {_format_validation_error(path, err)}") from None
        try:
            sc = scenario_from_model(model, path, max_trials=max_trials)
            sc = sc.with_overrides(trials=trials, seed=seed, max_trials=max_trials)
        except ScenarioError as err:
            raise ScenarioError(f"--set {label}: {err}") from None
        out.append(Variant(assignments, sc))
    return out


def run_sweep(
    variants: Sequence[Variant],
    executor,
    on_trial: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Run every trial of every variant on ``executor``; the sweep document.

    Returns ``{"format": "toponav.sweep", "version", "scenario", "scenario_file", "grid",
    "seeds", "executor", "wall_time_s", "variants": [{"set", "summary", "records"}]}``; the
    ``variants`` part depends only on the scenario, the grid and the seeds.
    """
    if not variants:
        raise ScenarioError("sweep: no variants")
    jobs = [(v.scenario, s) for v in variants for s in v.scenario.seeds]
    t0 = time.perf_counter()
    trials = executor.run_trials(jobs, on_trial)
    wall = time.perf_counter() - t0
    rows = []
    k = 0
    for v in variants:
        mine = trials[k : k + len(v.scenario.seeds)]
        k += len(v.scenario.seeds)
        records = [r for t in mine for r in t.records]
        rows.append({"set": dict(v.assignments), "summary": summarize(records), "records": records})
    first = variants[0].scenario
    grid: dict[str, list] = {}
    for v in variants:
        for key, val in v.assignments.items():
            if val not in grid.setdefault(key, []):
                grid[key].append(val)
    return {
        "format": "toponav.sweep",
        "version": 1,
        "scenario": first.name,
        "scenario_file": str(first.path.name),
        "grid": grid,
        "seeds": list(first.seeds),
        "executor": executor.name,
        "wall_time_s": round(wall, 2),
        "variants": rows,
    }


def sweep_markdown(doc: dict[str, Any]) -> str:
    """The sweep's table in Markdown: one row per variant."""
    keys = list(doc["grid"])
    head = [*keys, "tasks", "success", "mean time [s]", "mean path [m]", "collisions", "loc. error [m]", "failures"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in doc["variants"]:
        s = row["summary"]
        cells = [*(str(row["set"][k]) for k in keys), *summary_cells(s)]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def summary_cells(s: dict[str, Any]) -> list[str]:
    """A variant's summary as table cells: tasks, success, mean time, path, collisions, error, failures."""

    def num(v, fmt):
        return "-" if v is None else fmt.format(v)

    fails = ", ".join(f"{k} {v}" for k, v in s["failures_by_reason"].items()) or "-"
    return [
        str(s["tasks"]),
        f"{100 * s['success_rate']:.1f} %",
        num(s["mean_time_s"], "{:.1f}"),
        num(s["mean_path_length_m"], "{:.1f}"),
        str(s["collisions"]),
        num(s.get("mean_localization_error_m"), "{:.3f}"),
        fails,
    ]
