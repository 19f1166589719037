"""The ``toponav`` command line.

Every user mistake, unreadable input or unwritable output ends as one plain
``error: ...`` line on stderr and exit code 2 (130 when interrupted, Ctrl-C);
a run whose tasks did not all succeed exits 1.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

import toponav
from toponav.cli.consoles import make_console, progress_console
from toponav.cli.outputs import check_output_dir, check_output_file, check_seed, output_dir
from toponav.cli.sweep_cmd import EXECUTOR_HELP
from toponav.core.config import MAX_TRIALS
from toponav.core.errors import ToponavError


class _Interrupted(BaseException):
    """Ctrl-C reached a command; carried past click, which would turn it into a silent exit."""


def _from_interrupt(err: BaseException) -> bool:
    """True when ``err`` was raised while handling a KeyboardInterrupt (numba turns one into SystemError)."""
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


class _Group(typer.core.TyperGroup):
    def parse_args(self, ctx, args):
        # A bare group (`toponav`, `toponav log`) asks for help: print it and exit 0, not 2.
        if not args and self.no_args_is_help and not ctx.resilient_parsing:
            typer.echo(ctx.get_help())
            ctx.exit(0)
        return super().parse_args(ctx, args)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise _Interrupted() from None
        except Exception as err:
            if _from_interrupt(err):
                raise _Interrupted() from None
            raise


app = typer.Typer(
    cls=_Group,
    name="toponav",
    help="Robot navigation on maps that are not metrically right: run scenarios, compare methods.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts give units in [brackets]; never read them as markup
    context_settings={"help_option_names": ["-h", "--help"]},  # inherited by every subcommand
)
worlds_app = typer.Typer(help="The bundled simulated worlds.", no_args_is_help=True)
app.add_typer(worlds_app, name="worlds", cls=_Group)


def _add_subcommands() -> None:
    from toponav.cli.bench_cmd import bench_app
    from toponav.cli.build_cmd import build_app
    from toponav.cli.log_cmd import log_app
    from toponav.cli.ros_cmd import ros_app
    from toponav.cli.route_cmd import route_app
    from toponav.cli.sketch_cmd import sketch_app
    from toponav.cli.sweep_cmd import sweep
    from toponav.cli.vision_cmd import vision_app

    app.add_typer(bench_app, name="bench", cls=_Group)
    app.add_typer(build_app, name="build", cls=_Group)
    app.add_typer(log_app, name="log", cls=_Group)
    app.add_typer(ros_app, name="ros", cls=_Group)
    app.add_typer(route_app, name="route", cls=_Group)
    app.add_typer(sketch_app, name="sketch", cls=_Group)
    app.add_typer(vision_app, name="vision", cls=_Group)
    app.command("sweep")(sweep)
    from toponav.cli.serve_cmd import serve_cmd

    app.command("serve")(serve_cmd)

    from toponav.cli.teach_cmd import bench_teach_cmd, teach_cmd, teach_import_cmd

    app.command("teach")(teach_cmd)
    app.command("teach-import")(teach_import_cmd)
    bench_app.command("teach")(bench_teach_cmd)

    from toponav.cli.image_mcl_cmd import bench_image_mcl_cmd, build_visual_cmd

    build_app.command("visual")(build_visual_cmd)
    bench_app.command("image-mcl")(bench_image_mcl_cmd)


_add_subcommands()

console = make_console()
progress_out = progress_console()
err_console = Console(stderr=True)

DEMO_WORLD = "office-loop"
DEMO_SCENARIO = "demo.yaml"


def _version(value: bool) -> None:
    if value:
        console.print(f"toponav {toponav.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """toponav: navigation on floor plans, sketches, teach runs and place graphs."""


def _summary_table(result) -> Table:
    s = result.summary()
    table = Table(title=f"{result.scenario.name} · method {result.scenario.method}")
    for col in ("leg", "tasks", "success"):
        table.add_column(col, justify="right" if col != "leg" else "left")
    for leg, g in s["per_leg"].items():
        table.add_row(leg, str(g["tasks"]), f"{100 * g['success_rate']:.0f} %")
    table.add_section()
    table.add_row("all", str(s["tasks"]), f"{100 * s['success_rate']:.1f} %")
    return table


def summary_line(s: dict) -> str:
    """The run's summary as one plain line (no dict reprs): means over the successful tasks only."""
    if s["mean_time_s"] is not None:
        means = (
            f"over the {s['succeeded']} successful task{'s' if s['succeeded'] != 1 else ''}:"
            f" mean time {s['mean_time_s']:.1f} s,"
            f" mean path {s['mean_path_length_m']:.1f} m"
        )
    else:
        means = "no successful task (no mean time or path)"
    reasons = s["failures_by_reason"] or {}
    failures = ", ".join(f"{k} {v}" for k, v in sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))) or "none"
    return f"{means} · collisions {s['collisions']} · failures: {failures}"


