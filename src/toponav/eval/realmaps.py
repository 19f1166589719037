"""``toponav bench realmaps``: every method on every real map of the shared data folder.

The suite takes each real map of ``../shared/data`` (:data:`MAPS`: SLAM maps
of real and simulated buildings, the maps the log commands build from the
corrected Radish logs, floor-plan images of known scale and HouseExpo
outlines), draws tours of goals over the whole area a robot reaches on it
(:func:`sample_tour`) and runs every method with its natural prior:

``metric``
    The map itself as the prior and as the world (the map is exact).
``topometric``
    The map cleaned to its walls (:func:`toponav.sim.sketch_synth.wall_mask`;
    a floor plan is its own plan) as the plan, the topometric map built from
    it as the floor-plan bench does, and a world derived from the plan by
    :func:`toponav.sim.perturb.perturb_plan`: walls moved, a side door closed,
    the map's own furniture and clutter (generated furniture and cubicles on a
    plan that has none), a 0.5-2 % scale error and people walking.
``sketch``
    A good, a fair and a poor synthetic sketch of the map
    (:func:`toponav.sim.sketch_synth.synthesize_sketch`), the map as the world.

A trial is one tour: the robot starts at the tour's first point (pose known)
and drives to the others in order, chained tasks in one run, each with a time
limit of ``60 s + 4 s`` per metre of its shortest path. Trial ``t`` of a map
uses the same tour and the same seed for every method. Records are pure
functions of the map, the configuration and the seeds.

:func:`run_realmaps` runs it and returns the document (JSON-ready);
:func:`summarize` and :func:`overall` are the pure summaries;
:func:`results_markdown` renders the tables.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import time
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage as ndi

from toponav.core.errors import ConfigError, ToponavError
from toponav.core.fileio import atomic_write_text
from toponav.core.rng import make_rng
from toponav.eval.runner import TrialResult, default_workers, run_scenario, warm_up
from toponav.eval.scenario import (
    LimitsModel,
    PeopleModel,
    PlaceModel,
    PriorModel,
    RobotModel,
    Scenario,
    ScenarioModel,
    StartModel,
    WorldModel,
    scenario_from_model,
)
from toponav.io.ros_map import load_ros_map, save_ros_map
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid

FORMAT = "toponav.bench.realmaps"
METHODS = ("metric", "topometric", "sketch")
QUALITIES = ("good", "fair", "poor")

#: The robot of the benches: a 0.25 m disc, 0.5 m/s, a 270-degree 360-beam 10 m lidar.
ROBOT: dict[str, Any] = {"radius": 0.25, "max_speed": 0.5, "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0}}

DRIVEN_RADIUS = 2.0
"""On a map built from a log, goals lie within this [m] of where the robot drove."""
GOAL_MARGIN = 0.05
"""Goals lie at least robot radius + this [m] from anything solid."""
SEPARATION_M = 3.0
"""Goals of a tour lie at least this far apart [m] ..."""
SEPARATION_FRACTION = 0.2
"""... or this fraction of the diagonal of the reachable area's bounding box, where that is less."""
TIME_BASE_S = 60.0
TIME_PER_M_S = 4.0
"""A task's time limit: ``TIME_BASE_S + TIME_PER_M_S *`` its shortest path [m]."""
SUCCESS_RADIUS = 1.0
"""Goal radius [m] (as the other benches), at most 0.4 x the tour's separation on small maps."""
PEOPLE_AREA_M2 = 150.0
"""``topometric`` worlds get one person per this much free space [m^2] (1 to 8)."""
SCALE_ERROR = (0.005, 0.02)
"""``topometric`` worlds are ``1 +- s`` times the plan, ``s`` uniform in this range."""
CACHE_VERSION = 2

QUICK_MAPS = ("hbrs-c069", "aws-small-house", "houseexpo-0000")
QUICK_TRIALS = 2
QUICK_GOALS = 2


# -- the map catalogue ------------------------------------------------------------------------
@dataclass(frozen=True)
class RealMap:
    """A real map of the data folder and how to build its grid.

    Parameters
    ----------
    name
        Its name in the suite.
    description
        One line: what building it is.
    sources
        The files it is built from, relative to the data folder.
    kind
        ``"slam"``: a map as a robot saw the building (the plan is its walls);
        ``"plan"``: a floor plan (its own plan: walls only).
    build
        ``data folder -> OccupancyGrid``.
    robot_radius
        Robot radius [m] on this map.
    driven
        For a map built from a log: ``data folder -> (K, 2)`` positions [m] the
        robot drove through. Goals are drawn within :data:`DRIVEN_RADIUS` of
        them: such a map also holds free space seen through windows and open
        doors (ray fans outside the building) where no robot drove, where the
        map is a few beams, not a building.
    """

    name: str
    description: str
    sources: tuple[str, ...]
    kind: str
    build: Callable[[Path], OccupancyGrid]
    robot_radius: float = 0.25
    driven: Callable[[Path], np.ndarray] | None = None

    def available(self, data: Path) -> bool:
        return all((data / s).is_file() for s in self.sources)


def _ros_map(rel: str) -> Callable[[Path], OccupancyGrid]:
    def build(data: Path) -> OccupancyGrid:
        return load_ros_map(data / rel)

    return build


WILLOW_PGM = "willow-garage/willow-full-0.05.pgm"


def _willow(data: Path) -> OccupancyGrid:
    """The Willow Garage map: no YAML; 0.05 m/cell, origin (0, 0, 0), map_server's default thresholds."""
    from toponav.io.ros_map import pixels_to_occupancy, read_image

    channels, alpha = read_image(data / WILLOW_PGM)
    d = np.ascontiguousarray(np.flipud(pixels_to_occupancy(channels, alpha, occupied_thresh=0.65, free_thresh=0.196)))
    return OccupancyGrid(d, GridGeometry(0.05, (0.0, 0.0, 0.0), d.shape))


def _wean(data: Path) -> OccupancyGrid:
    from toponav.io.cmu import read_wean_map

    return read_wean_map(data / "cmu-wean-hall" / "map" / "wean.dat.gz")


def _log_map(rel: str) -> Callable[[Path], OccupancyGrid]:
    def build(data: Path) -> OccupancyGrid:
        from toponav.io.logs import read_log
        from toponav.maps.log_mapping import LogMappingConfig, map_from_log

        # As `toponav log map LOG` does: the log's corrected poses, the default mapping parameters.
        return map_from_log(read_log(data / rel, poses="auto"), LogMappingConfig())

    return build


def _radish_map(name: str, building: str) -> RealMap:
    """A map built from a corrected Radish log, as `toponav log map` builds it, with where the robot drove."""
    rel = f"{_CARMEN}/{name}-corrected.log.gz"
    return RealMap(
        name, f"{building}, map built from the corrected Radish log", (rel,), "slam", _log_map(rel),
        driven=_log_positions(rel),
    )  # fmt: skip


def _log_positions(rel: str) -> Callable[[Path], np.ndarray]:
    def positions(data: Path) -> np.ndarray:
        from toponav.io.logs import read_log

        ref = np.asarray(read_log(data / rel, poses="auto").reference, dtype=np.float64)
        return ref[np.all(np.isfinite(ref), axis=1), :2]

    return positions


