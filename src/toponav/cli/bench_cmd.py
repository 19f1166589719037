"""``toponav bench ...``: the performance suite against named peers, and the methods' experiments.

::

    toponav bench perf [--quick] [--only raycast,mcl,image-mcl,...] [--json OUT] [--markdown OUT.md]
    toponav bench sketch [--worlds office-loop,willow-garage] [--trials 10] [--quick] [--out DIR] [--json OUT]
                         [--executor local|ray[:ADDRESS]]
    toponav bench floorplan [--worlds hospital-section,...] [--trials 10] [--quick] [--workers N] [--out DIR]
                            [--json OUT] [--data ../shared/data] [--executor local|ray[:ADDRESS]]
    toponav bench realmaps [--methods metric,topometric,sketch] [--maps willow-garage,...] [--trials 3] [--quick]
                           [--workers K] [--out DIR] [--json OUT] [--data ../shared/data]
                           [--executor local|ray[:ADDRESS]]

Peers come from the ``bench`` extra (``pip install -e ".[bench]"``, see
docs/performance.md); a missing one leaves its rows marked "peer not
installed". The exit code is 0 whatever the goals say: the goals are
reported, not enforced.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from toponav.cli.consoles import make_console, progress_console
from toponav.cli.outputs import check_output_dir, check_output_file, check_seed, output_dir
from toponav.cli.sweep_cmd import EXECUTOR_HELP
from toponav.core.errors import ConfigError
from toponav.eval.executors import parse_executor

bench_app = typer.Typer(
    help="Benchmarks: toponav's hot paths beside the libraries a user would otherwise pick.", no_args_is_help=True
)
console = make_console()
progress_out = progress_console()


@bench_app.callback()
def _bench() -> None:
    """Benchmarks (a group, so that ``toponav bench perf`` keeps its name)."""


def _fmt(v: float | None, digits: int = 3) -> str:
    if v is None:
        return "-"
    a = abs(v)
    if a >= 1000:
        return f"{v:,.0f}"
    if a >= 100:
        return f"{v:.0f}"
    if a >= 10:
        return f"{v:.1f}"
    return f"{v:.{digits}g}" if a < 0.01 else f"{v:.2f}"


def results_table(doc: dict) -> Table:
    """A rich table of the rows of a suite document (see :func:`toponav.eval.perf.run_suite`)."""
    table = Table(title=f"toponav bench perf ({doc['profile']})", show_lines=False)
    for col, just in (
        ("benchmark", "left"),
        ("unit", "left"),
        ("toponav", "right"),
        ("peer", "left"),
        ("peer value", "right"),
        ("speedup", "right"),
        ("goal", "left"),
        ("met", "center"),
    ):
        table.add_column(col, justify=just, overflow="fold")
    for r in doc["results"]:
        met = {True: "[green]yes[/green]", False: "[red]no[/red]", None: "-"}[r["meets_goal"]]
        peer_value = _fmt(r["peer_value"]) if r["peer_value"] is not None else (escape(r["note"]) if r["peer"] else "-")
        sp = f"{r['speedup']:.2f}x" if r["speedup"] is not None else "-"
        table.add_row(
            escape(r["benchmark"]),
            escape(r["unit"]),
            _fmt(r["toponav"]),
            escape(r["peer"] or "-"),
            peer_value,
            sp,
            escape(r["goal"] or "-"),
            met,
        )
    m = doc["machine"]
    table.caption = (
        f"{m['cpu']} · {m['usable_cores']} cores · numba {m['versions']['numba']} with {m['numba_threads']} threads"
        f" · load {m['load_average_before']} -> {m['load_average']} · {doc['duration_s']} s"
    )
    return table


@bench_app.command()
def perf(
    quick: Annotated[
        bool, typer.Option("--quick", help="Same maps, fewer rays, pairs and repeats; skips the demo.")
    ] = False,
    tiny: Annotated[bool, typer.Option("--tiny", hidden=True, help="Toy sizes: only checks that it all runs.")] = False,
    only: Annotated[
        str | None,
        typer.Option(
            "--only",
            help="Comma-separated benchmarks: raycast,mcl,field,route,grid,sim,teach,qualitative,image-mcl,demo.",
        ),
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the results here (JSON).")] = None,
    markdown: Annotated[
        Path | None, typer.Option("--markdown", help="Also write the table as Markdown (as in docs/performance.md).")
    ] = None,
) -> None:
    """Run the performance suite and print each figure beside its peer's, with the goals."""
    from toponav.eval.perf import goal_summary, results_markdown, run_suite

    check_output_file(json_out, "--json")
    check_output_file(markdown, "--markdown")
    profile = "tiny" if tiny else "quick" if quick else "full"
    names = [n.strip() for n in only.split(",") if n.strip()] if only else None
    with progress_out.status("starting") as status:
        doc = run_suite(profile, names, progress=lambda s: status.update(escape(s)))
    console.print(results_table(doc))
    met, missed, undecided = goal_summary(doc)
    console.print(f"goals: {met} met, {missed} missed, {undecided} undecided")
    if json_out is not None:
        json_out.parent.mkdir(parents=True, exist_ok=True)
        json_out.write_text(json.dumps(doc, indent=2) + "\n")
        console.print(f"wrote {escape(str(json_out))}")
    if markdown is not None:
        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(results_markdown(doc))
        console.print(f"wrote {escape(str(markdown))}")


