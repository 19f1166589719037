"""``toponav sweep``: one scenario over a grid of field values, every trial of every variant, one table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from toponav.cli.outputs import check_output_file, check_seed
from toponav.core.config import MAX_TRIALS
from toponav.core.errors import ToponavError

console = Console()

EXECUTOR_HELP = (
    "Where the trials run: local (worker processes here, compiled once then forked) | ray (a Ray instance "
    "started here) | ray:ADDRESS (a running Ray cluster, e.g. ray:auto or ray:HOST:6379; needs toponav[cluster])."
)


def sweep_table(doc: dict) -> Table:
    """A rich table of a sweep document: one row per variant."""
    from toponav.eval.sweep import summary_cells

    table = Table(title=f"toponav sweep · {doc['scenario']} · {len(doc['seeds'])} trials per variant")
    keys = list(doc["grid"])
    for k in keys:
        table.add_column(k)
    for col in ("tasks", "success", "mean time [s]", "mean path [m]", "collisions", "loc. error [m]", "failures"):
        table.add_column(col, justify="left" if col == "failures" else "right")
    for row in doc["variants"]:
        table.add_row(*(escape(str(row["set"][k])) for k in keys), *(escape(c) for c in summary_cells(row["summary"])))
    table.caption = f"executor {doc['executor']} · wall time {doc['wall_time_s']:.1f} s"
    return table


def sweep(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: Annotated[
        list[str],
        typer.Option(
            "--set",
            help="KEY=V1,V2,...: a dotted field of the scenario and its values (repeat for a grid), "
            "e.g. --set params.particles=500,1000 --set robot.lidar.beams=180,360.",
        ),
    ],
    trials: Annotated[int | None, typer.Option(help="Trials per variant (seeds SEED..SEED+N-1).")] = None,
    seed: Annotated[int | None, typer.Option(help="First seed (>= 0).")] = None,
    executor: Annotated[str, typer.Option("--executor", help=EXECUTOR_HELP)] = "local",
    workers: Annotated[int | None, typer.Option(help="Local worker processes (default: all cores).")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the sweep's JSON here.")] = None,
    markdown: Annotated[Path | None, typer.Option("--markdown", help="Write the table as Markdown here.")] = None,
    max_trials: Annotated[
        int, typer.Option("--max-trials", help="Refuse variants of more trials than this.", show_default=False)
    ] = MAX_TRIALS,
) -> None:
    """Run a scenario over a grid of field values and print one table (success, time, path, error per variant)."""
    from toponav.core.fileio import atomic_write_text
    from toponav.eval.executors import parse_executor
    from toponav.eval.sweep import build_variants, parse_set, run_sweep, sweep_markdown

    if workers is not None and workers < 1:
        raise ToponavError(f"--workers: expected >= 1, got {workers}")
    check_seed(seed)
    check_output_file(json_out, "--json")
    check_output_file(markdown, "--markdown")
    ex = parse_executor(executor, workers)
    axes = [parse_set(s) for s in set_]
    variants = build_variants(scenario, axes, trials=trials, seed=seed, max_trials=max_trials)
    total = sum(len(v.scenario.seeds) for v in variants)
    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("trials"),
        TimeElapsedColumn(), console=console,
    ) as progress:  # fmt: skip
        bar = progress.add_task(f"sweep {len(variants)} variants on {ex.name}", total=total)
        doc = run_sweep(variants, ex, on_trial=lambda _t: progress.advance(bar))
    console.print(sweep_table(doc))
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
        console.print(f"wrote {escape(str(json_out))}")
    if markdown is not None:
        atomic_write_text(markdown, sweep_markdown(doc))
        console.print(f"wrote {escape(str(markdown))}")
