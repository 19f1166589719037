"""Result files: results.json, report.md and one trajectory PNG per trial."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from toponav.core.fileio import atomic_write_text
from toponav.eval.runner import RunResult
from toponav.viz.trajectory import plot_trial


def write_results_json(result: RunResult, path: str | Path) -> None:
    """Write the results document (see :meth:`RunResult.to_json`) atomically."""
    atomic_write_text(path, json.dumps(result.to_json(), indent=2, sort_keys=False) + "\n")


def _fmt(v: Any, nd: int = 1) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def report_markdown(result: RunResult, pngs: dict[int, str]) -> str:
    """The report as Markdown: summary, per-leg table, per-task records, figures."""
    sc = result.scenario
    s = result.summary()
    lines = [
        f"# {sc.name}: method `{sc.method}`",
        "",
        f"Scenario file `{sc.path.name}`, prior `{sc.prior.kind}`, {len(result.trials)} trial(s) "
        f"(seeds {', '.join(str(t.seed) for t in result.trials)}), {len(sc.tasks)} task(s) each, "
        f"success radius {sc.success_radius} m, limit {sc.time_per_task_s:.0f} s per task.",
        "",
        "## Summary",
        "",
        "| success rate | tasks | succeeded | mean time of the successful [s] | mean path of the successful [m] "
        "| collisions | failures |",
        "|---|---|---|---|---|---|---|",
        f"| {100 * s['success_rate']:.1f} % | {s['tasks']} | {s['succeeded']} | {_fmt(s['mean_time_s'])} | "
        f"{_fmt(s['mean_path_length_m'])} | {s['collisions']} | "
        f"{', '.join(f'{k}: {v}' for k, v in s['failures_by_reason'].items()) or 'none'} |",
        "",
        "## Legs",
        "",
        "| leg | tasks | success rate |",
        "|---|---|---|",
    ]
    for leg, g in s["per_leg"].items():
        lines.append(f"| {leg} | {g['tasks']} | {100 * g['success_rate']:.0f} % |")
    lines += [
        "",
        "## Records",
        "",
        "| seed | task | from | goal | success | reason | time [s] | path [m] | final dist [m] | loc. err [m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result.records:
        lines.append(
            f"| {r['seed']} | {r['task']} | {r['from']} | {r['goal']} | {'yes' if r['success'] else 'no'} | "
            f"{r['reason'] or '–'} | {r['time_s']:.1f} | {r['path_length_m']:.1f} | "
            f"{r['final_distance_m']:.2f} | {_fmt(r.get('localization_error_mean_m'), 2)} |"
        )
    if pngs:
        lines += ["", "## Trajectories", ""]
        for seed, name in pngs.items():
            lines += [f"### seed {seed}", "", f"![trajectory, seed {seed}]({name})", ""]
    return "\n".join(lines) + "\n"


def write_report(result: RunResult, out_dir: str | Path, *, max_figures: int = 10) -> Path:
    """Write ``report.md``, ``results.json`` and ``trajectory_seed<S>.png`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = result.scenario
    pngs: dict[int, str] = {}
    for trial in result.trials[:max_figures]:
        name = f"trajectory_seed{trial.seed}.png"
        ok = sum(r["success"] for r in trial.records)
        plot_trial(
            out / name,
            world=sc.world,
            prior=sc.prior.grid,
            places_world={n: p.world for n, p in sc.places.items()},
            places_prior={n: p.prior for n, p in sc.places.items()},
            goals=list(sc.tasks),
            truth=trial.truth,
            estimate=trial.estimate,
            snapshots=[(s.t, s.particles) for s in trial.snapshots],
            collisions=trial.collisions,
            title=f"{sc.name} · {sc.method} · seed {trial.seed} · {ok}/{len(trial.records)} tasks",
            same_frame=sc.same_frame,
        )
        pngs[trial.seed] = name
    write_results_json(result, out / "results.json")
    atomic_write_text(out / "report.md", report_markdown(result, pngs))
    return out
