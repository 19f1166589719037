"""``toponav sketch ...``: sketch maps from drawings, and synthetic sketches of a world.

::

    toponav sketch import IMAGE --approx-resolution R -o sketch.yaml [--png preview.png]
    toponav sketch synth WORLD.yaml --quality good|fair|poor --seed S -o DIR
                         [--walls plan.yaml] [--places places.yaml] [--start NAME] [--tasks A,B,...]

``import`` turns a photographed, scanned or app-drawn sketch into a ROS map
(YAML + PGM) at a nominal resolution. ``synth`` draws the sketch a person
might of a world, keeps the exact world -> sketch map (``warp.json``) and
writes a ready ``scenario.yaml`` with the places in both frames.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import typer
import yaml

from toponav.cli.consoles import make_console
from toponav.cli.outputs import check_output_dir, check_output_file, check_seed, output_dir
from toponav.core.errors import ConfigError, ToponavError
from toponav.core.textdoc import load_yaml

sketch_app = typer.Typer(help="Sketch maps: import drawings, synthesise sketches of a world.", no_args_is_help=True)
console = make_console()


@sketch_app.callback()
def _sketch() -> None:
    """Sketch maps: import drawings, synthesise sketches of a world."""


@sketch_app.command("import")
def import_cmd(
    image: Annotated[Path, typer.Argument(metavar="IMAGE", help="Photo, scan or drawing of the sketch.")],
    approx_resolution: Annotated[
        float, typer.Option("--approx-resolution", help="Nominal size [m] of one pixel (the sketch is not to scale).")
    ],
    out: Annotated[Path, typer.Option("-o", "--out", help="ROS map YAML to write (the PGM goes beside it).")],
    png: Annotated[Path | None, typer.Option(help="Also draw the imported sketch here.")] = None,
) -> None:
    """Import a hand-drawn sketch as a map: strokes are walls, the paper outside the drawing is unknown."""
    from toponav.io.ros_map import save_ros_map
    from toponav.maps.sketch import dominant_direction, import_sketch

    check_output_file(out, "--out")
    check_output_file(png, "--png")
    grid = import_sketch(image, approx_resolution)
    save_ros_map(grid, out)
    try:
        phi = f"{np.degrees(dominant_direction(grid)):.1f} deg"
    except ToponavError:
        phi = "none found"
    w, h = grid.shape[1] * grid.resolution, grid.shape[0] * grid.resolution
    console.print(
        f"sketch: [green]{out}[/green]  {grid.shape[1]} x {grid.shape[0]} cells ({w:.1f} x {h:.1f} nominal m), "
        f"{100 * grid.free.mean():.0f} % free inside the drawing, dominant wall direction {phi}",
        highlight=False,
    )
    if png is not None:
        from toponav.viz.maps import render_grid_png

        render_grid_png(grid, png, title=f"{image.name} as a sketch map")
        console.print(f"picture: {png}", markup=False)


def _read_places(path: Path) -> dict[str, tuple[float, float]]:
    try:
        doc = load_yaml(path.read_text(encoding="utf-8"), str(path), ConfigError)
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read the places file ({getattr(err, 'strerror', None) or err})") from None
    except yaml.YAMLError:
        raise ConfigError(f"{path}: not valid YAML") from None
    if isinstance(doc, dict) and isinstance(doc.get("places"), dict):
        doc = doc["places"]
    if not isinstance(doc, dict) or not doc:
        raise ConfigError(f"{path}: expected {{name: [x, y]}} (or places: {{name: [x, y]}}) in world metres")
    out = {}
    for name, v in doc.items():
        if isinstance(v, dict):
            v = v.get("world")
        try:
            x, y = (float(c) for c in v)
        except (TypeError, ValueError):
            raise ConfigError(f"{path}: places.{name}: expected [x, y] in metres, got {v!r}") from None
        out[str(name)] = (x, y)
    return out


@sketch_app.command("synth")
def synth_cmd(
    world: Annotated[Path, typer.Argument(metavar="WORLD.yaml", help="ROS map of the true world.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for sketch.yaml/pgm, warp.json, scenario.yaml.")],
    quality: Annotated[
        Literal["good", "fair", "poor"], typer.Option(help="How far the local scales stray from 1.")
    ] = "fair",
    seed: Annotated[int, typer.Option(help="Seed of the drawing.")] = 0,
    walls: Annotated[
        Path | None, typer.Option(help="ROS map of the walls alone (e.g. plan.yaml); default: the world less clutter.")
    ] = None,
    places: Annotated[
        Path | None, typer.Option(help="YAML of named places [m, world frame]; default: places.yaml beside WORLD.")
    ] = None,
    start: Annotated[str | None, typer.Option(help="Start place (default: the first place).")] = None,
    tasks: Annotated[str | None, typer.Option(help="Comma-separated goal places (default: every other place).")] = None,
    trials: Annotated[int, typer.Option(help="Trials written into the scenario.")] = 10,
    png: Annotated[bool, typer.Option("--png/--no-png", help="Draw sketch.png beside the scenario.")] = True,
) -> None:
    """Draw the sketch a person might of WORLD and write a ready-to-run scenario on it."""
    from toponav.io.ros_map import load_ros_map
    from toponav.sim.sketch_synth import QUALITIES, synthesize_sketch, write_sketch_scenario

    if quality not in QUALITIES:
        raise ConfigError(f"--quality: expected one of {', '.join(QUALITIES)}, got {quality!r}")
    check_seed(seed)
    check_output_dir(out, "--out")
    grid = load_ros_map(world)
    wall_grid = load_ros_map(walls) if walls is not None else None
    places_path = places if places is not None else world.parent / "places.yaml"
    if not places_path.is_file():
        raise ConfigError(f"{places_path}: places file not found (give --places)")
    pl = _read_places(places_path)
    start_name = start or next(iter(pl))
    if start_name not in pl:
        raise ConfigError(f"--start: unknown place {start_name!r}; known: {', '.join(pl)}")
    goal_names = [t.strip() for t in tasks.split(",") if t.strip()] if tasks else [n for n in pl if n != start_name]
    for t in goal_names:
        if t not in pl:
            raise ConfigError(f"--tasks: unknown place {t!r}; known: {', '.join(pl)}")
    if not goal_names:
        raise ConfigError("--tasks: no goal places")
    sk = synthesize_sketch(grid, quality, seed, walls=wall_grid)
    with output_dir(out, "--out") as tmp:
        scenario_tmp = write_sketch_scenario(
            tmp,
            sk,
            world_yaml=world.resolve(),
            places=pl,
            start=start_name,
            tasks=goal_names,
            trials=trials,
            name=f"{world.parent.name or world.stem} sketch ({quality}, seed {seed})",
        )
        scenario = out / scenario_tmp.relative_to(tmp)
        console.print(
            f"sketch: [green]{out / 'sketch.yaml'}[/green] ({quality}, seed {seed}, rotated "
            f"{np.degrees(sk.warp.rotation):.1f} deg), exact map: {out / 'warp.json'}",
            highlight=False,
        )
        if png:
            from toponav.viz.maps import render_grid_png

            doc = yaml.safe_load(scenario_tmp.read_text())
            render_grid_png(
                sk.grid,
                tmp / "sketch.png",
                places={n: np.asarray(v["prior"]) for n, v in doc["places"].items()},
                title=f"sketch ({quality}, seed {seed})",
            )
            console.print(f"picture: {out / 'sketch.png'}", markup=False)
    console.print(f"run it with: toponav run {scenario}", markup=False)