def _print_summary(result) -> None:
    console.print(_summary_table(result))
    console.print(summary_line(result.summary()), markup=False, highlight=False, soft_wrap=True)


def _run_with_progress(scenario, workers: int | None, executor=None, observer=None):
    from toponav.eval.runner import run_scenario

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("trials"),
        TimeElapsedColumn(),
        console=progress_out,
        transient=False,
    ) as progress:
        bar = progress.add_task(f"{scenario.name} ({scenario.method})", total=len(scenario.seeds))

        def done(trial) -> None:
            ok = sum(r["success"] for r in trial.records)
            progress.console.print(f"  seed {trial.seed}: {ok}/{len(trial.records)} tasks succeeded")
            progress.advance(bar)

        return run_scenario(scenario, workers=workers, on_trial=done, executor=executor, observer=observer)


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(metavar="SCENARIO", help="Scenario YAML file.")],
    trials: Annotated[int | None, typer.Option(help="Number of trials (seeds SEED..SEED+N-1).")] = None,
    method: Annotated[
        str | None,
        typer.Option(
            metavar="METHOD",
            help="Navigation method overriding the scenario's: metric, topometric, sketch, ... "
            "(an unknown name is refused before the run, with the list).",
        ),
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the results JSON here.")] = None,
    report: Annotated[Path | None, typer.Option(help="Write report.md, PNGs and results.json here.")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
    seed: Annotated[int | None, typer.Option(help="First seed (>= 0).")] = None,
    executor: Annotated[str, typer.Option("--executor", help=EXECUTOR_HELP)] = "local",
    max_trials: Annotated[
        int,
        typer.Option(
            "--max-trials",
            help=f"Refuse runs of more trials than this (from --trials, the scenario's trials or seeds); "
            f"raise it to run more [default: {MAX_TRIALS}].",
            show_default=False,
        ),
    ] = MAX_TRIALS,
    rerun: Annotated[
        Path | None,
        typer.Option(
            "--rerun",
            metavar="OUT.rrd",
            help="Record every trial (maps, scans, particles, estimate, truth, graph, path) as a Rerun file; "
            "the trials then run one after another in this process (needs the rerun extra).",
        ),
    ] = None,
) -> None:
    """Run a scenario: every trial and task, with a summary table; exit 1 unless all tasks succeed."""
    from toponav.eval.report import write_report, write_results_json
    from toponav.eval.scenario import load_scenario

    if workers is not None and workers < 1:
        raise ToponavError(f"--workers: expected >= 1, got {workers}")
    if max_trials < 1:
        raise ToponavError(f"--max-trials: expected >= 1, got {max_trials}")
    if trials is not None and trials > max_trials:
        raise ToponavError(
            f"--trials {trials}: above the limit of {max_trials} trials; raise it with --max-trials {trials}"
        )
    check_seed(seed)
    if method is not None:
        from toponav.navigation import NAVIGATORS

        if method not in NAVIGATORS:
            raise ToponavError(f"--method: unknown method {method!r}; known: {', '.join(NAVIGATORS.names())}")
    check_output_file(json_out, "--json")
    check_output_dir(report, "--report")
    check_output_file(rerun, "--rerun")
    if rerun is not None:
        from toponav.eval.rerun_rec import import_rerun

        import_rerun()
    from toponav.eval.executors import parse_executor

    ex = parse_executor(executor, workers)
    sc = load_scenario(scenario, max_trials=max_trials).with_overrides(
        method=method, trials=trials, seed=seed, max_trials=max_trials
    )
    if rerun is None:
        result = _run_with_progress(sc, workers, ex)
    else:
        from toponav.eval.rerun_rec import scenario_recording

        with scenario_recording(rerun, sc) as observer:
            result = _run_with_progress(sc, workers, ex, observer=observer)
    _print_summary(result)
    if rerun is not None:
        console.print(f"rerun recording: {escape(str(rerun))}  (view it with: rerun {escape(str(rerun))})")
    if json_out is not None:
        write_results_json(result, json_out)
        console.print(f"results: {escape(str(json_out))}")
    if report is not None:
        with output_dir(report, "--report") as tmp:
            write_report(result, tmp)
        console.print(f"report: {escape(str(report / 'report.md'))}")
    s = result.summary()
    raise typer.Exit(0 if s["succeeded"] == s["tasks"] else 1)


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Where to write the report.")] = Path("toponav-demo"),
    workers: Annotated[int | None, typer.Option(help="Worker processes (default: all cores).")] = None,
) -> None:
    """Run the bundled demo: the metric baseline across an office, end to end."""
    from toponav.eval.report import write_report
    from toponav.eval.scenario import load_scenario
    from toponav.sim.worlds import world_path

    check_output_dir(out, "--out")
    t0 = time.perf_counter()
    path = world_path(DEMO_WORLD) / DEMO_SCENARIO
    sc = load_scenario(path)
    console.print(
        f"[bold]toponav demo[/bold]: world [cyan]{DEMO_WORLD}[/cyan], method [cyan]{sc.method}[/cyan], "
        f"{len(sc.seeds)} trials x {len(sc.tasks)} tasks ({' -> '.join([sc.start_hint.place or 'start', *sc.tasks])})"
    )
    result = _run_with_progress(sc, workers)
    _print_summary(result)
    with output_dir(out, "--out") as tmp:
        write_report(result, tmp)
    console.print(
        f"report: [green]{escape(str(out / 'report.md'))}[/green], "
        f"trajectories: {escape(str(out))}/trajectory_seed*.png, "
        f"results: {escape(str(out / 'results.json'))}  ({time.perf_counter() - t0:.1f} s)"
    )
    s = result.summary()
    raise typer.Exit(0 if s["succeeded"] == s["tasks"] else 1)