def houseexpo_grid(doc: Mapping[str, Any], resolution: float = 0.05, margin: float = 0.5) -> OccupancyGrid:
    """Rasterise a HouseExpo house: the outline polygon ``verts`` [m] as walls, free inside, unknown outside.

    A cell is inside when its centre is; the wall is the ring of outside cells that touch the inside
    (8-neighbours), one cell thick, so that doors (openings of the outline) keep their width and
    interior walls (slits of the outline, 0.1 m and more in HouseExpo) stay closed.

    Raises
    ------
    ConfigError
        ``verts`` missing or not a polygon of at least 3 finite points.
    """
    from skimage.draw import polygon2mask

    try:
        v = np.asarray(doc["verts"], dtype=np.float64)
    except (KeyError, TypeError, ValueError):
        raise ConfigError("HouseExpo JSON: expected 'verts', a list of [x, y] points [m]") from None
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
        raise ConfigError(f"HouseExpo JSON: 'verts' must be >= 3 finite [x, y] points, got shape {v.shape}")
    if not (resolution > 0 and margin >= 0):
        raise ConfigError(f"resolution must be > 0 and margin >= 0, got {resolution!r}, {margin!r}")
    lo = v.min(axis=0) - margin - resolution
    hi = v.max(axis=0) + margin + resolution
    shape = (int(math.ceil((hi[1] - lo[1]) / resolution)), int(math.ceil((hi[0] - lo[0]) / resolution)))
    geom = GridGeometry(resolution, (float(lo[0]), float(lo[1]), 0.0), shape)
    # Polygon in cell-centre coordinates: cell (r, c) has its centre at (r, c).
    rc = np.stack([(v[:, 1] - lo[1]) / resolution - 0.5, (v[:, 0] - lo[0]) / resolution - 0.5], axis=1)
    inside = polygon2mask(shape, rc)
    walls = ndi.binary_dilation(inside, structure=np.ones((3, 3), dtype=bool)) & ~inside
    data = np.full(shape, UNKNOWN, dtype=np.int8)
    data[inside] = FREE
    data[walls] = OCCUPIED
    return OccupancyGrid(data, geom, meta={"source": "houseexpo", "id": str(doc.get("id", ""))})


def _houseexpo(rel: str) -> Callable[[Path], OccupancyGrid]:
    def build(data: Path) -> OccupancyGrid:
        path = data / rel
        try:
            doc = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise ConfigError(f"{path}: cannot read HouseExpo JSON ({err})") from None
        return houseexpo_grid(doc)

    return build


def _stage_plan(rel: str, resolution: float) -> Callable[[Path], OccupancyGrid]:
    def build(data: Path) -> OccupancyGrid:
        from toponav.maps.floorplan import import_floorplan

        return import_floorplan(data / rel, resolution).grid

    return build


def _hospital_resolution() -> float:
    from toponav.eval.floorplan_bench import HOSPITAL_SECTION_RESOLUTION

    return HOSPITAL_SECTION_RESOLUTION


_CARMEN = "radish-carmen-corrected"

MAPS: dict[str, RealMap] = {
    m.name: m
    for m in (
        RealMap("willow-garage", "Willow Garage office, real SLAM map (58 x 47 m)", (WILLOW_PGM,), "slam", _willow),
        RealMap(
            "hbrs-c069", "Hochschule Bonn-Rhein-Sieg @Home lab C069, real SLAM map",
            ("hbrs-brsu-c069/map.yaml", "hbrs-brsu-c069/map.pgm"), "slam", _ros_map("hbrs-brsu-c069/map.yaml"),
            robot_radius=0.2,
        ),
        RealMap(
            "aws-small-house", "AWS RoboMaker small house (Gazebo world), SLAM map",
            ("aws-robomaker-small-house/turtlebot3_waffle_pi/map.yaml",), "slam",
            _ros_map("aws-robomaker-small-house/turtlebot3_waffle_pi/map.yaml"),
        ),
        RealMap(
            "aws-small-warehouse", "AWS RoboMaker small warehouse 005 (Gazebo world), SLAM map",
            ("aws-robomaker-small-warehouse/005/map.yaml",), "slam",
            _ros_map("aws-robomaker-small-warehouse/005/map.yaml"),
        ),
        RealMap(
            "nav2-depot", "Nav2 depot (Gazebo world), map", ("nav2-bringup-maps/depot.yaml",), "slam",
            _ros_map("nav2-bringup-maps/depot.yaml"),
        ),
        RealMap(
            "nav2-warehouse", "Nav2 warehouse (Gazebo world), map at 0.03 m", ("nav2-bringup-maps/warehouse.yaml",),
            "slam", _ros_map("nav2-bringup-maps/warehouse.yaml"),
        ),
        RealMap(
            "nav2-tb3-sandbox", "Nav2 TurtleBot3 sandbox (Gazebo world), map", ("nav2-bringup-maps/tb3_sandbox.yaml",),
            "slam", _ros_map("nav2-bringup-maps/tb3_sandbox.yaml"),
        ),
        RealMap(
            "cmu-wean", "CMU Wean Hall, real map of the 16-831 particle-filter data (0.1 m)",
            ("cmu-wean-hall/map/wean.dat.gz",), "slam", _wean,
        ),
        _radish_map("intel", "Intel Research Lab Seattle"),
        _radish_map("freiburg-079", "University of Freiburg building 079"),
        _radish_map("aces", "UT Austin ACES building"),
        _radish_map("csail", "MIT CSAIL building"),
        RealMap(
            "houseexpo-0000", "HouseExpo house 0004d52d (4 rooms, 10 x 8 m; a SUNCG virtual house), outline",
            ("houseexpo-samples/house_expo_room_0000.json",), "plan",
            _houseexpo("houseexpo-samples/house_expo_room_0000.json"),
        ),
        RealMap(
            "houseexpo-1451", "HouseExpo house 0a1b29db (7 rooms, 11 x 11 m; a SUNCG virtual house), outline",
            ("houseexpo-samples/house_expo_room_1451.json",), "plan",
            _houseexpo("houseexpo-samples/house_expo_room_1451.json"),
        ),
        RealMap(
            "stage-hospital-section", "hospital floor 4 section, real CAD plan (Stage), 49 x 20 m",
            ("stage-floorplans/hospital_section.png",), "plan",
            lambda data: _stage_plan("stage-floorplans/hospital_section.png", _hospital_resolution())(data),
        ),
        RealMap(
            "stage-uoa-robotics-lab", "University of Auckland robotics lab outline (Stage), 6.27 m wide",
            ("stage-floorplans/uoa_robotics_lab.png",), "plan",
            _stage_plan("stage-floorplans/uoa_robotics_lab.png", 6.27 / 566),
        ),
        RealMap(
            "stage-autolab", "SFU Autonomy Lab schematic plan (Stage), 20 m wide",
            ("stage-floorplans/autolab.png",), "plan", _stage_plan("stage-floorplans/autolab.png", 20.0 / 809),
        ),
    )
}  # fmt: skip