def sketch_table(doc: dict, world: str, method: str) -> Table:
    """The paper's Table I for one world and method: path, length, success/attempts per sketch, average."""
    rows = [r for r in doc["rows"] if r["world"] == world and r["method"] == method]
    labels = sorted({r["sketch"] for r in rows})
    quality = {r["sketch"]: r["quality"] for r in rows}
    table = Table(title=f"toponav bench sketch · {world} · method {method}")
    table.add_column("path")
    table.add_column("length", justify="right")
    for lab in labels:
        table.add_column(f"{lab} ({quality[lab]})", justify="right")
    for path in dict.fromkeys(r["path"] for r in rows):
        mine = {r["sketch"]: r for r in rows if r["path"] == path}
        cells = [f"{mine[lab]['successes']}/{mine[lab]['attempts']}" if lab in mine else "-" for lab in labels]
        table.add_row(escape(path), f"{next(iter(mine.values()))['length_m']:.1f} m", *cells)
    table.add_section()
    per = doc["summary"][world][method]
    avg = [f"{100 * per[lab]['success_rate']:.1f} %" if per[lab]["success_rate"] is not None else "-" for lab in labels]
    lengths = [r["length_m"] for r in rows if r["sketch"] == labels[0]]
    table.add_row("average", f"{np.mean(lengths):.1f} m", *avg)
    return table


