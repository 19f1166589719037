"""``toponav bench qualitative`` and ``toponav bench posegraph``: the qualitative-localization experiments and
the pose-graph relaxation check (registered on the ``bench`` group by :mod:`toponav.cli.bench_cmd`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from toponav.cli.consoles import make_console, progress_console
from toponav.cli.outputs import check_output_dir, check_output_file, output_dir
from toponav.core.errors import ConfigError

console = make_console()
progress_out = progress_console()


def _f(v, digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def qualitative_table(doc: dict) -> Table:
    """The results rows of a ``toponav.bench.qualitative`` document as a table."""
    t = Table(title=f"toponav bench qualitative ({'quick' if doc['quick'] else 'full'}, {doc['trials']} seeds)")
    for col in ("exp", "sequence", "condition", "method", "trials", "missed %", "false %", "ms/image",
                "success", "max dev [m]", "closure rate"):  # fmt: skip
        t.add_column(col, justify="left" if col in ("exp", "sequence", "condition", "method") else "right")
    for r in doc["results"]:
        t.add_row(
            r["experiment"],
            escape(r["sequence"]),
            escape(r["condition"]),
            escape(r["method"]),
            str(r["trials"]),
            _f(r["missed_pct"], 1),
            _f(r["false_pct"], 1),
            _f(r["ms_per_image"], 1),
            "-" if r["success_rate"] is None else f"{100 * r['success_rate']:.0f} %",
            _f(r["max_deviation_m"], 3),
            "-" if r.get("closure_rate") is None else f"{100 * r['closure_rate']:.0f} %",
        )
    return t


def qualitative(
    out: Annotated[Path, typer.Option("--out", help="Folder for the world and the results JSON.")] = Path(
        "toponav-bench-qualitative"
    ),
    trials: Annotated[
        int | None, typer.Option("--trials", help="Seeds per row of B, C, D [default: 10; 3 quick].")
    ] = None,
    quick: Annotated[
        bool, typer.Option("--quick", help="A on the first sequence only and 3 seeds for B-D (a few minutes).")
    ] = False,
    workers: Annotated[int, typer.Option("--workers", help="Worker processes.")] = 2,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
) -> None:
    """The qualitative-localization paper's experiments: (A) loop closures on three teach runs, (B) the replay
    with 4x odometry noise against vision off and `metric`, (C) the shortcut, (D) daylight, people, blackout."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.core.fileio import atomic_write_text
    from toponav.eval import qualitative_bench as qb

    n = trials if trials is not None else (3 if quick else 10)
    if n < 1:
        raise ConfigError(f"--trials must be >= 1, got {n}")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    check_output_dir(out, "--out")
    check_output_file(json_out, "--json")
    with output_dir(out, "--out") as tmp:
        with Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            console=progress_out,
        ) as progress:  # fmt: skip
            bar = progress.add_task("trials", total=len(qb.jobs(n, quick)))
            doc = qb.run_bench(
                tmp,
                trials=n,
                quick=quick,
                workers=workers,
                on_record=lambda r: progress.update(
                    bar, advance=1, description=escape(f"{r['experiment']} {r['sequence']} {r['condition']}")
                ),
            )
    from toponav.viz.qualitative import plot_qualitative_bench

    figures = plot_qualitative_bench(doc, out)
    console.print(qualitative_table(doc))
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
    console.print(
        f"wrote {escape(str(out / 'qualitative-bench.json'))} and {', '.join(escape(p.name) for p in figures)}",
        highlight=False,
    )


def posegraph(
    files: Annotated[
        list[Path] | None,
        typer.Argument(help="2D g2o files [default: INTEL and MIT-B of ../shared/data/pose-graphs-carlone]."),
    ] = None,
    backends: Annotated[str, typer.Option("--backends", help="Comma-separated: scipy, gtsam.")] = "scipy,gtsam",
    max_iterations: Annotated[int, typer.Option("--max-iterations", help="Levenberg-Marquardt iterations.")] = 1000,
    initial: Annotated[
        str, typer.Option("--initial", help="Initial guess: lago or given (the file's poses).")
    ] = "lago",
    data: Annotated[Path | None, typer.Option("--data", help="The shared data folder; default ../shared/data.")] = None,
    write: Annotated[
        Path | None, typer.Option("--write", help="Folder for the relaxed graphs (<name>-<backend>.g2o).")
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
) -> None:
    """Relax 2D pose graphs (g2o) with each back end: final cost (gtsam's error, 0.5 chi-square) and time."""
    from toponav.core.fileio import atomic_write_text
    from toponav.io.g2o import read_g2o, write_g2o
    from toponav.localization.relaxation import RelaxConfig, gtsam_available, relax

    names = [b.strip() for b in backends.split(",") if b.strip()]
    for b in names:
        if b not in ("scipy", "gtsam"):
            raise ConfigError(f"--backends: unknown back end {b!r}; known: scipy, gtsam")
    if "gtsam" in names and not gtsam_available():
        raise ConfigError(
            "--backends: gtsam is not installed (pip install 'toponav[pose-graph]'); use --backends scipy"
        )
    check_output_file(json_out, "--json")
    check_output_dir(write, "--write")
    if not files:
        base = (data or Path("../shared/data")) / "pose-graphs-carlone"
        files = [base / "input_INTEL_g2o.g2o", base / "input_MITb_g2o.g2o"]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise ConfigError(f"no g2o files given and {missing[0]} is missing; pass files or --data")
    rows = []
    relaxed = {}
    for f in files:
        g = read_g2o(f)
        for b in names:
            r = relax(g, RelaxConfig(backend=b, max_iterations=max_iterations, initial=initial))
            rows.append({"file": str(f), "name": f.stem, "backend": b, "nodes": len(g), "constraints": g.n_constraints,
                         "initial_cost": r.initial_cost, "cost": r.cost, "iterations": r.iterations,
                         "seconds": round(r.seconds, 3)})  # fmt: skip
            relaxed[(f.stem, b)] = g.with_poses(r.poses)
    for r in rows:
        ref = [x["cost"] for x in rows if x["file"] == r["file"] and x["backend"] == "gtsam"]
        r["cost_vs_gtsam_pct"] = round(100.0 * (r["cost"] - ref[0]) / ref[0], 4) if ref and ref[0] > 0 else None
    t = Table(title="toponav bench posegraph")
    for col in (
        "graph",
        "backend",
        "nodes",
        "edges",
        "initial cost",
        "final cost",
        "vs gtsam",
        "iterations",
        "time [s]",
    ):
        t.add_column(col, justify="left" if col in ("graph", "backend") else "right")
    for r in rows:
        vs = "-" if r["cost_vs_gtsam_pct"] is None else f"{r['cost_vs_gtsam_pct']:+.3f} %"
        t.add_row(escape(r["name"]), r["backend"], str(r["nodes"]), str(r["constraints"]), f"{r['initial_cost']:.4g}",
                  f"{r['cost']:.4f}", vs, str(r["iterations"]), f"{r['seconds']:.3f}")  # fmt: skip
    console.print(t)
    if write is not None:
        with output_dir(write, "--write") as tmp:
            for (name, b), g in relaxed.items():
                write_g2o(g, tmp / f"{name}-{b}.g2o")
    if json_out is not None:
        doc = {"format": "toponav.bench.posegraph", "version": 1, "initial": initial,
               "max_iterations": max_iterations, "results": rows}  # fmt: skip
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")


__all__ = ["posegraph", "qualitative", "qualitative_table"]