#: Data of the folder the suite leaves out, and why.
LEFT_OUT: dict[str, str] = {
    "stage-floorplans/SRI-AIC-kwing.png": "no known scale (no Stage world file gives its size)",
    "stage-floorplans/frieburg.png": "no known scale (no Stage world file gives its size)",
    "stage-floorplans/hospital.png": "the whole 142 x 54 m floor; its section (stage-hospital-section) is in the suite",
    "willow-garage/willow-full.pgm": "the 0.10 m copy of willow-full-0.05.pgm",
}


def default_data_dir() -> Path:
    """``../shared/data`` beside the repository checkout (as the floor-plan bench)."""
    from toponav.eval.floorplan_bench import default_data_dir as d

    return d()


# -- map preparation ---------------------------------------------------------------------------
def trinary(grid: OccupancyGrid, margin_cells: int = 10) -> OccupancyGrid:
    """``grid`` as free / occupied / unknown only (values in between unknown), cropped to its known cells
    with ``margin_cells`` of unknown around them (added where the known cells reach the grid's edge)."""
    data = np.full(grid.shape, UNKNOWN, dtype=np.int8)
    data[grid.free] = FREE
    data[grid.occupied] = OCCUPIED
    g = OccupancyGrid(data, grid.geometry, meta=dict(grid.meta)).cropped(margin_cells)
    known = np.argwhere(g.data != UNKNOWN)
    if known.size == 0:
        return g
    lo = np.maximum(margin_cells - known.min(axis=0), 0)
    hi = np.maximum(margin_cells - (np.array(g.shape) - 1 - known.max(axis=0)), 0)
    if not (lo.any() or hi.any()):
        return g
    padded = np.pad(g.data, ((lo[0], hi[0]), (lo[1], hi[1])), constant_values=UNKNOWN)
    ox, oy, yaw = g.geometry.origin
    dx, dy = -lo[1] * g.resolution, -lo[0] * g.resolution  # along the grid's columns and rows
    c, s = math.cos(yaw), math.sin(yaw)
    geo = GridGeometry(g.resolution, (ox + c * dx - s * dy, oy + s * dx + c * dy, yaw), padded.shape)
    return OccupancyGrid(padded, geo, meta=dict(g.meta))


def walls_plan(grid: OccupancyGrid) -> tuple[OccupancyGrid, np.ndarray]:
    """A SLAM map cleaned to its walls, as an architect's plan of it, and the clutter the plan leaves out.

    The walls are :func:`~toponav.sim.sketch_synth.wall_mask`'s; every other known cell is free
    (furniture and clutter become floor), and so are small unknown specks (never-seen cells inside
    rooms). Returns the plan and ``(rows, cols)`` bool: the map's occupied cells the plan has as floor.
    """
    from toponav.sim.sketch_synth import FURNITURE_MAX_AREA, wall_mask

    walls = wall_mask(grid)
    unknown = grid.unknown & ~walls
    lab, n = ndi.label(unknown)
    specks = np.zeros(grid.shape, dtype=bool)
    if n:
        small = np.bincount(lab.ravel(), minlength=n + 1) * grid.resolution**2 < FURNITURE_MAX_AREA
        small[0] = False
        border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
        small[border] = False
        specks = small[lab]
    data = np.full(grid.shape, UNKNOWN, dtype=np.int8)
    data[(~grid.unknown | specks) & ~walls] = FREE
    data[walls] = OCCUPIED
    plan = OccupancyGrid(data, grid.geometry, meta={"kind": "walls-plan"})
    return plan, grid.occupied & plan.free


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of ``mask`` (all False when it has none)."""
    lab, n = ndi.label(mask, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return mask.copy()
    sizes = np.bincount(lab.ravel(), minlength=n + 1)
    sizes[0] = 0
    return lab == int(np.argmax(sizes))


def reachable_free(grid: OccupancyGrid, clearance: float) -> np.ndarray:
    """The largest 8-connected part of the free cells at least ``clearance`` [m] from anything solid.

    Solid: every cell that is not free, and the outside of the grid (as the simulator has it).
    """
    free = np.pad(grid.free, 1, constant_values=False)
    # Distance from a cell centre to the nearest solid cell's edge (half a cell less than centre to centre).
    d = ndi.distance_transform_edt(free)[1:-1, 1:-1] * grid.resolution - 0.5 * grid.resolution
    return largest_component(grid.free & (d >= clearance))


def default_separation(reachable: np.ndarray, geometry: GridGeometry) -> float:
    """``min(SEPARATION_M, SEPARATION_FRACTION x`` the diagonal of ``reachable``'s bounding box) [m]."""
    rc = np.argwhere(reachable)
    if len(rc) == 0:
        return 0.0
    span = (rc.max(axis=0) - rc.min(axis=0) + 1) * geometry.resolution
    return float(min(SEPARATION_M, SEPARATION_FRACTION * math.hypot(*span)))


def sample_tour(
    reachable: np.ndarray,
    geometry: GridGeometry,
    n_points: int,
    rng: np.random.Generator,
    min_separation: float,
    *,
    batch: int = 256,
    restarts: int = 20,
) -> tuple[np.ndarray, float]:
    """``n_points`` goals ``(n, 2)`` [m] drawn uniformly over the cells of ``reachable``, pairwise apart.

    Points are drawn one after the other, each uniformly among the cells at least ``min_separation``
    from the points before (from batches of ``batch`` uniform draws); a tour that runs out of room is
    drawn again, up to ``restarts`` times, and then the separation shrinks by a fifth. The result is a
    pure function of the mask, the geometry and the generator's state.

    Returns
    -------
    (points, separation)
        The cell centres [m], in drawing order, and the separation [m] they keep.

    Raises
    ------
    ConfigError
        ``reachable`` has fewer than ``n_points`` cells, or ``n_points < 1``.
    """
    if n_points < 1:
        raise ConfigError(f"a tour needs at least 1 point, got {n_points}")
    cells = np.argwhere(reachable)
    if len(cells) < n_points:
        raise ConfigError(f"the reachable area has {len(cells)} cells, fewer than the {n_points} points of a tour")
    xy_all = geometry.cell_to_world(cells)
    sep = float(max(min_separation, 0.0))
    while True:
        for _ in range(restarts):
            chosen: list[int] = []
            for _k in range(n_points):
                idx = rng.integers(0, len(cells), size=batch)
                if chosen:
                    d = np.linalg.norm(xy_all[idx, None, :] - xy_all[None, chosen, :], axis=-1).min(axis=1)
                    ok = np.flatnonzero(d >= sep)
                    if len(ok) == 0:
                        break
                    chosen.append(int(idx[ok[0]]))
                else:
                    chosen.append(int(idx[0]))
            if len(chosen) == n_points:
                return xy_all[chosen].copy(), sep
        sep *= 0.8
        if sep < geometry.resolution:
            sep = 0.0


def geodesic_path(reachable: np.ndarray, geometry: GridGeometry, a, b) -> np.ndarray:
    """The shortest 8-connected path ``(M, 2)`` [m] from ``a`` to ``b`` through ``reachable``'s cells.

    Raises
    ------
    ConfigError
        ``a`` or ``b`` outside ``reachable``, or no path between them.
    """
    from skimage.graph import MCP_Geometric

    ca, cb = geometry.world_to_cell(np.asarray([a, b], dtype=np.float64))
    for name, c in (("start", ca), ("goal", cb)):
        if not (geometry.contains(c) and reachable[c[0], c[1]]):
            raise ConfigError(f"geodesic_path: the {name} is not on a reachable cell")
    mcp = MCP_Geometric(np.where(reachable, 1.0, np.inf))
    costs, _ = mcp.find_costs([tuple(int(v) for v in ca)], [tuple(int(v) for v in cb)])
    if not np.isfinite(costs[cb[0], cb[1]]):
        raise ConfigError("geodesic_path: no path between the points")
    cells = np.array(mcp.traceback(tuple(int(v) for v in cb)), dtype=np.int64)
    return geometry.cell_to_world(cells)


def path_length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(np.asarray(path), axis=0).T).sum()) if len(path) > 1 else 0.0