@bench_app.command()
def sketch(
    out: Annotated[Path, typer.Option(help="Folder for the sketches, scenarios, figures and JSON.")] = Path(
        "toponav-bench-sketch"
    ),
    data: Annotated[Path | None, typer.Option(help="The shared data folder (for the Willow Garage map).")] = Path(
        "../shared/data"
    ),
    worlds: Annotated[str | None, typer.Option(help="Comma-separated worlds (office-loop, willow-garage).")] = None,
    trials: Annotated[int, typer.Option(help="Trials per path, sketch and method.")] = 10,
    paths: Annotated[int | None, typer.Option(help="Only the first N paths of each world's route.")] = None,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="1 trial of the first path on office-loop, method sketch (unless --worlds / --methods): a smoke run.",
        ),
    ] = False,
    methods: Annotated[
        str | None, typer.Option(help="Comma-separated methods: sketch,metric [default: both; sketch with --quick].")
    ] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
    executor: Annotated[str, typer.Option("--executor", help=EXECUTOR_HELP)] = "local",
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
) -> None:
    """The sketch paper's experiment: 4 sketches x sequential paths x trials, `sketch` beside `metric`."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.eval.sketch_bench import QUICK_WORLD, SKETCHES, bench_worlds, run_sketch_bench

    check_output_dir(out, "--out")
    check_output_file(json_out, "--json")
    ex = parse_executor(executor, workers)
    names = [w.strip() for w in worlds.split(",") if w.strip()] if worlds else None
    meths = [m.strip() for m in (methods or ("sketch" if quick else "sketch,metric")).split(",") if m.strip()]
    if paths is not None and paths < 1:
        raise ConfigError(f"--paths: expected >= 1, got {paths}")
    n_trials, n_paths = (1, 1) if quick else (trials, paths)
    if quick and names is None:
        names = [QUICK_WORLD]
    with output_dir(out, "--out") as tmp:
        avail, _ = bench_worlds(data, tmp)
        chosen = [w for w in avail if names is None or w.name in names]
        total = sum(len(w.route[:-1][: n_paths or None]) for w in chosen) * len(SKETCHES) * len(meths) * n_trials
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("runs"),
            TimeElapsedColumn(),
            console=progress_out,
        ) as progress:
            bar = progress.add_task("bench sketch", total=total)

            def done(what: str, k: int) -> None:
                progress.update(bar, advance=k, description=escape(what))

            doc = run_sketch_bench(
                tmp, data_dir=data, worlds=names, methods=meths, trials=n_trials, paths=n_paths, workers=workers,
                executor=ex, progress=done,
            )  # fmt: skip
        for w, per_method in doc["summary"].items():
            for m in sorted(per_method, key=lambda m: (m != "sketch", m)):
                console.print(sketch_table(doc, w, m))
        for m, per_q in doc["by_quality"].items():
            parts = [
                f"{q} {100 * v['success_rate']:.1f} % ({v['successes']}/{v['attempts']})"
                + (
                    f", scale error {100 * v['scale_error_median']:.1f} %"
                    if v["scale_error_median"] is not None
                    else ""
                )
                for q, v in per_q.items()
            ]
            console.print(f"{m}: " + "; ".join(parts), highlight=False)
        for note in doc["notes"]:
            console.print(f"note: {escape(note)}")
        if json_out is not None:
            from toponav.core.fileio import atomic_write_text

            atomic_write_text(json_out, json.dumps(doc, indent=2) + "\n")
    console.print(f"wrote {escape(str(out / 'sketch_bench.json'))} and figures under {escape(str(out))}")


def floorplan_table(doc: dict) -> Table:
    """Method x route: leg and route success, mean time and path length of the routes, failures by reason."""
    table = Table(title="toponav bench floorplan · topometric vs metric on the plan", show_lines=False)
    for col, just in (
        ("world", "left"),
        ("route", "left"),
        ("length", "right"),
        ("junct.", "right"),
        ("method", "left"),
        ("trials", "right"),
        ("legs ok", "right"),
        ("routes ok", "right"),
        ("mean time (ok routes)", "right"),
        ("mean path (ok routes)", "right"),
        ("failures by reason", "left"),
    ):
        table.add_column(col, justify=just, overflow="fold")
    last = None
    for r in doc["summary"]:
        info = doc["worlds"][r["world"]]["routes"][r["route"]]
        if last is not None and last != (r["world"], r["route"]):
            table.add_section()
        last = (r["world"], r["route"])
        fails = ", ".join(f"{k} {v}" for k, v in r["failures_by_reason"].items()) or "-"
        table.add_row(
            escape(r["world"]),
            escape(r["route"]),
            f"{info['length_m']:.0f} m",
            str(info["junctions"]),
            escape(r["method"]),
            str(r["trials"]),
            f"{100 * r['leg_success_rate']:.0f} % of {r['legs']}",
            f"{100 * r['route_success_rate']:.0f} %",
            "-" if r["mean_time_s"] is None else f"{r['mean_time_s']:.0f} s",
            "-" if r["mean_path_length_m"] is None else f"{r['mean_path_length_m']:.0f} m",
            escape(fails),
        )
    return table


@bench_app.command()
def floorplan(
    out: Annotated[Path, typer.Option("--out", help="Folder for the worlds, scenarios, figures and JSON.")] = Path(
        "toponav-bench-floorplan"
    ),
    data: Annotated[
        Path | None, typer.Option("--data", help="The shared data folder (real plans); default ../shared/data.")
    ] = None,
    worlds: Annotated[
        str | None,
        typer.Option("--worlds", help="Comma-separated: hospital-section, office-loop, office-comb, office-open."),
    ] = None,
    trials: Annotated[int, typer.Option("--trials", help="Trials per route and method.")] = 10,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="Smoke size: 1 trial of the first 2 legs of office-loop's first route, method topometric "
            "(unless --worlds / --methods).",
        ),
    ] = False,
    methods: Annotated[
        str | None,
        typer.Option(
            "--methods", help="Comma-separated methods [default: topometric,metric; topometric with --quick]."
        ),
    ] = None,
    people: Annotated[int | None, typer.Option("--people", help="People per world (default: the world's own).")] = None,
    workers: Annotated[int | None, typer.Option("--workers", help="Worker processes (default: all cores).")] = None,
    executor: Annotated[str, typer.Option("--executor", help=EXECUTOR_HELP)] = "local",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the worlds' perturbations.")] = 0,
    success_radius: Annotated[
        float, typer.Option("--success-radius", help="Goal radius [m] in the world frame.")
    ] = 1.0,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
) -> None:
    """The floor-plan paper's experiment: `topometric` beside `metric` on plans the buildings differ from."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.core.fileio import atomic_write_text
    from toponav.eval.floorplan_bench import (
        DEFAULT_WORLDS,
        QUICK_WORLD,
        WORLDS,
        BenchConfig,
        run_bench,
        write_figures,
    )

    check_seed(seed)
    check_output_dir(out, "--out")
    check_output_file(json_out, "--json")
    names = tuple(w.strip() for w in worlds.split(",") if w.strip()) if worlds else DEFAULT_WORLDS
    if quick and not worlds:
        names = (QUICK_WORLD,)
    if methods is None:
        methods = "topometric" if quick else "topometric,metric"
    routes = None
    if quick:
        routes = {w: dict(list(WORLDS[w].routes.items())[:1]) for w in names if w in WORLDS}
    cfg = BenchConfig(
        worlds=names,
        methods=tuple(m.strip() for m in methods.split(",") if m.strip()),
        trials=1 if quick else trials,
        routes=routes,
        max_legs=2 if quick else None,
        workers=workers,
        executor=parse_executor(executor, workers),
        seed=seed,
        data_dir=data,
        people=people,
        success_radius=success_radius,
    )
    with output_dir(out, "--out") as tmp:
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=progress_out,
        ) as progress:
            task = progress.add_task("preparing worlds", total=None)

            def started(total: int) -> None:
                progress.update(task, total=total, description="trials")

            def ended(label: str) -> None:
                progress.update(task, advance=1, description=escape(label))

            run = run_bench(cfg, tmp, on_start=started, on_trial=ended)
        wide = console if console.is_terminal else Console(width=170)
        wide.print(floorplan_table(run.doc))
        for r in run.doc["per_world"]:
            console.print(
                f"{escape(r['world'])} · {escape(r['method'])}: {100 * r['leg_success_rate']:.1f} % of"
                f" {r['legs']} legs, {100 * r['route_success_rate']:.0f} % of {r['trials']} routes"
            )
        text = json.dumps(run.doc, indent=1) + "\n"
        atomic_write_text(tmp / "floorplan_bench.json", text)
        if json_out is not None:
            atomic_write_text(json_out, text)
        pngs = write_figures(run, tmp)
    console.print(f"wrote {escape(str(out / 'floorplan_bench.json'))} and {len(pngs)} figures under {escape(str(out))}")


