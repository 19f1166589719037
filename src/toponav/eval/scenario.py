"""Scenario files: the contract between users, the CLI and the evaluation.

A scenario is one YAML file (see ``docs/scenarios.md``); paths in it are
relative to the file. :func:`load_scenario` validates it and loads its maps;
every mistake is reported as one :class:`~toponav.core.errors.ScenarioError`
line naming the file, the field and what was expected.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from scipy import ndimage

from toponav.core.config import MAX_TRIALS
from toponav.core.errors import ConfigError, MapFormatError, ScenarioError, ToponavError
from toponav.core.types import CameraSpec, LidarSpec, LightingSpec, RobotSpec
from toponav.io.ros_map import load_ros_map
from toponav.maps.grid import OccupancyGrid
from toponav.navigation import NAVIGATORS
from toponav.navigation.base import Goal, Prior, StartHint, build_config
from toponav.sim.people import PeopleConfig

PRIOR_KINDS = ("floorplan", "sketch", "grid", "teach")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LidarModel(_Model):
    beams: int = Field(360, ge=1)
    fov_deg: float = Field(270.0, gt=0, le=360)
    max_range: float = Field(10.0, gt=0)
    min_range: float = Field(0.05, ge=0)
    range_noise: float = Field(0.01, ge=0)
    dropout_prob: float = Field(0.0, ge=0, le=1)
    max_range_prob: float = Field(0.0, ge=0, le=1)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


class LightingModel(_Model):
    gain: float = Field(1.0, gt=0)
    gamma: float = Field(1.0, gt=0)
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = Field(1.0, ge=0)
    sun: float = Field(0.0, ge=0)
    sun_azimuth_deg: float = 30.0
    sun_elevation_deg: float = Field(50.0, gt=0, lt=90)
    skylight_period: float = Field(3.0, gt=0)
    skylight_fill: float = Field(0.5, gt=0, le=1)
    noise_std: float = Field(2.0, ge=0)
    distance_falloff: float = Field(12.0, gt=0)

    def spec(self) -> LightingSpec:
        return LightingSpec(**self.model_dump())


class CameraModel(_Model):
    kind: Literal["panorama", "pinhole"] = "panorama"
    width: int = Field(512, ge=8)
    height: int = Field(128, ge=8)
    vfov_deg: float = Field(60.0, gt=0, lt=180)
    hfov_deg: float | None = Field(None, gt=0, lt=180)
    n_cameras: int = Field(5, ge=1)
    mount_height: float = Field(1.0, gt=0)
    wall_height: float = Field(2.5, gt=0)
    max_range: float = Field(30.0, gt=0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    texture_seed: int = 0
    lighting: LightingModel = LightingModel()
    every: int = Field(1, ge=1)
    """An image every this many simulation steps."""

    def spec(self) -> CameraSpec:
        d = self.model_dump(exclude={"offset", "lighting", "every"})
        return CameraSpec(**d, T_base_camera=tuple(self.offset), lighting=self.lighting.spec())


class RobotModel(_Model):
    radius: float = Field(0.25, gt=0)
    max_speed: float = Field(0.6, gt=0)
    max_angular_speed: float = Field(1.5, gt=0)
    max_accel: float = Field(1.0, gt=0)
    max_angular_accel: float = Field(3.0, gt=0)
    odom_noise: tuple[float, float, float, float] = (0.05, 0.01, 0.05, 0.01)
    lidar: LidarModel = LidarModel()
    camera: CameraModel | None = None

    def spec(self) -> RobotSpec:
        lidar = self.lidar
        return RobotSpec(
            radius=self.radius,
            max_speed=self.max_speed,
            max_angular_speed=self.max_angular_speed,
            max_accel=self.max_accel,
            max_angular_accel=self.max_angular_accel,
            odom_alphas=tuple(self.odom_noise),
            lidar=LidarSpec(
                beams=lidar.beams,
                fov_deg=lidar.fov_deg,
                max_range=lidar.max_range,
                min_range=lidar.min_range,
                range_noise=lidar.range_noise,
                dropout_prob=lidar.dropout_prob,
                max_range_prob=lidar.max_range_prob,
                T_base_laser=tuple(lidar.offset),
            ),
            camera=None if self.camera is None else self.camera.spec(),
        )


class PeopleModel(_Model):
    count: int = Field(0, ge=0)
    speed: tuple[float, float] = (0.5, 1.0)
    radius: float = Field(0.25, gt=0)
    yield_gap: float = Field(0.75, ge=0)

    @field_validator("speed")
    @classmethod
    def _speed_range(cls, v):
        if not 0 < v[0] <= v[1]:
            raise ValueError("expected [lo, hi] with 0 < lo <= hi [m/s]")
        return v

    def config(self) -> PeopleConfig:
        return PeopleConfig(count=self.count, speed=tuple(self.speed), radius=self.radius, yield_gap=self.yield_gap)


class WorldModel(_Model):
    map: str
    people: PeopleModel | None = None


class PriorModel(_Model):
    model_config = ConfigDict(extra="allow", frozen=True)
    kind: Literal["floorplan", "sketch", "grid", "teach"]
    map: str | None = None
    topomap: str | None = None
    run: str | None = None
    """Teach prior: a teach-run folder (``toponav teach``)."""
    route: list[str] | None = None
    """Teach prior built on the fly: the places the simulated teacher drives through, in order."""
    lighting: str | LightingModel | None = None
    """Light of the on-the-fly teach run: a preset name (nominal, daylight, dim) or a lighting mapping."""
    seed: int = Field(0, ge=0)
    """Seed of the on-the-fly teach run."""


class PlaceModel(_Model):
    prior: tuple[float, float] | None = None
    world: tuple[float, float] | None = None


class StartModel(_Model):
    place: str | None = None
    theta: float = 0.0
    world: tuple[float, float, float] | None = None
    prior: tuple[float, float, float] | None = None
    std: tuple[float, float, float] = (0.2, 0.2, 0.1)
    known: bool = True

    @field_validator("std")
    @classmethod
    def _std_positive(cls, v):
        if any(s < 0 for s in v):
            raise ValueError("standard deviations must be >= 0")
        return v


class LimitsModel(_Model):
    time_per_task_s: float = Field(600.0, gt=0)
    per_task_s: list[float] | None = None

    @field_validator("per_task_s")
    @classmethod
    def _per_task_positive(cls, v):
        if v is not None and any(not t > 0 for t in v):
            raise ValueError("every task's time limit must be > 0 [s]")
        return v


class KidnapModel(_Model):
    at_s: float = Field(gt=0)
    to: str | tuple[float, float, float]


class BlackoutModel(_Model):
    at_s: float = Field(ge=0)
    duration_s: float = Field(gt=0)


class FaultsModel(_Model):
    kidnap: KidnapModel | None = None
    camera_blackout: BlackoutModel | None = None


class ScenarioModel(_Model):
    name: str
    world: WorldModel
    prior: PriorModel
    places: dict[str, PlaceModel] = {}
    start: StartModel
    tasks: list[str] = Field(min_length=1)
    method: str = "metric"
    params: dict[str, Any] = {}
    robot: RobotModel = RobotModel()
    trials: int = Field(10, ge=1)
    seeds: list[int] | None = None
    limits: LimitsModel = LimitsModel()
    success_radius: float = Field(1.0, gt=0)
    dt: float = Field(0.1, gt=0, le=1.0)
    faults: FaultsModel = FaultsModel()
    description: str = ""

    @field_validator("seeds")
    @classmethod
    def _seeds_valid(cls, v):
        if v is None:
            return v
        if not v:
            raise ValueError("expected at least one seed (leave `seeds` out to run seeds 0..trials-1)")
        negative = [s for s in v if s < 0]
        if negative:
            raise ValueError(f"seeds must be >= 0, got {negative[0]}")
        return v


def _format_validation_error(path: Path, err: ValidationError) -> str:
    first = err.errors()[0]
    loc = ".".join(str(p) for p in first["loc"]) or "(top level)"
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"] == "missing":
        msg = "required field is missing"
    elif first["type"] == "extra_forbidden":
        msg = "unknown field"
    elif "input" in first and first["type"] != "missing":
        msg = f"{msg} (got {first['input']!r})"
    more = len(err.errors()) - 1
    tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    return f"{path}: {loc}: {msg}{tail}"


@dataclass(frozen=True, eq=False)
class Place:
    """A named place with its position in both frames, ``(2,)`` [m] each."""

    name: str
    prior: np.ndarray
    world: np.ndarray


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario with its maps loaded.

    ``start_world`` is the true start pose ``T_world_base``; ``start_hint`` is
    what the navigator is told (map frame). ``people`` is who walks in the
    world (None: nobody).
    """

    name: str
    path: Path
    model: ScenarioModel
    world: OccupancyGrid
    prior: Prior
    places: dict[str, Place]
    start_world: np.ndarray
    start_hint: StartHint
    tasks: tuple[str, ...]
    method: str
    params: dict[str, Any]
    robot: RobotSpec
    seeds: tuple[int, ...]
    time_per_task_s: float
    success_radius: float
    dt: float
    same_frame: bool
    extras: dict[str, Any] = field(default_factory=dict)
    people: PeopleConfig | None = None
    task_time_limits: tuple[float, ...] = ()
    kidnap: tuple[float, np.ndarray] | None = None
    """``(at_s, T_world_base)``: when [s] and where the robot is carried, unseen by its odometry."""
    image_every: int = 1
    """A camera image every this many steps (``robot.camera.every``)."""
    camera_blackout: tuple[float, float] | None = None
    """``(from_s, to_s)``: the camera's frames are black in this interval of simulated time."""
    teach_runs: tuple = ()
    """A teach prior's runs (:class:`~toponav.core.teach.TeachRun`), also in ``prior.extras["teach_runs"]``."""

    def goal(self, task: str) -> Goal:
        """The navigator's view of a task: the place's prior-frame position."""
        return Goal(position=self.places[task].prior, name=task)

    def time_limit(self, task_index: int) -> float:
        """Simulated time limit [s] of task ``task_index``: its own (``limits.per_task_s``) or ``time_per_task_s``."""
        if self.task_time_limits:
            return self.task_time_limits[task_index]
        return self.time_per_task_s

    def with_overrides(
        self,
        *,
        method: str | None = None,
        trials: int | None = None,
        seed: int | None = None,
        params: dict[str, Any] | None = None,
        max_trials: int = MAX_TRIALS,
    ) -> Scenario:
        """A copy with the CLI's overrides: method, number of trials, first seed, params.

        More than ``max_trials`` trials, or a negative seed, is a :class:`ScenarioError`.
        """
        seeds = self.seeds
        if trials is not None or seed is not None:
            n = trials if trials is not None else len(seeds)
            first = seed if seed is not None else (seeds[0] if seeds else 0)
            if n < 1:
                raise ScenarioError(f"{self.path}: trials: expected >= 1, got {n}")
            if n > max_trials:
                raise ScenarioError(f"{self.path}: trials: {_too_many(n, max_trials)}")
            if first < 0:
                raise ScenarioError(f"{self.path}: seed: expected a seed >= 0, got {first}")
            seeds = tuple(range(first, first + n))
        new_method = method or self.method
        if new_method not in NAVIGATORS:
            raise ScenarioError(f"unknown method {new_method!r}; known: {', '.join(NAVIGATORS.names())}")
        new_params = self.params if params is None else params
        if method and method != self.method and params is None:
            new_params = {}
        _check_method(new_method, new_params, self.prior.kind, self.path)
        return replace(self, method=new_method, seeds=seeds, params=new_params)