def heading_along(path: np.ndarray, ahead: float = 1.0) -> float:
    """Direction [rad] from a path's first point to its point ``ahead`` [m] along it (or its end)."""
    d = np.hypot(*(path - path[0]).T)
    i = int(np.argmax(d >= ahead)) if (d >= ahead).any() else len(path) - 1
    v = path[i] - path[0]
    return float(math.atan2(v[1], v[0])) if np.any(v) else 0.0


def time_limits(leg_lengths: Iterable[float]) -> list[float]:
    """Each task's limit [s]: ``TIME_BASE_S + TIME_PER_M_S *`` its shortest path length [m]."""
    return [round(TIME_BASE_S + TIME_PER_M_S * float(L), 1) for L in leg_lengths]


@dataclass(frozen=True, eq=False)
class Tour:
    """One trial's tour: the start and the goals, in the map frame, with their shortest paths."""

    index: int
    seed: int
    points: np.ndarray  # (n + 1, 2), the start first
    legs_m: tuple[float, ...]
    start_theta: float
    separation: float

    @property
    def names(self) -> list[str]:
        return [f"p{i}" for i in range(len(self.points))]

    def places(self) -> dict[str, tuple[float, float]]:
        return {n: (round(float(p[0]), 4), round(float(p[1]), 4)) for n, p in zip(self.names, self.points)}

    def to_json(self) -> dict:
        return {
            "trial": self.index,
            "seed": self.seed,
            "points": [[round(float(v), 3) for v in p] for p in self.points],
            "legs_m": [round(v, 2) for v in self.legs_m],
            "length_m": round(sum(self.legs_m), 2),
            "separation_m": round(self.separation, 3),
            "start_theta": round(self.start_theta, 4),
        }


def make_tour(reachable: np.ndarray, geometry: GridGeometry, goals: int, index: int, seed: int, map_name: str,
              separation: float | None = None) -> Tour:  # fmt: skip
    """Trial ``index``'s tour on a map: ``goals`` goals after a start, from the seed ``(seed, map, index)``."""
    rng = make_rng([int(seed), zlib.crc32(map_name.encode()), int(index)])
    sep = default_separation(reachable, geometry) if separation is None else separation
    pts, sep = sample_tour(reachable, geometry, goals + 1, rng, sep)
    paths = [geodesic_path(reachable, geometry, a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)]
    return Tour(index, int(index), pts, tuple(path_length(p) for p in paths), heading_along(paths[0]), sep)


# -- configuration -----------------------------------------------------------------------------
@dataclass(frozen=True)
class RealMapsConfig:
    """What :func:`run_realmaps` runs.

    Parameters
    ----------
    maps
        Map names (:data:`MAPS`); None: every map whose data is present.
    methods
        Methods (:data:`METHODS`).
    qualities
        Sketch qualities for ``sketch``.
    trials
        Tours per map (trial ``t`` has tour ``t`` and seed ``t``).
    goals
        Goals per tour (tasks per trial), after the start.
    workers
        Worker processes (None: all cores).
    executor
        Where the trials run (:mod:`toponav.eval.executors`); None or local: this machine's
        worker processes. On a Ray cluster each trial is a task; its failure figures are
        written by the node that ran it (under ``out`` on that node's file system).
    seed
        Seed of the tours, worlds and sketches (the trials' seeds are their own).
    data_dir
        The shared data folder; None: :func:`default_data_dir`.
    figures
        Draw one trajectory PNG per failed task.
    people
        People in the ``topometric`` worlds.
    """

    maps: tuple[str, ...] | None = None
    methods: tuple[str, ...] = METHODS
    qualities: tuple[str, ...] = QUALITIES
    trials: int = 3
    goals: int = 6
    workers: int | None = None
    seed: int = 0
    data_dir: Path | None = None
    figures: bool = True
    people: bool = True
    executor: Any = None

    def __post_init__(self) -> None:
        if self.maps is not None:
            if not self.maps:
                raise ConfigError("--maps: no maps given")
            unknown = [m for m in self.maps if m not in MAPS]
            if unknown:
                raise ConfigError(f"--maps: unknown map {unknown[0]!r}; known: {', '.join(MAPS)}")
        if not self.methods:
            raise ConfigError("--methods: no methods given")
        for m in self.methods:
            if m not in METHODS:
                raise ConfigError(f"--methods: unknown method {m!r}; known: {', '.join(METHODS)}")
        for q in self.qualities:
            if q not in QUALITIES:
                raise ConfigError(f"--qualities: unknown sketch quality {q!r}; known: {', '.join(QUALITIES)}")
        if "sketch" in self.methods and not self.qualities:
            raise ConfigError("--qualities: no sketch qualities given")
        if self.trials < 1:
            raise ConfigError(f"--trials: expected >= 1, got {self.trials}")
        if self.goals < 1:
            raise ConfigError(f"--goals: expected >= 1, got {self.goals}")
        if self.workers is not None and self.workers < 1:
            raise ConfigError(f"--workers: expected >= 1, got {self.workers}")

    def data(self) -> Path:
        return Path(self.data_dir) if self.data_dir is not None else default_data_dir()

    def variants(self) -> list[tuple[str, str | None]]:
        """``(method, quality)`` of each run per tour."""
        out: list[tuple[str, str | None]] = []
        for m in self.methods:
            out.extend((m, q) for q in self.qualities) if m == "sketch" else out.append((m, None))
        return out


def resolve_maps(cfg: RealMapsConfig) -> tuple[list[RealMap], list[str]]:
    """The maps to run and notes on those left out.

    Raises
    ------
    ConfigError
        The data folder is missing, or a map asked for by name lacks its files.
    """
    data = cfg.data()
    if not data.is_dir():
        raise ConfigError(f"data folder {data} not found (give it with --data)")
    notes = [f"left out {k}: {v}" for k, v in LEFT_OUT.items() if (data / k).is_file()]
    chosen: list[RealMap] = []
    for name in cfg.maps or tuple(MAPS):
        m = MAPS[name]
        if m.available(data):
            chosen.append(m)
        elif cfg.maps is not None:
            missing = next(s for s in m.sources if not (data / s).is_file())
            raise ConfigError(f"map {name}: {data / missing} not found")
        else:
            notes.append(f"left out {name}: its files ({', '.join(m.sources)}) are not in {data}")
    if not chosen:
        raise ConfigError(f"no map of the suite has its files in {data}")
    return chosen, notes


# -- preparing a map ---------------------------------------------------------------------------
def _cache_key(m: RealMap, data: Path) -> dict:
    files = []
    for s in m.sources:
        st = (data / s).stat()
        files.append([s, st.st_size, st.st_mtime_ns])
    return {"version": CACHE_VERSION, "map": m.name, "kind": m.kind, "files": files}