@worlds_app.command("list")
def worlds_list() -> None:
    """List the bundled worlds."""
    from toponav.sim.worlds import list_worlds

    table = Table(title="bundled worlds")
    table.add_column("name")
    table.add_column("description")
    for info in list_worlds():
        table.add_row(info.name, info.description)
    console.print(table)


@worlds_app.command("export")
def worlds_export(
    name: Annotated[str, typer.Argument(metavar="NAME", help="World name (see `toponav worlds list`).")],
    dest: Annotated[Path, typer.Argument(metavar="DEST", help="Folder to write the ROS maps and scenario.yaml into.")],
) -> None:
    """Write a bundled world as ROS map files (world, plan), places.yaml and scenario.yaml."""
    from toponav.sim.worlds import export_world

    check_output_dir(dest, "DEST")
    with output_dir(dest, "DEST") as tmp:
        scenario = dest / export_world(name, tmp).relative_to(tmp)
    for p in sorted(scenario.parent.iterdir()):
        console.print(str(p), markup=False, highlight=False)
    console.print(f"run it with: toponav run {scenario}", markup=False, highlight=False)


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _os_error_text(err: OSError) -> str:
    reason = err.strerror or str(err)
    if err.filename is None:
        return reason
    name = os.fsdecode(err.filename)
    if err.filename2 is not None:
        name = f"{name} -> {os.fsdecode(err.filename2)}"
    return f"{name}: {reason}"


def print_error(message: str) -> None:
    """Write one ``error: ...`` line to stderr: plain text, never rich markup (paths may hold ``[...]``)."""
    label = "\x1b[31merror:\x1b[0m" if sys.stderr.isatty() and not os.environ.get("NO_COLOR") else "error:"
    sys.stderr.write(f"{label} {_one_line(message)}\n")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning errors into one clear line.

    Returns the exit code: 0 success, 1 some tasks failed, 2 bad input or an
    output that cannot be written (any toponav error or ``OSError``), 130
    interrupted (Ctrl-C). A usage mistake (an unknown option, a value not
    among an option's choices) is one ``error:`` line too, with where to find
    the help, and exit 2.
    """
    try:
        rv = app(args=argv, prog_name="toponav", standalone_mode=False)
    except typer.Abort:  # the command-line parser's word for Ctrl-C (or EOF) at a prompt
        print_error("interrupted")
        return 130
    except typer.TyperException as err:  # usage: unknown option, bad choice, missing argument
        ctx = getattr(err, "ctx", None)
        where = f" (see `{ctx.command_path} -h`)" if ctx is not None else ""
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        print_error(f"{message}{where}")
        return 2
    except ToponavError as err:
        print_error(str(err) or type(err).__name__)
        return 2
    except OSError as err:
        print_error(_os_error_text(err))
        return 2
    except SystemExit as ex:
        code = ex.code
        return code if isinstance(code, int) else (0 if code is None else 2)
    except (KeyboardInterrupt, _Interrupted):
        print_error("interrupted")
        return 130
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
