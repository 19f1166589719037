"""``toponav build visual`` and ``toponav bench image-mcl``: visual topological maps and the image-MCL experiments.

::

    toponav build visual RUN_DIR -o MAP.json [--png OVERLAY.png] [--world WORLD.yaml] [--spacing 2]
                         [--merge-within 6] [--merge-similarity 0.8] [--image-every 0.5] [--seed 0]
    toponav bench image-mcl [--experiments A,B,C] [--worlds office-comb,office-loop] [--trials 10]
                            [--b-trials 20] [--methods image-mcl,metric] [--out DIR] [--json OUT] [--quick]

``build visual`` reads a teach-run folder (``toponav teach`` or
``toponav teach-import``), makes a node every ``--spacing`` metres of
odometry, merges a node into the previous one when their views are more
similar than ``--merge-similarity`` (kept nodes stay within
``--merge-within`` metres), and writes the map (``MAP.json``, a TopoMap) with
its image database (``MAP.images.npz`` beside it). ``--png`` draws the nodes
over the run's true path (its odometry for a real robot's run).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from toponav.cli.consoles import make_console
from toponav.cli.outputs import check_output_dir, check_output_file, check_seed, output_dir
from toponav.core.errors import ConfigError, ToponavError

console = make_console()


def build_visual_cmd(
    run_dir: Annotated[
        Path, typer.Argument(metavar="RUN_DIR", help="Teach-run folder (toponav teach / teach-import).")
    ],
    out: Annotated[Path, typer.Option("-o", "--out", help="Map JSON to write (the image database goes beside it).")],
    png: Annotated[Path | None, typer.Option(help="Draw the nodes over the run's true path here.")] = None,
    world: Annotated[Path | None, typer.Option(help="World map YAML drawn under the --png picture.")] = None,
    spacing: Annotated[float, typer.Option(help="A node every this many metres of odometry.")] = 2.0,
    merge_within: Annotated[float, typer.Option(help="Kept neighbouring nodes are at most this far apart [m].")] = 6.0,
    merge_similarity: Annotated[
        float, typer.Option(help="Merge a node into the previous one above this view similarity (0..1).")
    ] = 0.8,
    image_every: Annotated[float, typer.Option(help="A database image every this many metres of odometry.")] = 0.5,
    seed: Annotated[int, typer.Option(help="Seed of the vocabulary and the verification (>= 0).")] = 0,
) -> None:
    """Build a visual topological map from a teach run: a node every 2 m, look-alike neighbours merged."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from toponav.core.rng import make_rng
    from toponav.io.teach_run import load_teach_run
    from toponav.localization.visual_map import VisualMapConfig, build_visual_map, database_path

    check_seed(seed)
    for path, option in ((out, "--out"), (png, "--png")):
        check_output_file(path, option)
    if out.suffix.lower() != ".json":
        raise ConfigError(f"--out: expected a .json file name, got {out.name!r}")
    cfg = VisualMapConfig(spacing=spacing, merge_within=merge_within, merge_similarity=merge_similarity,
                          image_every=image_every)  # fmt: skip
    grid = None
    if world is not None:
        from toponav.io.ros_map import load_ros_map

        grid = load_ros_map(world)
    run = load_teach_run(run_dir)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), console=console) as pr:
        bar = pr.add_task("features", total=None)
        vmap = build_visual_map(run, make_rng(seed), cfg, progress=lambda k, n: pr.update(bar, completed=k, total=n))
    vmap.save(out)
    tm = vmap.topomap
    console.print(
        f"map: [green]{escape(str(out))}[/green]  {len(tm)} nodes ({tm.attrs['nodes_before_merge']} before merging),"
        f" {tm.number_of_edges} edges, {len(vmap.poses)} images -> {escape(str(database_path(out)))}",
        highlight=False,
    )
    if png is not None:
        from toponav.viz.image_mcl import plot_visual_map

        plot_visual_map(vmap, run, png, grid=grid, title=f"{run_dir.name}: {len(tm)} nodes "
                        f"({tm.attrs['nodes_before_merge']} before merging), {len(vmap.poses)} images")  # fmt: skip
        console.print(f"picture: {escape(str(png))}", highlight=False)


def _pct(v) -> str:
    return "" if v is None else f"{100 * v:.1f} %"


