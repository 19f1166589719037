"""``toponav build ...``: build maps from priors.

::

    toponav build floorplan IMAGE (--resolution R | --scale-points X1,Y1,X2,Y2,DIST)
                            [--places places.yaml] [--robot-radius 0.25] -o MAP.json
                            [--png OVERLAY.png] [--grid-out plan.yaml] [--nav2-route graph.geojson]

IMAGE is a floor plan drawn to scale (PNG, JPG, PGM, 1-bit). Scale points
are pixel coordinates (x to the right, y down, as image viewers show them)
of two points a known distance [m] apart, e.g. the ends of the scale bar.
The places file holds ``{name: [x, y]}`` or ``{name: {prior: [x, y]}}`` in
the plan frame: metres, x to the right, y up, the origin at the image's
lower-left corner.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Annotated

import typer
import yaml

from toponav.cli.consoles import make_console
from toponav.cli.outputs import check_output_file
from toponav.core.errors import ConfigError
from toponav.core.textdoc import load_yaml

build_app = typer.Typer(help="Build maps from priors (floor plans, teach runs).", no_args_is_help=True)
console = make_console()


@build_app.callback()
def _build() -> None:
    """Build maps from priors (floor plans, teach runs)."""


def _floats(text: str, n: int, option: str) -> tuple[float, ...]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError as err:
        raise ConfigError(f"{option}: expected {n} comma-separated numbers, got {text!r}") from err
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{option}: expected {n} comma-separated finite numbers, got {text!r}")
    return vals


def read_places(path: Path) -> dict:
    """Places ``{name: (2,) array}`` from a YAML file ``{name: [x, y]}`` or ``{name: {prior: [x, y]}}``."""
    from toponav.topology.build_floorplan import places_from_mapping

    try:
        doc = load_yaml(path.read_text(encoding="utf-8"), str(path), ConfigError)
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read the places file ({getattr(err, 'strerror', None) or err})") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from None
    if doc is None:
        return {}
    try:
        return places_from_mapping(doc)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


@build_app.command("floorplan")
def floorplan_cmd(
    image: Annotated[Path, typer.Argument(metavar="IMAGE", help="Floor plan image (PNG, JPG, PGM, 1-bit).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="TopoMap JSON to write.")],
    resolution: Annotated[float | None, typer.Option(help="Plan scale [m per pixel].")] = None,
    scale_points: Annotated[
        str | None,
        typer.Option(help="X1,Y1,X2,Y2,DIST: two pixel points (x right, y down) DIST metres apart."),
    ] = None,
    places: Annotated[Path | None, typer.Option(help="YAML {name: [x, y]} of named places [m, plan frame].")] = None,
    robot_radius: Annotated[float, typer.Option(help="Robot radius [m].")] = 0.25,
    node_radius: Annotated[float, typer.Option(help="Radius of a node's region [m].")] = 3.5,
    png: Annotated[Path | None, typer.Option(help="Draw the map over the plan here.")] = None,
    grid_out: Annotated[Path | None, typer.Option(help="Also write the cleaned plan as a ROS map YAML.")] = None,
    nav2_route: Annotated[
        Path | None, typer.Option(help="Also write the map as a Nav2 Route Server graph (GeoJSON).")
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Import an image that looks like a photograph, not a drawn plan.")
    ] = False,
) -> None:
    """Import a floor plan and build its topometric map: junctions, rooms, doors, guide points, anchors."""
    from toponav.maps.floorplan import import_floorplan
    from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap

    if (resolution is None) == (scale_points is None):
        raise ConfigError("give the plan's scale with exactly one of --resolution and --scale-points")
    for path, option in ((out, "--out"), (png, "--png"), (grid_out, "--grid-out"), (nav2_route, "--nav2-route")):
        check_output_file(path, option)
    t0 = time.perf_counter()
    sp = _floats(scale_points, 5, "--scale-points") if scale_points is not None else None
    pl = read_places(places) if places is not None else {}
    cfg = FloorPlanGraphConfig(robot_radius=robot_radius, node_radius=node_radius)
    plan = import_floorplan(image, resolution, scale_points=sp, force=force)
    t1 = time.perf_counter()
    tm = build_floorplan_topomap(plan.grid, pl, cfg)
    tm.attrs["plan"]["image"] = str(image)
    t2 = time.perf_counter()
    tm.save(out)
    g = plan.grid
    w, h = plan.stats["building_size"]
    st = tm.attrs["stats"]
    kinds = ", ".join(f"{v} {k}" for k, v in sorted(st["kinds"].items()))
    console.print(
        f"plan: {image.name} at {plan.plan_resolution:.4g} m/pixel, building {w:.1f} x {h:.1f} m, grid "
        f"{g.shape[1]} x {g.shape[0]} cells of {g.resolution:.3g} m ({t1 - t0:.1f} s)",
        highlight=False,
    )
    console.print(
        f"map: [green]{out}[/green]  {st['nodes']} nodes ({kinds}), {st['edges']} edges, "
        f"{st['edge_length_total']:.0f} m of nominal paths ({t2 - t1:.1f} s)",
        highlight=False,
    )
    if grid_out is not None:
        from toponav.io.ros_map import save_ros_map

        save_ros_map(g, grid_out)
        console.print(f"plan grid: {grid_out}", markup=False)
    if nav2_route is not None:
        from toponav.io.route_geojson import save_route_geojson

        save_route_geojson(tm, nav2_route)
        console.print(f"route graph: {nav2_route}", markup=False)
    if png is not None:
        from toponav.viz.topomap import render_topomap_png

        render_topomap_png(tm, g, png, title=f"{image.name}: {st['nodes']} nodes, {st['edges']} edges")
        console.print(f"picture: {png}", markup=False)