def _too_many(n: int, max_trials: int) -> str:
    return f"{n} trials is above the limit of {max_trials}; raise it with `toponav run --max-trials {n}`"


def _check_method(method: str, params: dict[str, Any], prior_kind: str, path: Path) -> None:
    cls = NAVIGATORS.get(method)
    if cls.priors and prior_kind not in cls.priors:
        raise ScenarioError(
            f"{path}: prior.kind: method {method!r} works on priors {', '.join(cls.priors)}, not {prior_kind!r}"
        )
    try:
        build_config(cls.Config, params, where="params")
    except ConfigError as err:
        raise ScenarioError(f"{path}: {err} (method {method!r})") from None


def _blackout(bo: BlackoutModel | None) -> tuple[float, float] | None:
    return None if bo is None else (float(bo.at_s), float(bo.at_s + bo.duration_s))


def _resolve(base: Path, rel: str) -> Path:
    p = Path(rel).expanduser()
    return p if p.is_absolute() else (base / p)


def _load_map(path: Path, field_name: str, scenario_path: Path) -> OccupancyGrid:
    try:
        return load_ros_map(path)
    except MapFormatError as err:
        raise ScenarioError(f"{scenario_path}: {field_name}: {err}") from None


def _check_on_free(grid: OccupancyGrid, xy: np.ndarray, where: str, path: Path) -> None:
    if not bool(grid.is_free(np.asarray(xy, dtype=np.float64)[None, :2])[0]):
        raise ScenarioError(f"{path}: {where}: ({xy[0]:.2f}, {xy[1]:.2f}) is not on a free cell of the map")


