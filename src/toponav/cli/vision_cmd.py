"""``toponav vision ...``: record camera drives, measure place recognition.

::

    toponav vision record SCENARIO [--every 0.5] -o DIR [--seed 0] [--offset 0.25]
                                   [--lighting NAME] [--query-lighting NAME | --no-lighting-change]
                                   [--legs N]
    toponav vision retrieval DIR [--json OUT] [--descriptors bow,fourier,vlad,c2f]
                                 [--features sift|orb] [--seed 0] [--bow-words 1000] [--vlad-words 64]

``record`` follows the scenario's route (start, then every task in order)
with the true pose along an A* path on the world map, and saves a frame every
``--every`` metres of travel with its true pose. It records two drives of
the route: ``reference`` and ``query`` (another seed: a smooth lateral offset
of up to ``--offset`` metres from the reference path, a different heading
wobble and frame spacing phase), and a third, ``query-<lighting>``: the
query drive under ``--query-lighting`` (``daylight`` unless
``--no-lighting-change``). ``retrieval``
queries every query drive against the reference for each global descriptor
and reports the top-1 accuracy (retrieved frame within 1 m) and the query time.

Layout of DIR: ``dataset.json`` (the drives), and per drive
``<drive>/poses.csv`` (``index,t,x,y,theta,file``), ``<drive>/drive.json``
and ``<drive>/frames/NNNNNN.png``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, replace
from pathlib import Path
from typing import Annotated, Literal

import cv2
import numpy as np
import typer
from rich.table import Table

from toponav.cli.consoles import make_console
from toponav.cli.outputs import check_output_dir, check_output_file, check_seed, output_dir
from toponav.core.errors import ConfigError, MapFormatError, ToponavError
from toponav.core.fileio import atomic_path, atomic_write_text

vision_app = typer.Typer(help="The camera: record drives, measure place recognition.", no_args_is_help=True)
console = make_console()
Lighting = Literal["nominal", "daylight", "dim"]  # sim.camera.LIGHTINGS (not imported here: slow)

DRIVE_SPEED = 0.5  # [m/s], sets the frames' time stamps
_STEP = 0.05  # [m], path resampling


# -- the drive ------------------------------------------------------------------------------
def route_path(scenario, world) -> np.ndarray:
    """``(M, 2)`` world-frame path [m] through the scenario's start and its tasks, A* on the world grid."""
    from toponav.planning.grid_search import GridPlanner

    planner = GridPlanner(scenario.world, scenario.robot.radius)
    pts = [scenario.start_world[:2]] + [scenario.places[t].world for t in scenario.tasks]
    legs = []
    for a, b in zip(pts[:-1], pts[1:]):
        leg = planner.plan(a, b)
        legs.append(leg if not legs else leg[1:])
    return np.concatenate(legs)