def bench_tables(doc: dict) -> list[Table]:
    """Tables of the three experiments (people read these; ``--json`` is for machines)."""
    res = doc["results"]
    tables = []
    a = [r for r in res if r["experiment"] == "A"]
    if a:
        descs = list(dict.fromkeys(r["descriptor"] for r in a))
        t = Table(title="A · top-1 retrieval within 1 m, front camera (paper, own building: VW 77.6, FT 60.5, "
                  "proposed 85.7 %)")  # fmt: skip
        for col in ("world", "condition", *descs, "queries"):
            t.add_column(col, justify="left" if col in ("world", "condition") else "right")
        for w, c in dict.fromkeys((r["world"], r["condition"]) for r in a):
            row = {r["descriptor"]: r for r in a if r["world"] == w and r["condition"] == c}
            t.add_row(w, c, *[_pct(row[d]["top1_accuracy"]) if d in row else "" for d in descs],
                      str(next(iter(row.values()))["n_queries"]))  # fmt: skip
        tables.append(t)
    b = [r for r in res if r["experiment"] == "B"]
    if b:
        t = Table(title="B · global start: error after 10 m of travel (paper: settles below 0.5 m)")
        for col in ("world", "trials", "< 0.5 m at 10 m", "median at 10 m", "median after", "p95 after"):
            t.add_column(col, justify="left" if col == "world" else "right")
        for r in b:
            t.add_row(r["world"], str(r["trials"]), _pct(r["found_within_10m_rate"]),
                      f"{r['error_at_10m_median_m']:.2f} m", f"{r['median_error_after_10m_m']:.2f} m",
                      f"{r['p95_error_after_10m_m']:.2f} m")  # fmt: skip
        tables.append(t)
    c = [r for r in res if r["experiment"] == "C"]
    if c:
        t = Table(title=f"C · room -> corridor end -> room, success within {doc['success_radius_m']:g} m")
        for col in ("world", "method", "tasks", "success", "collisions", "turn dev. (median / max)", "nodes",
                    "failures"):  # fmt: skip
            t.add_column(col, justify="left" if col in ("world", "method", "failures") else "right")
        for r in c:
            nodes = f"{r['nodes_after_merge']} ({r['nodes_before_merge']})" if r["method"] == "image-mcl" else ""
            fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "none"
            t.add_row(r["world"], r["method"], str(r["tasks"]), _pct(r["success_rate"]), str(r["collisions"]),
                      f"{r['deviation_at_turns_m_median']:.2f} / {r['deviation_at_turns_m_max']:.2f} m", nodes,
                      escape(fails))  # fmt: skip
        tables.append(t)
    return tables


def bench_image_mcl_cmd(
    experiments: Annotated[str, typer.Option(help="Comma-separated experiments: A, B, C.")] = "A,B,C",
    worlds: Annotated[str, typer.Option(help="Comma-separated bundled worlds.")] = "office-comb,office-loop",
    conditions: Annotated[str, typer.Option(help="Experiment A's lighting: same-light, daylight, dim.")] = (
        "same-light,daylight,dim"
    ),
    methods: Annotated[str, typer.Option(help="Experiment C's methods: image-mcl, metric.")] = "image-mcl,metric",
    trials: Annotated[int, typer.Option(help="Experiment C: seeds per world and method.")] = 10,
    b_trials: Annotated[int, typer.Option(help="Experiment B: global starts per world.")] = 20,
    workers: Annotated[int | None, typer.Option(help="Worker processes for C (default: all cores).")] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for teach runs, maps, figures and JSON.")] = Path(
        "toponav-bench-image-mcl"
    ),
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
    quick: Annotated[bool, typer.Option("--quick", help="Smoke size: 5 global starts, 2 seeds.")] = False,
) -> None:
    """The image-MCL paper's experiments: A retrieval (Table I), B global start (Fig. 6), C navigation (Fig. 7)."""
    import json

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.core.fileio import atomic_write_text
    from toponav.eval.image_mcl_bench import run_bench
    from toponav.eval.runner import default_workers

    check_output_dir(out, "--out")
    check_output_file(json_out, "--json")

    def names(text: str) -> tuple[str, ...]:
        return tuple(x.strip() for x in text.split(",") if x.strip())

    if trials < 1 or b_trials < 1:
        raise ToponavError(f"--trials and --b-trials: expected >= 1, got {trials}, {b_trials}")
    if workers is not None and workers < 1:
        raise ToponavError(f"--workers: expected >= 1, got {workers}")
    if quick:
        trials, b_trials = 2, 5
    ex = names(experiments)
    ws = names(worlds)
    ms = names(methods)
    from toponav.eval.image_mcl_bench import WORLDS, public
    from toponav.viz.image_mcl import plot_bench

    # the folder is replaced as a whole; the teach runs and maps of earlier runs are kept (a cache)
    with (
        output_dir(out, "--out", keep=tuple(WORLDS)) as tmp,
        Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
        ) as progress,
    ):
        bar = progress.add_task("bench image-mcl C", total=len(ws) * len(ms) * trials if "C" in ex else 0)
        doc = run_bench(tmp, experiments=ex, worlds=ws, conditions=names(conditions), methods=ms,
                        b_trials=b_trials, c_trials=trials, workers=workers or default_workers(),
                        progress=lambda s: progress.console.print(escape(s)),
                        on_trial=lambda r: progress.advance(bar))  # fmt: skip
        figs = [out / f.name for f in plot_bench(doc, tmp)]
    for t in bench_tables(doc):
        console.print(t)
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(public(doc), indent=1) + "\n")
        console.print(f"results: {escape(str(json_out))}", highlight=False)
    console.print(f"figures: {', '.join(escape(str(f)) for f in figs)}", highlight=False)


__all__ = ["bench_image_mcl_cmd", "bench_tables", "build_visual_cmd"]