def _check_sketch_connects(
    sketch: OccupancyGrid, start: np.ndarray, places: dict[str, Place], tasks: list[str], path: Path
) -> None:
    """The start lies inside the drawing and every goal in the part of it the start reaches."""
    geo = sketch.geometry
    labels, _ = ndimage.label(sketch.free, structure=np.ones((3, 3), dtype=bool))

    def component(xy: np.ndarray, reach: float) -> int:
        rc = geo.world_to_cell(np.asarray(xy, dtype=np.float64)[:2])
        if not geo.contains(rc):
            return 0
        r, c = int(rc[0]), int(rc[1])
        if labels[r, c]:
            return int(labels[r, c])
        k = max(1, int(np.ceil(reach / geo.resolution)))
        win = labels[max(r - k, 0) : r + k + 1, max(c - k, 0) : c + k + 1]
        found = win[win > 0]
        return int(np.bincount(found).argmax()) if len(found) else 0

    home = component(start, 0.0)
    if home == 0:
        raise ScenarioError(
            f"{path}: start.prior: ({start[0]:.2f}, {start[1]:.2f}) is not inside the drawing (not on a free cell of"
            " the sketch)"
        )
    for i, task in enumerate(tasks):
        xy = places[task].prior
        if component(xy, 0.3) != home:
            raise ScenarioError(
                f"{path}: tasks[{i}]: place {task!r} at ({xy[0]:.2f}, {xy[1]:.2f}) lies in a part of the sketch"
                " that the start does not connect to"
            )