def realmaps_table(doc: dict) -> Table:
    """Map x method: tasks, success, success after a failed task, collisions, failures by reason."""
    table = Table(title="toponav bench realmaps · every method on every real map", show_lines=False)
    for col, just in (
        ("map", "left"),
        ("method", "left"),
        ("tasks", "right"),
        ("success", "right"),
        ("after a failure", "right"),
        ("collisions", "right"),
        ("failures by reason", "left"),
    ):
        table.add_column(col, justify=just, overflow="fold")

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.0f} %"

    last = None
    for r in doc["results"]:
        if last is not None and last != r["map"]:
            table.add_section()
        last = r["map"]
        after = pct(r["after_failure_success_rate"]) + (
            f" of {r['tasks_after_failure']}" if r["tasks_after_failure"] else ""
        )
        table.add_row(
            escape(r["map"]),
            escape(r["method"] + (f" ({r['quality']})" if r["quality"] else "")),
            str(r["tasks"]),
            pct(r["success_rate"]),
            after,
            str(r["collisions"]),
            escape(", ".join(f"{k} {v}" for k, v in r["failures_by_reason"].items()) or "-"),
        )
    return table


def _names(text: str | None) -> tuple[str, ...] | None:
    return tuple(dict.fromkeys(t.strip() for t in text.split(",") if t.strip())) if text is not None else None