def load_map(m: RealMap, data: Path, cache: Path) -> tuple[OccupancyGrid, Path, bool]:
    """The map's trinary grid, from ``cache/<name>/map.yaml`` when its key still matches, else built there.

    Returns the grid, its YAML and whether it came from the cache.
    """
    folder = cache / m.name
    key = _cache_key(m, data)
    key_path, yml = folder / "key.json", folder / "map.yaml"
    if key_path.is_file() and yml.is_file():
        try:
            if json.loads(key_path.read_text()) == key:
                return load_ros_map(yml), yml, True
        except (OSError, ValueError, ToponavError):
            pass
    grid = trinary(m.build(data))
    save_ros_map(grid, yml)
    atomic_write_text(key_path, json.dumps(key, indent=1) + "\n")
    return load_ros_map(yml), yml, False


@dataclass(eq=False)
class PreparedMap:
    """A map ready for scenarios: its grid on disk, the reachable area, the tours, the plan."""

    spec: RealMap
    folder: Path
    grid: OccupancyGrid
    map_yaml: Path
    reachable: np.ndarray
    tours: list[Tour]
    success_radius: float
    cached: bool
    plan: OccupancyGrid | None = None
    plan_yaml: Path | None = None
    clutter: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def info(self) -> dict:
        g = self.grid
        res = g.resolution
        rows, cols = g.shape
        return {
            "description": self.spec.description,
            "kind": self.spec.kind,
            "sources": list(self.spec.sources),
            "robot_radius_m": self.spec.robot_radius,
            "resolution_m": res,
            "size_m": [round(cols * res, 2), round(rows * res, 2)],
            "free_area_m2": round(float(g.free.sum()) * res * res, 1),
            "reachable_area_m2": round(float(self.reachable.sum()) * res * res, 1),
            "success_radius_m": self.success_radius,
            "from_cache": self.cached,
            "tours": [t.to_json() for t in self.tours],
        }