def _resample(path: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    keep = np.r_[True, seg > 1e-9]
    s, path = s[keep], path[keep]
    grid = np.arange(0.0, s[-1], step)
    return np.stack([np.interp(grid, s, path[:, 0]), np.interp(grid, s, path[:, 1])], axis=1), grid


def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    if window < 2 or len(x) < 3:
        return x
    w = min(window, len(x))
    k = np.ones(w) / w
    pad = np.concatenate([np.repeat(x[:1], w, axis=0), x, np.repeat(x[-1:], w, axis=0)])
    out = np.stack([np.convolve(pad[:, i], k, mode="same") for i in range(x.shape[1])], axis=1)
    return out[w:-w]


def _wobble(s: np.ndarray, rng: np.random.Generator, amplitude: float, wavelengths=(3.0, 11.0)) -> np.ndarray:
    """A smooth random function of arc length ``s``, within +-``amplitude``."""
    out = np.zeros_like(s)
    for _ in range(3):
        lam = rng.uniform(*wavelengths)
        out += np.sin(2 * np.pi * s / lam + rng.uniform(0, 2 * np.pi))
    return amplitude * out / 3.0


def drive_poses(
    path: np.ndarray,
    world,
    every: float,
    rng: np.random.Generator | None,
    *,
    offset: float = 0.0,
    heading_wobble: float = 0.0,
    min_clearance: float = 0.3,
) -> np.ndarray:
    """Poses ``(K, 3)`` every ``every`` metres along ``path``, facing along it.

    With an ``rng``, the drive departs from the path by a smooth lateral
    offset of up to ``offset`` [m] (kept only where the offset point has
    ``min_clearance``), its heading wobbles by up to ``heading_wobble``
    [rad], and the first frame falls at a random distance in ``[0, every)``.
    """
    if not every > 0:
        raise ConfigError(f"--every must be positive, got {every!r}")
    pts, s = _resample(np.asarray(path, dtype=np.float64), _STEP)
    if len(pts) < 2:
        raise ConfigError("the route is too short to drive")
    pts = _smooth(pts, int(round(0.8 / _STEP)))
    tang = np.gradient(pts, axis=0)
    heading = np.unwrap(np.arctan2(tang[:, 1], tang[:, 0]))
    heading = _smooth(heading[:, None], int(round(0.6 / _STEP)))[:, 0]
    if rng is not None and offset > 0:
        lat = _wobble(s, rng, offset)
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        moved = pts + lat[:, None] * normal
        ok = world.clearance(moved) >= min_clearance
        pts = np.where(ok[:, None], moved, pts)
        pts = _smooth(pts, int(round(0.4 / _STEP)))
    if rng is not None and heading_wobble > 0:
        heading = heading + _wobble(s, rng, heading_wobble, (2.0, 7.0))
    start = float(rng.uniform(0.0, every)) if rng is not None else 0.0
    at = np.arange(start, s[-1], every)
    idx = np.clip(np.searchsorted(s, at), 0, len(s) - 1)
    th = (heading[idx] + np.pi) % (2 * np.pi) - np.pi
    return np.column_stack([pts[idx], th])


def _write_png(path: Path, rgb: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
    if not ok:
        raise MapFormatError(f"{path}: could not encode the frame")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())


def record_drive(dest: Path, poses: np.ndarray, camera_spec, world, seed: int, meta: dict) -> None:
    """Render a frame at each pose and write the drive folder ``dest``."""
    from toponav.core.rng import make_rng
    from toponav.sim.camera import CameraSim

    cam = CameraSim(camera_spec, world, make_rng(seed))
    frames = dest / "frames"
    rows = []
    t = 0.0
    for i, p in enumerate(poses):
        if i:
            t += float(np.hypot(*(p[:2] - poses[i - 1][:2]))) / DRIVE_SPEED
        name = f"frames/{i:06d}.png"
        _write_png(dest / name, cam.render(p))
        rows.append((i, round(t, 4), float(p[0]), float(p[1]), float(p[2]), name))
    frames.mkdir(parents=True, exist_ok=True)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(("index", "t", "x", "y", "theta", "file"))
    for r in rows:
        w.writerow((r[0], f"{r[1]:.4f}", f"{r[2]:.6f}", f"{r[3]:.6f}", f"{r[4]:.6f}", r[5]))
    atomic_write_text(dest / "poses.csv", out.getvalue())
    atomic_write_text(dest / "drive.json", json.dumps(meta, indent=2) + "\n")


def read_drive(folder: Path) -> tuple[np.ndarray, list[Path]]:
    """Poses ``(K, 3)`` and frame paths of a recorded drive folder."""
    f = folder / "poses.csv"
    if not f.is_file():
        raise MapFormatError(f"{folder}: not a recorded drive (no poses.csv)")
    poses, files = [], []
    with f.open(newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                poses.append((float(row["x"]), float(row["y"]), float(row["theta"])))
                files.append(folder / row["file"])
            except (KeyError, TypeError, ValueError) as err:
                raise MapFormatError(f"{f}: bad row {row!r} ({err})") from None
    if not poses:
        raise MapFormatError(f"{f}: no frames")
    return np.array(poses, dtype=np.float64), files


def read_frame(path: Path) -> np.ndarray:
    from toponav.maps.image_limits import cv2_imread

    img = cv2_imread(path, cv2.IMREAD_COLOR, MapFormatError)
    if img is None:
        raise MapFormatError(f"{path}: cannot read the frame")
    return np.ascontiguousarray(img[:, :, ::-1])


def _lighting(name: str):
    from toponav.sim.camera import LIGHTINGS

    if name not in LIGHTINGS:
        raise ConfigError(f"unknown lighting {name!r}; known: {', '.join(LIGHTINGS)}")
    return LIGHTINGS[name]


def _spec_dict(spec) -> dict:
    d = asdict(spec)
    return json.loads(json.dumps(d))


# -- commands -------------------------------------------------------------------------------
@vision_app.command("record")
def record_cmd(
    scenario: Annotated[
        Path, typer.Argument(metavar="SCENARIO", help="Scenario YAML whose route (start, tasks) is driven.")
    ],
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder to write the drives into.")],
    every: Annotated[float, typer.Option(help="Distance travelled between frames, in metres.")] = 0.5,
    seed: Annotated[int, typer.Option(help="Seed of the reference drive; the query drive uses seed + 1.")] = 0,
    offset: Annotated[float, typer.Option(help="Largest lateral offset of the query drive, in metres.")] = 0.25,
    wobble_deg: Annotated[float, typer.Option(help="Largest heading wobble of the query drive, in degrees.")] = 8.0,
    lighting: Annotated[Lighting, typer.Option(help="Lighting of both drives.")] = "nominal",
    query_lighting: Annotated[
        Lighting, typer.Option(help="Lighting of the third drive (the query drive again).")
    ] = "daylight",
    lighting_change: Annotated[
        bool, typer.Option(help="Record the third drive: the query drive under --query-lighting.")
    ] = True,
    legs: Annotated[int | None, typer.Option(help="Drive only the first N legs of the route.")] = None,
) -> None:
    """Record a reference and a query drive of a scenario's route: frames with true poses."""
    from toponav.core.rng import spawn_rngs
    from toponav.core.types import CameraSpec
    from toponav.eval.scenario import load_scenario
    from toponav.sim.world import World

    check_seed(seed)
    check_output_dir(out, "--out")
    sc = load_scenario(scenario)
    if legs is not None:
        if legs < 1:
            raise ConfigError(f"--legs: expected >= 1, got {legs}")
        sc = replace(sc, tasks=sc.tasks[:legs])
    if offset < 0 or wobble_deg < 0:
        raise ConfigError("--offset and --wobble-deg must be >= 0")
    world = World(sc.world)
    base_spec = sc.robot.camera or CameraSpec()
    spec = replace(base_spec, lighting=_lighting(lighting)) if lighting != "nominal" else base_spec
    path = route_path(sc, world)
    rngs = spawn_rngs(seed, 2)
    ref_poses = drive_poses(path, world, every, None)
    q_poses = drive_poses(path, world, every, rngs[1], offset=offset, heading_wobble=math.radians(wobble_deg))
    drives = [("reference", ref_poses, spec, seed, lighting), ("query", q_poses, spec, seed + 1, lighting)]
    if lighting_change:
        drives.append((f"query-{query_lighting}", q_poses, replace(spec, lighting=_lighting(query_lighting)),
                       seed + 2, query_lighting))  # fmt: skip
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    dataset = {"scenario": sc.name, "route_length_m": round(length, 2), "every": every,
               "reference": "reference", "queries": [d[0] for d in drives[1:]]}  # fmt: skip
    with output_dir(out, "--out") as tmp:  # an interrupted recording leaves the old folder as it was
        for name, poses, sp, sd, lt in drives:
            meta = {"scenario": sc.name, "drive": name, "seed": sd, "every": every, "lighting": lt,
                    "camera": _spec_dict(sp), "frames": len(poses)}  # fmt: skip
            record_drive(tmp / name, poses, sp, world, sd, meta)
            console.print(f"{name}: {len(poses)} frames -> {out / name}", markup=False)
        atomic_write_text(tmp / "dataset.json", json.dumps(dataset, indent=2) + "\n")


@vision_app.command("retrieval")
def retrieval_cmd(
    folder: Annotated[Path, typer.Argument(metavar="FOLDER", help="Folder written by `toponav vision record`.")],
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the results as JSON here.")] = None,
    descriptors: Annotated[
        str, typer.Option(help="Comma-separated: bow, fourier, vlad, c2f (VLAD shortlist re-ranked by RANSAC).")
    ] = "bow,fourier,vlad,c2f",
    features: Annotated[Literal["sift", "orb"], typer.Option(help="Local features for BoW and VLAD.")] = "sift",
    seed: Annotated[int, typer.Option(help="Seed of the vocabularies.")] = 0,
    radius: Annotated[float, typer.Option(help="A retrieval is correct within this distance, in metres.")] = 1.0,
    bow_words: Annotated[int, typer.Option(help="Bag-of-words vocabulary size.")] = 1000,
    vlad_words: Annotated[int, typer.Option(help="VLAD vocabulary size.")] = 64,
) -> None:
    """Top-1 place-recognition accuracy of each descriptor, query drives against the reference drive."""
    from toponav.core.rng import make_rng
    from toponav.core.types import CameraSpec, LightingSpec
    from toponav.vision.camera_model import camera_model
    from toponav.vision.evaluation import QuerySet, RetrievalConfig, evaluate_retrieval
    from toponav.vision.features import FeatureConfig, FeatureExtractor

    check_seed(seed)
    check_output_file(json_out, "--json")
    from toponav.vision.evaluation import DESCRIPTORS

    unknown = [d.strip() for d in descriptors.split(",") if d.strip() and d.strip() not in DESCRIPTORS]
    if unknown or not descriptors.strip(","):
        bad = ", ".join(unknown) or "empty list"
        raise ConfigError(f"--descriptors: unknown {bad}; known: {', '.join(DESCRIPTORS)}")
    ds_file = folder / "dataset.json"
    if not ds_file.is_file():
        raise MapFormatError(f"{folder}: not a recorded dataset (no dataset.json)")
    try:
        ds = json.loads(ds_file.read_text())
        ref_name, queries = ds["reference"], list(ds["queries"])
    except (ValueError, KeyError, TypeError) as err:
        raise MapFormatError(f"{ds_file}: bad dataset file ({err})") from None
    if not queries:
        raise MapFormatError(f"{ds_file}: no query drives")
    names = [d.strip() for d in descriptors.split(",") if d.strip()]
    cfg = RetrievalConfig(
        features=FeatureConfig(kind=features), radius=radius, bow_words=bow_words, vlad_words=vlad_words
    )
    ref_poses, ref_files = read_drive(folder / ref_name)
    ref_images = [read_frame(p) for p in ref_files]
    try:
        cam_d = json.loads((folder / ref_name / "drive.json").read_text())["camera"]
        cam_d["lighting"] = LightingSpec(**{k: tuple(v) if isinstance(v, list) else v
                                            for k, v in cam_d["lighting"].items()})  # fmt: skip
        cam_d = {k: tuple(v) if isinstance(v, list) else v for k, v in cam_d.items()}
        camera = camera_model(CameraSpec(**cam_d))
    except (OSError, ValueError, KeyError, TypeError):
        camera = None
    if camera is not None and camera.shape != ref_images[0].shape[:2]:
        camera = None
    fx = FeatureExtractor(cfg.features, camera)
    need_local = any(n in ("bow", "vlad", "c2f") for n in names)
    ref_f = [fx(im) for im in ref_images] if need_local else None
    sets = []
    for q in queries:
        q_poses, q_files = read_drive(folder / q)
        q_images = [read_frame(p) for p in q_files]
        sets.append(QuerySet(q, q_images, q_poses, [fx(im) for im in q_images] if need_local else None))
    res = evaluate_retrieval(
        ref_images, ref_poses, sets, make_rng(seed), camera=camera, config=cfg, descriptors=names,
        ref_features=ref_f,
    )  # fmt: skip
    rows = [r.as_dict() for r in res]
    table = Table(title=f"place recognition · {ds.get('scenario', folder.name)} · top-1 within {radius:g} m")
    for col in ("query", "descriptor", "top-1", "query ms", "encode ms"):
        table.add_column(col, justify="left" if col in ("query", "descriptor") else "right")
    for r in rows:
        table.add_row(r["query"], r["descriptor"], f"{100 * r['top1_accuracy']:.1f} %", f"{r['query_ms']:.3f}",
                      f"{r['encode_ms']:.2f}")  # fmt: skip
    console.print(table)
    if json_out is not None:
        doc = {"dataset": str(folder), "scenario": ds.get("scenario"), "features": features, "radius_m": radius,
               "n_reference": len(ref_images), "results": rows}  # fmt: skip
        atomic_write_text(json_out, json.dumps(doc, indent=2) + "\n")
        console.print(f"results -> {json_out}", markup=False)


__all__ = ["ToponavError", "drive_poses", "read_drive", "record_drive", "route_path", "vision_app"]
