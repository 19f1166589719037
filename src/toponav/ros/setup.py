"""What a node runs: the method, its prior, the robot and the start, from a scenario or from files.

No ROS import here, so the command line checks its input (and reports a
mistake as one line) before it starts ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from toponav.core.errors import ConfigError, ScenarioError, ToponavError
from toponav.core.types import RobotSpec
from toponav.eval.scenario import PRIOR_KINDS, RobotModel, Scenario, _format_validation_error, load_scenario
from toponav.io.ros_map import load_ros_map
from toponav.navigation import NAVIGATORS
from toponav.navigation.base import Prior, StartHint, build_config


@dataclass(frozen=True, eq=False)
class NodeSetup:
    """Everything a navigator node needs before its first message.

    ``start.pose`` None means the start is unknown (global localization, where
    the method can); ``/initialpose`` can set it later. ``seed`` seeds the
    navigator's random stream as the in-process runner does for a trial.
    """

    method: str
    prior: Prior
    robot: RobotSpec
    params: dict[str, Any]
    start: StartHint
    seed: int = 0
    scenario: Scenario | None = None
    source: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    lidar_from_scan: bool = False
    """No robot description was given: the node takes the lidar (beam count, field of view, range
    limits) from the first scan, and holds every later scan to it."""

    def with_params(self, overrides: dict[str, Any]) -> NodeSetup:
        """A copy whose method parameters are these ``overrides`` over the current ones (checked)."""
        params = _merge(self.params, overrides)
        check_params(self.method, params, where="params (ROS parameters)")
        return replace(self, params=params)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def check_params(method: str, params: dict[str, Any], where: str = "params") -> None:
    cls = NAVIGATORS.get(method)
    build_config(cls.Config, params, where=f"{where} of method {method!r}")


def _read_yaml_mapping(path: Path, option: str) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"{option} {path}: no such file")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{option} {path}: not valid YAML{where}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{option} {path}: cannot read: {err}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(f"{option} {path}: expected a mapping at the top level")
    return doc


def read_params_file(path: Path) -> dict[str, Any]:
    """Method parameters from a YAML file: a plain mapping, or one under a ``params:`` key."""
    doc = _read_yaml_mapping(path, "--params")
    if set(doc) == {"params"} and isinstance(doc["params"], dict):
        doc = doc["params"]
    return doc


def read_places(path: Path) -> dict[str, np.ndarray]:
    """Named places ``{name: (2,) [m]}`` in the map frame from a YAML file.

    Accepted: ``places: {name: [x, y]}`` (the bundled worlds' ``places.yaml``)
    or a scenario's ``places: {name: {prior: [x, y], ...}}``.
    """
    doc = _read_yaml_mapping(path, "--places")
    places = doc.get("places", doc)
    if not isinstance(places, dict):
        raise ConfigError(f"--places {path}: places: expected a mapping of name -> [x, y]")
    out: dict[str, np.ndarray] = {}
    for name, v in places.items():
        if isinstance(v, dict):
            v = v.get("prior")
        try:
            xy = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            xy = np.zeros(0)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ConfigError(f"--places {path}: places.{name}: expected [x, y] in metres, got {v!r}")
        out[str(name)] = xy
    return out


def read_robot(path: Path) -> RobotSpec:
    """A robot description (the scenario's ``robot:`` block) from a YAML file."""
    doc = _read_yaml_mapping(path, "--robot")
    if set(doc) == {"robot"}:
        doc = doc["robot"]
    try:
        return RobotModel.model_validate(doc).spec()
    except ValidationError as err:
        raise ConfigError(_format_validation_error(path, err).replace(f"{path}: ", f"--robot {path}: ", 1)) from None


def parse_pose(text: str, option: str) -> np.ndarray:
    """``X,Y,THETA`` [m, m, rad] as ``(3,)``."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        vals = []
    if len(vals) != 3 or not np.all(np.isfinite(vals)):
        raise ConfigError(f"{option}: expected X,Y,THETA (metres, metres, radians), got {text!r}")
    return np.array(vals, dtype=np.float64)


def setup_from_scenario(path: Path, seed: int = 0, params: dict[str, Any] | None = None) -> NodeSetup:
    """Method, prior, places, robot, start and parameters from a scenario file."""
    sc = load_scenario(path)
    merged = _merge(sc.params, params or {})
    if params:
        try:
            check_params(sc.method, merged, where="--params")
        except ConfigError as err:
            raise ScenarioError(str(err)) from None
    return NodeSetup(sc.method, sc.prior, sc.robot, merged, sc.start_hint, int(seed), sc, source=str(path))


def setup_from_files(
    *,
    method: str,
    prior_kind: str,
    map_path: Path,
    places_path: Path | None = None,
    params_path: Path | None = None,
    robot_path: Path | None = None,
    start: str | None = None,
    start_place: str | None = None,
    topomap: Path | None = None,
    seed: int = 0,
) -> NodeSetup:
    """A node's setup from a ROS map YAML, a places file, a parameter file and a robot file."""
    if method not in NAVIGATORS:
        raise ConfigError(f"--method: unknown method {method!r}; known: {', '.join(NAVIGATORS.names())}")
    if prior_kind not in PRIOR_KINDS:
        raise ConfigError(f"--prior-kind: expected one of {', '.join(PRIOR_KINDS)}, got {prior_kind!r}")
    cls = NAVIGATORS.get(method)
    if cls.priors and prior_kind not in cls.priors:
        raise ConfigError(
            f"--prior-kind: method {method!r} works on priors {', '.join(cls.priors)}, not {prior_kind!r}"
        )
    grid = load_ros_map(map_path)
    places = read_places(places_path) if places_path is not None else {}
    params = read_params_file(params_path) if params_path is not None else {}
    check_params(method, params, where="--params")
    robot = read_robot(robot_path) if robot_path is not None else RobotSpec()
    extras: dict[str, Any] = {}
    if topomap is not None:
        if not topomap.is_file():
            raise ConfigError(f"--topomap {topomap}: no such file")
        extras["topomap_path"] = topomap
    prior = Prior(kind=prior_kind, grid=grid, places=places, extras=extras)
    if start is not None and start_place is not None:
        raise ConfigError("--start and --start-place: give one of them")
    pose = None
    if start is not None:
        pose = parse_pose(start, "--start")
    elif start_place is not None:
        if start_place not in places:
            known = ", ".join(sorted(places)) or "none (no --places file)"
            raise ConfigError(f"--start-place: unknown place {start_place!r}; known: {known}")
        pose = np.array([*places[start_place], 0.0])
    hint = StartHint(pose=pose, place=start_place)
    return NodeSetup(
        method, prior, robot, params, hint, int(seed), None, source=str(map_path), lidar_from_scan=robot_path is None
    )


def nest_dotted(flat: dict[str, Any]) -> dict[str, Any]:
    """``{"a.b": 1, "c": 2}`` -> ``{"a": {"b": 1}, "c": 2}`` (ROS parameter names to nested params)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        parts = key.split(".")
        d = out
        for p in parts[:-1]:
            nxt = d.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"parameter params.{key}: {p} is both a value and a group")
            d = nxt
        d[parts[-1]] = value
    return out


__all__ = [
    "NodeSetup",
    "ToponavError",
    "check_params",
    "nest_dotted",
    "parse_pose",
    "read_params_file",
    "read_places",
    "read_robot",
    "setup_from_files",
    "setup_from_scenario",
]