@bench_app.command()
def realmaps(
    methods: Annotated[
        str, typer.Option("--methods", help="Comma-separated: metric, topometric, sketch.")
    ] = "metric,topometric,sketch",
    maps: Annotated[
        str | None, typer.Option("--maps", help="Comma-separated map names (default: all with data; see --list).")
    ] = None,
    trials: Annotated[int | None, typer.Option("--trials", help="Tours (trials) per map [default: 3].")] = None,
    goals: Annotated[int | None, typer.Option("--goals", help="Goals per tour, after the start [default: 6].")] = None,
    qualities: Annotated[
        str, typer.Option("--qualities", help="Sketch qualities for `sketch`: good, fair, poor.")
    ] = "good,fair,poor",
    quick: Annotated[
        bool,
        typer.Option("--quick", help="Smoke size: 3 small maps, 2 tours of 2 goals (unless --maps/--trials/--goals)."),
    ] = False,
    workers: Annotated[int | None, typer.Option("--workers", help="Worker processes (default: all cores).")] = None,
    executor: Annotated[str, typer.Option("--executor", help=EXECUTOR_HELP)] = "local",
    out: Annotated[Path, typer.Option("--out", help="Folder for maps, scenarios, figures, JSON and Markdown.")] = Path(
        "toponav-bench-realmaps"
    ),
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the results JSON here.")] = None,
    data: Annotated[Path | None, typer.Option("--data", help="The shared data folder; default ../shared/data.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the tours, worlds and sketches.")] = 0,
    figures: Annotated[bool, typer.Option("--figures/--no-figures", help="One trajectory PNG per failed task.")] = True,
    people: Annotated[bool, typer.Option("--people/--no-people", help="People in the topometric worlds.")] = True,
    list_maps: Annotated[bool, typer.Option("--list", help="List the maps and exit.")] = False,
) -> None:
    """Every method with its natural prior on every real map of the data folder: tours over the reachable area."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from toponav.core.fileio import atomic_write_text
    from toponav.eval import realmaps as rm

    check_seed(seed)
    if not list_maps:
        check_output_dir(out, "--out")
        check_output_file(json_out, "--json")
    cfg = rm.RealMapsConfig(
        maps=_names(maps) if maps is not None else (rm.QUICK_MAPS if quick else None),
        methods=_names(methods) or (),
        qualities=_names(qualities) or (),
        trials=trials if trials is not None else (rm.QUICK_TRIALS if quick else rm.RealMapsConfig.trials),
        goals=goals if goals is not None else (rm.QUICK_GOALS if quick else rm.RealMapsConfig.goals),
        workers=workers,
        seed=seed,
        data_dir=data,
        figures=figures,
        people=people,
        executor=parse_executor(executor, workers),
    )
    chosen, notes = rm.resolve_maps(cfg)  # bad input fails here, before any work
    if list_maps:
        table = Table(title="toponav bench realmaps · maps")
        for col in ("map", "kind", "robot radius", "description"):
            table.add_column(col)
        for m in chosen:
            table.add_row(escape(m.name), m.kind, f"{m.robot_radius:g} m", escape(m.description))
        console.print(table)
        for n in notes:
            console.print(f"note: {escape(n)}", highlight=False)
        return
    with output_dir(out, "--out", keep=("cache",)) as tmp:
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=progress_out,
        ) as progress:
            bar = progress.add_task("starting", total=None)
            doc = rm.run_realmaps(
                cfg,
                tmp,
                rm.Progress(
                    total=lambda n: progress.update(bar, total=n),
                    phase=lambda s: progress.update(bar, description=escape(s)),
                    done=lambda s: progress.update(bar, advance=1, description=escape(s)),
                ),
            )
    wide = console if console.is_terminal else Console(width=160)
    wide.print(realmaps_table(doc))
    for m, v in doc["overall"]["by_method"].items():
        after = v["after_failure_success_rate"]
        cascade = "no task followed a failed one"
        if after is not None:
            cascade = f"{100 * after:.1f} % of the {v['tasks_after_failure']} tasks after a failed one"
        console.print(f"{escape(m)}: {100 * v['success_rate']:.1f} % of {v['tasks']} tasks; {cascade}", highlight=False)
    for n in doc["notes"]:
        console.print(f"note: {escape(n)}", highlight=False)
    if json_out is not None:
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
    console.print(
        f"wrote {escape(str(out / 'realmaps.json'))}, {escape(str(out / 'realmaps.md'))} and"
        f" {len(doc['figures'])} failure figures; wall time {doc['wall_time_s']:.0f} s",
        highlight=False,
    )


def _register_qualitative() -> None:
    from toponav.cli.qualitative_cmd import posegraph, qualitative

    bench_app.command("qualitative")(qualitative)
    bench_app.command("posegraph")(posegraph)


_register_qualitative()
