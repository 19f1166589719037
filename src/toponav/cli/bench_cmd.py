"""``toponav bench perf``: the performance suite against named peers.

::

    toponav bench perf [--quick] [--only raycast,mcl,...] [--json OUT] [--markdown OUT.md]

Peers come from the ``bench`` extra (``pip install -e ".[bench]"``, see
docs/performance.md); a missing one leaves its rows marked "peer not
installed". The exit code is 0 whatever the goals say: the goals are
reported, not enforced.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

bench_app = typer.Typer(
    help="Benchmarks: toponav's hot paths beside the libraries a user would otherwise pick.", no_args_is_help=True
)
console = Console()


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
        str | None, typer.Option("--only", help="Comma-separated benchmarks: raycast,mcl,field,route,grid,sim,demo.")
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the results here (JSON).")] = None,
    markdown: Annotated[
        Path | None, typer.Option("--markdown", help="Also write the table as Markdown (as in docs/performance.md).")
    ] = None,
) -> None:
    """Run the performance suite and print each figure beside its peer's, with the goals."""
    from toponav.eval.perf import goal_summary, results_markdown, run_suite

    profile = "tiny" if tiny else "quick" if quick else "full"
    names = [n.strip() for n in only.split(",") if n.strip()] if only else None
    with console.status("starting") as status:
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
