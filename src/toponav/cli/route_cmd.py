"""``toponav route ...``: topological maps as Nav2 route graphs, and routes on them.

::

    toponav route export MAP.json -o graph.geojson     a TopoMap as a Nav2 Route Server graph
    toponav route import graph.geojson -o MAP.json     a Nav2 route graph as a TopoMap
    toponav route plan MAP --from A --to B [--cost length|cost|time] [--json OUT]

MAP is a TopoMap JSON (``toponav build floorplan``) or a Nav2 route graph
(``.geojson``); ``--from`` / ``--to`` take a place name or a node id.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from toponav.cli.consoles import make_console
from toponav.cli.outputs import check_output_file
from toponav.core.errors import MapFormatError, UnknownName, UnknownPlace

route_app = typer.Typer(help="Topological maps as Nav2 route graphs, and routes on them.", no_args_is_help=True)
console = make_console()


def load_topomap(path: Path):
    """A TopoMap from its JSON file or from a Nav2 route graph (``.geojson``)."""
    from toponav.io.route_geojson import load_route_geojson
    from toponav.topology.graph import TopoMap

    if not path.exists():
        raise MapFormatError(f"{path}: no such map file")
    if path.suffix.lower() == ".geojson":
        return load_route_geojson(path)
    return TopoMap.load(path)


def _summary(m) -> str:
    kinds = ", ".join(f"{k} {v}" for k, v in sorted(Counter(n.kind for n in m.nodes).items()))
    kind = "directed" if m.directed else "undirected"
    return f"{len(m)} nodes ({kinds}), {m.number_of_edges} edges ({kind}), {len(m.places)} places"


@route_app.command("export")
def export_cmd(
    map_path: Annotated[Path, typer.Argument(metavar="MAP", help="TopoMap JSON (toponav build floorplan -o).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Nav2 route graph (GeoJSON) to write.")],
) -> None:
    """Write a topological map as a Nav2 Route Server graph (GeoJSON)."""
    from toponav.io.route_geojson import save_route_geojson

    check_output_file(out, "--out")
    m = load_topomap(map_path)
    save_route_geojson(m, out)
    arcs = m.number_of_edges * (1 if m.directed else 2)
    console.print(
        f"route graph: [green]{escape(str(out))}[/green]  {len(m)} nodes, {arcs} one-way edges ({_summary(m)})"
    )


@route_app.command("import")
def import_cmd(
    graph: Annotated[Path, typer.Argument(metavar="GRAPH", help="Nav2 route graph (GeoJSON).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="TopoMap JSON to write.")],
) -> None:
    """Read a Nav2 route graph into a topological map (TopoMap JSON)."""
    from toponav.io.route_geojson import load_route_geojson

    if not graph.exists():
        raise MapFormatError(f"{graph}: no such route graph")
    check_output_file(out, "--out")
    m = load_route_geojson(graph)
    m.save(out)
    console.print(f"map: [green]{escape(str(out))}[/green]  {_summary(m)}")


def _resolve(m, ref: str, option: str) -> str:
    if ref in m.places:
        return m.place(ref)
    if m.has_node(ref):
        return ref
    if m.places:
        known = f"places: {', '.join(sorted(m.places)[:20])}"
    else:
        known = f"no places; node ids {', '.join(m.node_ids[:5])}, ..."
    raise UnknownPlace(f"{option}: {ref!r} is neither a place nor a node id of the map ({known})")


@route_app.command("plan")
def plan_cmd(
    map_path: Annotated[Path, typer.Argument(metavar="MAP", help="TopoMap JSON or Nav2 route graph (.geojson).")],
    start: Annotated[str, typer.Option("--from", help="Start place name or node id.")],
    goal: Annotated[str, typer.Option("--to", help="Goal place name or node id.")],
    cost: Annotated[str, typer.Option(help="Edge cost: length | cost | time.")] = "length",
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the route here.")] = None,
) -> None:
    """The cheapest route between two places; exit 1 when there is none."""
    from toponav.core.errors import NoRoute
    from toponav.core.fileio import atomic_write_text
    from toponav.planning.route import EDGE_COSTS, plan_route

    check_output_file(json_out, "--json")
    m = load_topomap(map_path)
    try:
        EDGE_COSTS.get(cost)
    except UnknownName as err:
        raise UnknownName(f"--cost: {err}") from None
    s, g = _resolve(m, start, "--from"), _resolve(m, goal, "--to")
    try:
        r = plan_route(m, s, g, cost=cost)
    except NoRoute as err:
        console.print(f"[red]no route:[/red] {escape(str(err))}")
        raise typer.Exit(1) from None
    names = [m.node(n).name or n for n in r.nodes]
    table = Table(title=f"{start} -> {goal} on {map_path.name}")
    table.add_column("#", justify="right")
    table.add_column("node")
    table.add_column("kind")
    table.add_column(escape("x [m]"), justify="right")
    table.add_column(escape("y [m]"), justify="right")
    for i, n in enumerate(r.nodes):
        node = m.node(n)
        table.add_row(str(i), names[i], node.kind, f"{node.pose[0]:.2f}", f"{node.pose[1]:.2f}")
    console.print(table)
    console.print(f"{len(r.edges)} edges, length {r.length:.2f} m, {cost} {r.cost:.2f}")
    if json_out is not None:
        doc = {
            "map": str(map_path),
            "from": start,
            "to": goal,
            "cost_name": cost,
            "cost": r.cost,
            "length_m": r.length,
            "nodes": r.nodes,
            "names": names,
            "path": r.path.tolist(),
        }
        atomic_write_text(json_out, json.dumps(doc, indent=1) + "\n")
        console.print(f"route: {escape(str(json_out))}")