def _cached_positions(m: RealMap, data: Path, cache: Path) -> np.ndarray:
    path = cache / m.name / "driven.npy"
    if path.is_file():
        try:
            return np.load(path)
        except (OSError, ValueError):
            pass
    xy = m.driven(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npy")
    np.save(tmp, xy)
    tmp.replace(path)
    return xy


def _near_driven(reachable: np.ndarray, geometry: GridGeometry, xy: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of ``reachable`` within :data:`DRIVEN_RADIUS` of the positions ``xy``."""
    seen = np.zeros(reachable.shape, dtype=bool)
    rc = geometry.world_to_cell(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
    rc = rc[geometry.contains(rc)]
    seen[rc[:, 0], rc[:, 1]] = True
    near = ndi.distance_transform_edt(~seen) * geometry.resolution <= DRIVEN_RADIUS
    return largest_component(reachable & near)


def prepare_map(m: RealMap, cfg: RealMapsConfig, out: Path) -> PreparedMap:
    """Load (or build and cache) a map, find its reachable area and draw its tours."""
    grid, yml, cached = load_map(m, cfg.data(), out / "cache")
    reachable = reachable_free(grid, m.robot_radius + GOAL_MARGIN)
    if m.driven is not None:
        reachable = _near_driven(reachable, grid.geometry, _cached_positions(m, cfg.data(), out / "cache"))
    if reachable.sum() < cfg.goals + 1:
        raise ConfigError(f"map {m.name}: no free space where a robot of radius {m.robot_radius} m fits")
    sep = default_separation(reachable, grid.geometry)
    tours = [make_tour(reachable, grid.geometry, cfg.goals, t, cfg.seed, m.name, sep) for t in range(cfg.trials)]
    radius = min(SUCCESS_RADIUS, round(0.4 * min(t.separation for t in tours), 2))
    folder = out / "maps" / m.name
    folder.mkdir(parents=True, exist_ok=True)
    return PreparedMap(m, folder, grid, yml, reachable, tours, max(radius, 0.2), cached)


def _robot(m: RealMap) -> RobotModel:
    return RobotModel.model_validate({**ROBOT, "radius": m.robot_radius})


def _write_model(model: ScenarioModel, path: Path) -> Scenario:
    atomic_write_text(path, yaml.safe_dump(model.model_dump(mode="json", exclude_none=True), sort_keys=False))
    return scenario_from_model(model, path)


def _relative(p: Path, root: Path) -> str:
    return str(p.relative_to(root)) if p.is_relative_to(root) else str(p)


def _rel(target: Path, start: Path) -> str:
    import os

    return os.path.relpath(target.resolve(), start.resolve())


def metric_scenario(pm: PreparedMap, tour: Tour) -> Scenario:
    """``metric`` on one tour: the map is the prior and the world."""
    folder = pm.folder / "metric"
    folder.mkdir(parents=True, exist_ok=True)
    ref = _rel(pm.map_yaml, folder)
    limits = time_limits(tour.legs_m)
    model = ScenarioModel(
        name=f"{pm.spec.name}/tour-{tour.index}/metric",
        description=pm.spec.description,
        world=WorldModel(map=ref),
        prior=PriorModel(kind="grid", map=ref),
        places={n: PlaceModel(prior=xy, world=xy) for n, xy in tour.places().items()},
        start=StartModel(place=tour.names[0], theta=round(tour.start_theta, 4)),
        tasks=tour.names[1:],
        method="metric",
        robot=_robot(pm.spec),
        trials=1,
        seeds=[tour.seed],
        limits=LimitsModel(time_per_task_s=max(limits), per_task_s=limits),
        success_radius=pm.success_radius,
    )
    return _write_model(model, folder / f"tour-{tour.index}.yaml")


def _plan(pm: PreparedMap) -> tuple[OccupancyGrid, Path, np.ndarray | None]:
    if pm.plan is None:
        if pm.spec.kind == "plan":
            pm.plan, pm.clutter = pm.grid, None
        else:
            plan, clutter = walls_plan(pm.grid)
            area = float(clutter.sum()) * pm.grid.resolution**2
            # A map without clutter of its own gets generated furniture and cubicles.
            pm.plan, pm.clutter = plan, (clutter if area >= 1.0 else None)
        pm.plan_yaml = pm.folder / "plan.yaml"
        save_ros_map(pm.plan, pm.plan_yaml)
    assert pm.plan_yaml is not None
    return pm.plan, pm.plan_yaml, pm.clutter


def topometric_scenario(pm: PreparedMap, tour: Tour, cfg: RealMapsConfig) -> tuple[Scenario, dict]:
    """``topometric`` on one tour: plan = the map's walls, world = the plan as built (see the module docstring).

    Returns the scenario and the perturbation's summary.
    """
    from toponav.sim.perturb import PerturbConfig, perturb_plan
    from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap

    plan, plan_yaml, clutter = _plan(pm)
    r = pm.spec.robot_radius
    places = {n: np.asarray(xy, dtype=np.float64) for n, xy in tour.places().items()}
    tm = build_floorplan_topomap(plan, places, FloorPlanGraphConfig(robot_radius=r))
    doors = [(float(n.xy[0]), float(n.xy[1]), 1.0) for n in tm.nodes if n.kind == "door"]
    for e in tm.edges:
        doors.extend((float(x), float(y), float(w)) for x, y, w in e.attrs.get("doors", []))
    rng = make_rng([int(cfg.seed), zlib.crc32(pm.spec.name.encode()), int(tour.index), 1])
    pcfg = PerturbConfig(scale_error=float(rng.uniform(*SCALE_ERROR)), robot_radius=r)
    pw = perturb_plan(plan, places, [tour.names], rng, pcfg, clutter=clutter, doors=doors)
    folder = pm.folder / "topometric" / f"tour-{tour.index}"
    folder.mkdir(parents=True, exist_ok=True)
    save_ros_map(pw.world, folder / "world.yaml")
    tm.save(folder / "topomap.json")
    free_area = float(pm.grid.free.sum()) * pm.grid.resolution**2
    people = int(np.clip(round(free_area / PEOPLE_AREA_M2), 1, 8)) if cfg.people else 0
    limits = time_limits(tour.legs_m)
    model = ScenarioModel(
        name=f"{pm.spec.name}/tour-{tour.index}/topometric",
        description=pm.spec.description,
        world=WorldModel(map="world.yaml", people=PeopleModel(count=people) if people else None),
        prior=PriorModel(kind="floorplan", map=_rel(plan_yaml, folder), topomap="topomap.json"),
        places={
            n: PlaceModel(prior=xy, world=tuple(round(float(v), 4) for v in pw.places[n]))
            for n, xy in tour.places().items()
        },
        start=StartModel(place=tour.names[0], theta=round(tour.start_theta, 4)),
        tasks=tour.names[1:],
        method="topometric",
        robot=_robot(pm.spec),
        trials=1,
        seeds=[tour.seed],
        limits=LimitsModel(time_per_task_s=max(limits), per_task_s=limits),
        success_radius=pm.success_radius,
    )
    summary = {**pw.summary(), "people": people, "clutter": "the map's own" if clutter is not None else "generated"}
    return _write_model(model, folder / "scenario.yaml"), summary


def sketch_seed(map_name: str, quality: str, seed: int) -> int:
    return int((zlib.crc32(f"{map_name}/{quality}".encode()) + 7919 * int(seed)) % (2**31 - 1))


SKETCH_ATTEMPTS = 6


def draw_sketch(pm: PreparedMap, quality: str, seed: int):
    """The map's sketch of ``quality`` (:func:`~toponav.sim.sketch_synth.synthesize_sketch`).

    A draw that cannot keep the map's topology is drawn again with the next seed, up to
    ``SKETCH_ATTEMPTS`` seeds; the last error is raised.
    """
    from toponav.sim.sketch_synth import synthesize_sketch

    first = sketch_seed(pm.spec.name, quality, seed)
    for k in range(SKETCH_ATTEMPTS):
        try:
            return synthesize_sketch(pm.grid, quality, first + k)
        except ConfigError:
            if k == SKETCH_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")


def sketch_scenario(pm: PreparedMap, tour: Tour, sketch, quality: str) -> Scenario:
    """``sketch`` on one tour: the sketch as the prior, the map as the world."""
    from toponav.sim.sketch_synth import write_sketch_scenario

    folder = pm.folder / f"sketch-{quality}"
    limits = time_limits(tour.legs_m)
    p0 = tour.points[0]
    base = write_sketch_scenario(
        folder,
        sketch,
        world_yaml=pm.map_yaml,
        places=tour.places(),
        start=(float(p0[0]), float(p0[1]), float(tour.start_theta)),
        tasks=tour.names[1:],
        name=f"{pm.spec.name}/tour-{tour.index}/sketch-{quality}",
        method="sketch",
        trials=1,
        extra={
            "description": pm.spec.description,
            "robot": _robot(pm.spec).model_dump(mode="json"),
            "seeds": [tour.seed],
            "limits": {"time_per_task_s": max(limits), "per_task_s": limits},
            "success_radius": pm.success_radius,
        },
    )
    path = folder / f"tour-{tour.index}.yaml"
    base.replace(path)
    model = ScenarioModel.model_validate(yaml.safe_load(path.read_text()))
    return scenario_from_model(model, path)


# -- running -----------------------------------------------------------------------------------
@dataclass(eq=False)
class Job:
    """One trial to run: a (map, method, quality, tour) scenario and where its figures go."""

    map: str
    method: str
    quality: str | None
    trial: int
    scenario: Scenario
    figures: Path | None

    @property
    def key(self) -> tuple[str, str, str, int]:
        return (self.map, self.method, self.quality or "", self.trial)

    @property
    def label(self) -> str:
        q = f" {self.quality}" if self.quality else ""
        return f"{self.map} · {self.method}{q} · tour {self.trial}"


@dataclass
class JobResult:
    key: tuple[str, str, str, int]
    records: list[dict]
    figures: list[str]
    error: str | None = None


def _task_windows(trial: TrialResult, n_tasks: int) -> list[np.ndarray]:
    return [np.flatnonzero(trial.task_index == k) for k in range(n_tasks)]


def failure_figures(job: Job, trial: TrialResult, out: Path) -> list[Path]:
    """One trajectory PNG per failed task of a trial: that task's part of the run (``viz.plot_trial``)."""
    from toponav.viz.trajectory import plot_trial

    sc = job.scenario
    written: list[Path] = []
    windows = _task_windows(trial, len(sc.tasks))
    t_end = np.cumsum([r["time_s"] for r in trial.records])
    for rec, steps in zip(trial.records, windows, strict=True):
        if rec["success"] or len(steps) == 0:
            continue
        k = rec["task"]
        t0, t1 = (t_end[k - 1] if k else 0.0), t_end[k]
        coll = [c for c in trial.collisions if t0 - 1e-9 <= c[0] <= t1 + 1e-9]
        q = f"-{job.quality}" if job.quality else ""
        path = out / job.map / f"{job.method}{q}" / f"tour{job.trial}_task{k + 1}_{rec['reason'] or 'failed'}.png"
        shown = dict.fromkeys([rec["from"], rec["goal"]])
        plot_trial(
            path,
            world=sc.world,
            prior=sc.prior.grid,
            places_world={n: sc.places[n].world for n in shown if n in sc.places},
            places_prior={n: sc.places[n].prior for n in shown if n in sc.places},
            goals=[rec["goal"]],
            truth=trial.truth[steps],
            estimate=trial.estimate[steps],
            collisions=coll,
            title=f"{job.label} · task {k + 1}/{len(sc.tasks)} {rec['from']} -> {rec['goal']}: {rec['reason']}",
            same_frame=sc.same_frame,
        )
        written.append(path)
    return written


def _record(job: Job, r: dict, tour: Tour | None) -> dict:
    k = int(r["task"])
    out = {
        "map": job.map,
        "method": job.method,
        "quality": job.quality,
        "trial": job.trial,
        "seed": int(r["seed"]),
        "task": k,
        "from": r["from"],
        "goal": r["goal"],
        "success": bool(r["success"]),
        "reason": r["reason"],
        "time_s": r["time_s"],
        "time_limit_s": job.scenario.time_limit(k),
        "shortest_path_m": round(tour.legs_m[k], 3) if tour is not None else None,
        "path_length_m": round(float(r["path_length_m"]), 3),
        "final_distance_m": round(float(r["final_distance_m"]), 3),
        "collisions": int(r["collisions"]),
    }
    return out


def run_job(job: Job) -> JobResult:
    """Run a job's trial (:func:`~toponav.eval.runner.run_scenario`, in this process) and draw its failures.

    An exception in the trial does not stop the suite: the result carries it (``error``) and no records.
    """
    try:
        res = run_scenario(job.scenario, workers=1)
    except Exception as err:  # a crash of one navigator must not lose the other trials
        return JobResult(job.key, [], [], f"{type(err).__name__}: {err}")
    trial = res.trials[0]
    figs = failure_figures(job, trial, job.figures) if job.figures is not None else []
    return JobResult(job.key, [dict(r) for r in trial.records], [str(p) for p in figs])


def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)


# -- summaries (pure) --------------------------------------------------------------------------
def _trials(records: Iterable[dict]) -> dict[tuple, list[dict]]:
    by: dict[tuple, list[dict]] = {}
    for r in records:
        by.setdefault((r["map"], r["method"], r.get("quality"), r["trial"]), []).append(r)
    return {k: sorted(v, key=lambda r: r["task"]) for k, v in by.items()}


def after_failure(records: Iterable[dict]) -> tuple[int, int]:
    """``(successes, tasks)`` of the tasks whose previous task in the same trial failed."""
    s = n = 0
    for rows in _trials(records).values():
        for prev, cur in zip(rows[:-1], rows[1:]):
            if not prev["success"]:
                n += 1
                s += int(bool(cur["success"]))
    return s, n


def summarize(records: Sequence[dict]) -> dict:
    """Tasks, success rate, the rate after a failed task, collisions and failures by reason of ``records``."""
    n = len(records)
    ok = sum(int(bool(r["success"])) for r in records)
    sa, na = after_failure(records)
    reasons = Counter(r["reason"] for r in records if not r["success"])
    return {
        "tasks": n,
        "successes": ok,
        "success_rate": ok / n if n else None,
        "tasks_after_failure": na,
        "after_failure_success_rate": sa / na if na else None,
        "collisions": int(sum(int(r["collisions"]) for r in records)),
        "failures_by_reason": dict(sorted(reasons.items())),
    }


def results_rows(records: Sequence[dict]) -> list[dict]:
    """One row per (map, method, quality), in the order the records first name them."""
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        groups.setdefault((r["map"], r["method"], r.get("quality")), []).append(r)
    rows = []
    for (m, meth, q), recs in groups.items():
        rows.append({"map": m, "method": meth, "quality": q, "trials": len(_trials(recs)), **summarize(recs)})
    return rows


def overall(records: Sequence[dict]) -> dict:
    """Per method (and per sketch quality): success rate, and the cascade figure beside it.

    The cascade figure is the success rate of the tasks that follow a failed task within the same trial;
    beside the overall rate it says whether one failure drags the next tasks down.
    """
    by_method: dict[str, Any] = {}
    for meth in dict.fromkeys(r["method"] for r in records):
        mine = [r for r in records if r["method"] == meth]
        s = summarize(mine)
        entry = {
            "tasks": s["tasks"],
            "success_rate": s["success_rate"],
            "tasks_after_failure": s["tasks_after_failure"],
            "after_failure_success_rate": s["after_failure_success_rate"],
            "collisions": s["collisions"],
            "failures_by_reason": s["failures_by_reason"],
        }
        quals = [q for q in dict.fromkeys(r.get("quality") for r in mine) if q]
        if quals:
            entry["by_quality"] = {}
            for q in quals:
                sq = summarize([r for r in mine if r.get("quality") == q])
                entry["by_quality"][q] = {
                    k: sq[k] for k in ("tasks", "success_rate", "tasks_after_failure", "after_failure_success_rate")
                }
        by_method[meth] = entry
    s_all = summarize(records)
    return {
        "success_rate_by_method": {m: v["success_rate"] for m, v in by_method.items()},
        "cascade": {
            m: {
                "success_rate": v["success_rate"],
                "after_failure_success_rate": v["after_failure_success_rate"],
                "tasks_after_failure": v["tasks_after_failure"],
            }
            for m, v in by_method.items()
        },  # fmt: skip
        "by_method": by_method,
        "all": {k: s_all[k] for k in ("tasks", "success_rate", "tasks_after_failure", "after_failure_success_rate")},
    }


def _pct(v: float | None) -> str:
    """A share as a percentage; one decimal where rounding would show 0 % or 100 % for less."""
    if v is None:
        return "–"
    p = 100.0 * v
    if round(p) in (0, 100) and p not in (0.0, 100.0):
        return f"{p:.1f} %"
    return f"{p:.0f} %"


def _after(rate: float | None, n: int) -> str:
    return f"{_pct(rate)} of {n}" if n else "–"


def results_markdown(doc: dict) -> str:
    """The suite's tables as Markdown: one row per map and method, the overall figures, the notes."""
    cfg = doc["config"]
    lines = [
        "# toponav bench realmaps",
        "",
        f"{len(doc['maps'])} maps, {cfg['trials']} tour(s) of {cfg['goals']} goals per map, methods "
        f"{', '.join(cfg['methods'])} (sketch: {', '.join(cfg['qualities'])}); seed {cfg['seed']}; "
        f"wall time {doc['wall_time_s']:.0f} s on {doc['workers']} worker(s).",
        "",
        "| map | method | tasks | success | after a failure | collisions | failures by reason |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for r in doc["results"]:
        meth = r["method"] + (f" ({r['quality']})" if r["quality"] else "")
        fails = ", ".join(f"{k} {v}" for k, v in r["failures_by_reason"].items()) or "–"
        after = _after(r["after_failure_success_rate"], r["tasks_after_failure"])
        lines.append(
            f"| {r['map']} | {meth} | {r['tasks']} | {_pct(r['success_rate'])} | {after} | {r['collisions']}"
            f" | {fails} |"
        )
    lines += ["", "## Overall", "", "| method | tasks | success | after a failure |", "|---|---:|---:|---:|"]
    for m, v in doc["overall"]["by_method"].items():
        lines.append(
            f"| {m} | {v['tasks']} | {_pct(v['success_rate'])}"
            f" | {_after(v['after_failure_success_rate'], v['tasks_after_failure'])} |"
        )
        for q, vq in v.get("by_quality", {}).items():
            lines.append(
                f"| {m} ({q}) | {vq['tasks']} | {_pct(vq['success_rate'])}"
                f" | {_after(vq['after_failure_success_rate'], vq['tasks_after_failure'])} |"
            )
    lines += [
        "",
        "'after a failure': the success rate of the tasks whose previous task in the same trial failed.",
    ]
    if doc["notes"]:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in doc["notes"]]
    if doc["figures"]:
        lines += ["", f"## Failures ({len(doc['figures'])} figures)", ""]
        lines += [f"- [{f}]({f})" for f in doc["figures"]]
    return "\n".join(lines) + "\n"


# -- the suite ---------------------------------------------------------------------------------
@dataclass
class Progress:
    """Callbacks of :func:`run_realmaps`: the total number of trials, a phase, a finished trial."""

    total: Callable[[int], None] | None = None
    phase: Callable[[str], None] | None = None
    done: Callable[[str], None] | None = None


def _jobs_for_map(pm: PreparedMap, cfg: RealMapsConfig, figs: Path | None, info: dict, say) -> list[Job]:
    """Every job of one map (scenarios written under ``pm.folder``); problems become notes."""
    jobs: list[Job] = []
    name = pm.spec.name
    for meth, q in cfg.variants():
        sketch = None
        if meth == "sketch":
            say(f"{name}: drawing the {q} sketch")
            try:
                sketch = draw_sketch(pm, q, cfg.seed)
            except ToponavError as err:
                pm.notes.append(f"{name}: sketch ({q}) left out: {err}")
                continue
            info.setdefault("sketches", {})[q] = {
                "seed": sketch.seed,
                "rotation_deg": round(math.degrees(sketch.warp.rotation), 2),
                "scale_range": [round(v, 3) for v in sketch.warp.scale_range()],
            }
        for tour in pm.tours:
            try:
                if meth == "metric":
                    sc = metric_scenario(pm, tour)
                elif meth == "topometric":
                    say(f"{name}: topometric world for tour {tour.index}")
                    sc, pert = topometric_scenario(pm, tour, cfg)
                    info.setdefault("topometric_worlds", {})[str(tour.index)] = pert
                else:
                    sc = sketch_scenario(pm, tour, sketch, q)
            except ToponavError as err:
                what = meth + (f" ({q})" if q else "")
                pm.notes.append(f"{name}: tour {tour.index}: {what} left out: {err}")
                continue
            jobs.append(Job(name, meth, q, tour.index, sc, figs))
    return jobs


def run_realmaps(cfg: RealMapsConfig, out: Path, progress: Progress | None = None) -> dict:
    """Run the suite; write ``realmaps.json`` and ``realmaps.md`` under ``out``; return the document."""
    t_start = time.perf_counter()
    progress = progress or Progress()
    say = progress.phase or (lambda _s: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    maps, notes = resolve_maps(cfg)
    variants = cfg.variants()
    if progress.total:
        progress.total(len(maps) * cfg.trials * len(variants))
    figs = out / "figures" if cfg.figures else None
    workers = min(cfg.workers or default_workers(), max(1, len(maps) * cfg.trials * len(variants)))
    prepared: dict[str, PreparedMap] = {}
    infos: dict[str, dict] = {}
    results: dict[tuple, JobResult] = {}
    jobs: dict[tuple, Job] = {}
    warmed: set[str] = set()
    pool: ProcessPoolExecutor | None = None
    pending: dict[Future, Job] = {}
    remote = cfg.executor if cfg.executor is not None and cfg.executor.name != "local" else None
    remote_jobs: list[Job] = []

    def collect(block: bool) -> None:
        if not pending:
            return
        done, _ = wait(list(pending), timeout=None if block else 0, return_when=FIRST_COMPLETED)
        for fut in done:
            job = pending.pop(fut)
            results[job.key] = fut.result()
            if progress.done:
                progress.done(job.label)

    try:
        for m in maps:
            say(f"{m.name}: loading the map")
            try:
                pm = prepare_map(m, cfg, out)
            except ToponavError as err:
                notes.append(f"left out {m.name}: {err}")
                if progress.done:
                    for _ in range(cfg.trials * len(variants)):
                        progress.done(f"{m.name} left out")
                continue
            prepared[m.name] = pm
            infos[m.name] = pm.info()
            mjobs = _jobs_for_map(pm, cfg, figs, infos[m.name], say)
            skipped = cfg.trials * len(variants) - len(mjobs)
            if progress.done:
                for _ in range(skipped):
                    progress.done(f"{m.name}: left out")
            for job in mjobs:
                jobs[job.key] = job
            if remote is not None:
                for job in mjobs:
                    if job.method not in warmed:
                        say(f"compiling {job.method}")
                        warm_up(job.scenario)  # into numba's on-disk cache, which the Ray workers load
                        warmed.add(job.method)
                remote_jobs.extend(mjobs)
                continue
            if workers <= 1:
                for job in mjobs:
                    say(job.label)
                    results[job.key] = run_job(job)
                    if progress.done:
                        progress.done(job.label)
                continue
            if pool is None:
                # Compile every method's kernels here once, so that the forked workers inherit them.
                for job in mjobs:
                    if job.method not in warmed:
                        say(f"compiling {job.method}")
                        warm_up(job.scenario)
                        warmed.add(job.method)
                ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker)
            for job in mjobs:
                pending[pool.submit(run_job, job)] = job
            collect(block=False)
            say("running trials")
        while pending:
            collect(block=True)
        if remote is not None and remote_jobs:
            say(f"running trials on {remote.name}")
            for i, res in remote.map_unordered(run_job, remote_jobs):
                results[remote_jobs[i].key] = res
                if progress.done:
                    progress.done(remote_jobs[i].label)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    records: list[dict] = []
    figures: list[str] = []
    order = {m.name: i for i, m in enumerate(maps)}
    vorder = {(m, q or ""): i for i, (m, q) in enumerate(variants)}
    for key in sorted(results, key=lambda k: (order[k[0]], vorder[(k[1], k[2])], k[3])):
        job = jobs[key]
        tour = prepared[job.map].tours[job.trial]
        if results[key].error is not None:
            notes.append(f"{job.label}: the trial crashed, not counted: {results[key].error}")
        records.extend(_record(job, r, tour) for r in results[key].records)
        figures.extend(_relative(Path(f), out) for f in results[key].figures)
    for pm in prepared.values():
        notes.extend(pm.notes)
    doc = {
        "format": FORMAT,
        "version": 1,
        "config": {
            "maps": [m.name for m in maps],
            "methods": list(cfg.methods),
            "qualities": list(cfg.qualities),
            "trials": cfg.trials,
            "goals": cfg.goals,
            "seed": cfg.seed,
            "people": cfg.people,
            "robot": ROBOT,
            "time_limit": f"{TIME_BASE_S:g} s + {TIME_PER_M_S:g} s per metre of the task's shortest path",
            "goal_clearance": f"robot radius + {GOAL_MARGIN:g} m",
            "separation": f"min({SEPARATION_M:g} m, {SEPARATION_FRACTION:g} x the reachable area's diagonal)",
        },
        "maps": infos,
        "results": results_rows(records),
        "overall": overall(records),
        "notes": notes,
        "figures": figures,
        "records": records,
        "workers": workers,
        "wall_time_s": round(time.perf_counter() - t_start, 1),
    }
    atomic_write_text(out / "realmaps.json", json.dumps(doc, indent=1) + "\n")
    atomic_write_text(out / "realmaps.md", results_markdown(doc))
    return doc


__all__ = [
    "FORMAT",
    "MAPS",
    "METHODS",
    "QUALITIES",
    "QUICK_MAPS",
    "RealMap",
    "RealMapsConfig",
    "Tour",
    "after_failure",
    "default_separation",
    "geodesic_path",
    "houseexpo_grid",
    "make_tour",
    "overall",
    "prepare_map",
    "reachable_free",
    "results_markdown",
    "results_rows",
    "run_realmaps",
    "sample_tour",
    "summarize",
    "time_limits",
    "trinary",
    "walls_plan",
]