def load_scenario(path: str | Path, *, check_places: bool = True, max_trials: int = MAX_TRIALS) -> Scenario:
    """Read, validate and load a scenario YAML file (at most ``max_trials`` trials).

    Raises
    ------
    ScenarioError
        One line naming the file, the field and what was expected.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ScenarioError(f"{path}: not valid YAML{where}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: cannot read: {err}") from None
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: expected a mapping of scenario fields at the top level")
    try:
        model = ScenarioModel.model_validate(raw)
    except ValidationError as err:
        raise ScenarioError(_format_validation_error(path, err)) from None
    return scenario_from_model(model, path, check_places=check_places, max_trials=max_trials)


def scenario_from_model(
    model: ScenarioModel, path: Path, *, check_places: bool = True, max_trials: int = MAX_TRIALS
) -> Scenario:
    """Resolve a validated model into a :class:`Scenario` (loads the maps)."""
    n_trials = len(model.seeds) if model.seeds else model.trials
    if n_trials > max_trials:
        raise ScenarioError(f"{path}: {'seeds' if model.seeds else 'trials'}: {_too_many(n_trials, max_trials)}")
    base = path.parent
    world_path = _resolve(base, model.world.map)
    world = _load_map(world_path, "world.map", path)

    prior_grid = None
    prior_path = None
    if model.prior.map is not None:
        prior_path = _resolve(base, model.prior.map)
        prior_grid = world if prior_path.resolve() == world_path.resolve() else _load_map(prior_path, "prior.map", path)
    elif model.prior.kind in ("floorplan", "sketch", "grid"):
        raise ScenarioError(f"{path}: prior.map: required for prior kind {model.prior.kind!r}")

    teach_runs: tuple = ()
    if model.prior.kind == "teach":
        from toponav.eval.teach_prior import teach_places, teach_runs_for

        if model.method in NAVIGATORS:  # the method must take a teach prior before one is driven
            _check_method(model.method, model.params, "teach", path)
        teach_runs = teach_runs_for(model, path, world)
        place_xy = teach_places(model, path, teach_runs)
    else:
        place_xy = {}
        for name, pm in model.places.items():
            for frame_name in ("prior", "world"):
                if getattr(pm, frame_name) is None:
                    raise ScenarioError(f"{path}: places.{name}.{frame_name}: required field is missing")
            place_xy[name] = (pm.prior, pm.world)
    places: dict[str, Place] = {}
    for name, (prior_xy, world_xy) in place_xy.items():
        places[name] = Place(name, np.array(prior_xy, dtype=np.float64), np.array(world_xy, dtype=np.float64))
        if check_places:
            _check_on_free(world, places[name].world, f"places.{name}.world", path)

    per_task = model.limits.per_task_s
    if per_task is not None and len(per_task) != len(model.tasks):
        raise ScenarioError(
            f"{path}: limits.per_task_s: expected one limit per task ({len(model.tasks)}), got {len(per_task)}"
        )
    for i, task in enumerate(model.tasks):
        if task not in places:
            known = ", ".join(sorted(places)) or "none"
            raise ScenarioError(f"{path}: tasks[{i}]: unknown place {task!r}; known: {known}")

    st = model.start
    if st.place is not None:
        if st.place not in places:
            known = ", ".join(sorted(places)) or "none"
            raise ScenarioError(f"{path}: start.place: unknown place {st.place!r}; known: {known}")
        if st.world is not None or st.prior is not None:
            raise ScenarioError(f"{path}: start: give either place (+ theta) or world and prior poses")
        start_world = np.array([*places[st.place].world, st.theta], dtype=np.float64)
        start_prior = np.array([*places[st.place].prior, st.theta], dtype=np.float64)
    else:
        if st.world is None or st.prior is None:
            raise ScenarioError(f"{path}: start: expected place (+ theta), or both world and prior poses")
        start_world = np.array(st.world, dtype=np.float64)
        start_prior = np.array(st.prior, dtype=np.float64)
    if check_places:
        _check_on_free(world, start_world, "start (world)", path)
    if model.prior.kind == "sketch" and prior_grid is not None:
        _check_sketch_connects(prior_grid, start_prior, places, model.tasks, path)

    if model.method not in NAVIGATORS:
        raise ScenarioError(f"{path}: method: unknown method {model.method!r}; known: {', '.join(NAVIGATORS.names())}")

    _check_method(model.method, model.params, model.prior.kind, path)
    try:
        robot = model.robot.spec()
    except ConfigError as err:
        raise ScenarioError(f"{path}: robot: {err}") from None

    extras: dict[str, Any] = dict(model.prior.model_extra or {})
    if teach_runs:
        extras["teach_runs"] = list(teach_runs)
    if model.prior.topomap is not None:
        extras["topomap_path"] = _resolve(base, model.prior.topomap)
    prior = Prior(
        kind=model.prior.kind,
        grid=prior_grid,
        places={n: p.prior for n, p in places.items()},
        extras=extras,
    )
    kidnap = None
    if model.faults.kidnap is not None:
        kn = model.faults.kidnap
        if isinstance(kn.to, str):
            if kn.to not in places:
                known = ", ".join(sorted(places)) or "none"
                raise ScenarioError(f"{path}: faults.kidnap.to: unknown place {kn.to!r}; known: {known}")
            to = np.array([*places[kn.to].world, 0.0], dtype=np.float64)
        else:
            to = np.array(kn.to, dtype=np.float64)
        if check_places:
            _check_on_free(world, to, "faults.kidnap.to", path)
        kidnap = (float(kn.at_s), to)
    if model.faults.camera_blackout is not None and model.robot.camera is None:
        raise ScenarioError(f"{path}: faults.camera_blackout: the robot has no camera (robot.camera)")
    seeds = tuple(model.seeds) if model.seeds else tuple(range(model.trials))
    same_frame = prior_path is not None and prior_path.resolve() == world_path.resolve()
    hint = StartHint(pose=start_prior if st.known else None, std=tuple(st.std), place=st.place)
    return Scenario(
        name=model.name,
        path=path,
        model=model,
        world=world,
        prior=prior,
        places=places,
        start_world=start_world,
        start_hint=hint,
        tasks=tuple(model.tasks),
        method=model.method,
        params=dict(model.params),
        robot=robot,
        seeds=seeds,
        time_per_task_s=model.limits.time_per_task_s,
        success_radius=model.success_radius,
        dt=model.dt,
        same_frame=same_frame,
        people=model.world.people.config() if model.world.people and model.world.people.count > 0 else None,
        task_time_limits=tuple(float(t) for t in per_task) if per_task is not None else (),
        kidnap=kidnap,
        image_every=model.robot.camera.every if model.robot.camera is not None else 1,
        camera_blackout=_blackout(model.faults.camera_blackout),
        teach_runs=teach_runs,
    )


__all__ = [
    "MAX_TRIALS",
    "PRIOR_KINDS",
    "Place",
    "Scenario",
    "ScenarioError",
    "ScenarioModel",
    "ToponavError",
    "load_scenario",
    "scenario_from_model",
]
