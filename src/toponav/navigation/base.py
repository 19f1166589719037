"""The navigator protocol every method implements, and the method registry.

A navigator is built once per trial from the robot description, its
configuration and a random generator; :meth:`Navigator.reset` hands it the
prior map, where it starts and its first goal; :meth:`Navigator.step` turns
each observation into a velocity command. Goals after the first arrive with
:meth:`Navigator.set_goal`, so localization carries over between tasks. A
navigator never sees ground truth.
"""

from __future__ import annotations

import abc
import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.registry import Registry
from toponav.core.se2 import distance
from toponav.core.types import Command, NavStatus, Observation, RobotSpec
from toponav.maps.grid import OccupancyGrid


@dataclass(frozen=True, eq=False)
class Prior:
    """What the robot is given about the building.

    Parameters
    ----------
    kind
        ``floorplan``, ``sketch``, ``grid`` or ``teach``.
    grid
        The prior map as an occupancy grid in the ``map`` frame, when there is one.
    places
        Place name -> ``(2,)`` position [m] in the ``map`` frame.
    extras
        Method-specific material (a prebuilt topological map, a teach run, ...).
    """

    kind: str
    grid: OccupancyGrid | None = None
    places: dict[str, np.ndarray] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)

    def place(self, name: str) -> np.ndarray:
        """Position ``(2,)`` of a named place in the map frame."""
        try:
            return self.places[name]
        except KeyError:
            known = ", ".join(sorted(self.places)) or "none"
            raise UnknownPlace(f"unknown place {name!r}; known: {known}") from None


@dataclass(frozen=True)
class StartHint:
    """Where the robot believes it starts, in the ``map`` frame.

    ``pose`` None means unknown: the navigator must localize globally.
    ``std`` is the standard deviation ``(x [m], y [m], theta [rad])`` of the belief.
    """

    pose: np.ndarray | None
    std: tuple[float, float, float] = (0.2, 0.2, 0.1)
    place: str | None = None


@dataclass(frozen=True)
class Goal:
    """A goal: a named place, or a bare position, in the ``map`` frame."""

    position: np.ndarray
    name: str | None = None

    def label(self) -> str:
        return self.name if self.name else f"({self.position[0]:.2f}, {self.position[1]:.2f})"


class Navigator(abc.ABC):
    """Base class of every navigation method.

    Subclasses set ``Config`` (a frozen dataclass with the source method's
    defaults) and ``priors`` (the prior kinds they accept), and implement
    :meth:`reset`, :meth:`set_goal` and :meth:`step`.
    """

    Config: ClassVar[type] = type(None)
    priors: ClassVar[tuple[str, ...]] = ()
    name: ClassVar[str] = ""

    def __init__(self, robot: RobotSpec, config: Any, rng: np.random.Generator) -> None:
        self.robot = robot
        self.config = config
        self.rng = rng
        self._status = NavStatus.running()

    @property
    def status(self) -> NavStatus:
        """RUNNING, SUCCEEDED, FAILED(reason) or LOST, for the current goal."""
        return self._status

    @abc.abstractmethod
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        """Start afresh on ``prior`` from ``start`` toward ``goal``."""

    @abc.abstractmethod
    def set_goal(self, goal: Goal) -> None:
        """Head for a new goal from wherever the robot is; status becomes RUNNING."""

    @abc.abstractmethod
    def step(self, obs: Observation) -> Command:
        """One control cycle: consume ``obs``, return the velocity command."""

    def estimate(self) -> np.ndarray | None:
        """The navigator's belief of ``T_map_base`` ``(3,)``, or None if it keeps none."""
        return None

    def localizer_state(self) -> str | None:
        """``tracking``, ``uncertain`` or ``lost`` (:class:`~toponav.localization.confidence.LocalizerState`):
        the localizer's own verdict on :meth:`estimate`; None when the method keeps no estimate."""
        return None

    def telemetry(self) -> dict[str, Any]:
        """Inspectable internals for plots (particles, current path, ...): arrays allowed."""
        return {}

    def figures(self) -> dict[str, float]:
        """The method's own numbers for the current task (JSON-able scalars)."""
        return {}

    def trace(self) -> dict[str, float]:
        """Scalars of the current step worth plotting over time (e.g. estimated map scales); cheap."""
        return {}


class StuckWatchdog:
    """Notices a deadlock: the estimated position has not moved ``min_motion`` [m] for ``timeout_s`` [s].

    Shared by the navigators so that every method fails a task with the same
    ``stuck`` reason; :meth:`reset` on each new goal.
    """

    def __init__(self, timeout_s: float, min_motion: float = 0.25) -> None:
        self.timeout_s = float(timeout_s)
        self.min_motion = float(min_motion)
        self.reset()

    def reset(self) -> None:
        self._xy: np.ndarray | None = None
        self._t = 0.0

    def stuck(self, t: float, xy) -> bool:
        """Feed the estimate ``xy`` (at least ``(2,)``) at time ``t`` [s]; True once deadlocked."""
        p = np.asarray(xy, dtype=np.float64)[:2]
        if self._xy is None or float(np.hypot(*(p - self._xy))) > self.min_motion:
            self._xy, self._t = p.copy(), float(t)
            return False
        return t - self._t > self.timeout_s

    def reason(self) -> str:
        return f"stuck: has not moved {self.min_motion:.2f} m in {self.timeout_s:.0f} s"


def distance_to_polyline(p: np.ndarray, path: np.ndarray) -> float:
    """Distance [m] from point ``p`` ``(2,)`` to the polyline ``path`` ``(M, 2)``."""
    if len(path) == 1:
        return float(distance(p, path[0]))
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
    proj = a + t[:, None] * ab
    return float(np.min(np.hypot(*(proj - p).T)))


def replan_due(path: np.ndarray | None, pose, since_s: float, period_s: float, deviation: float) -> bool:
    """Whether a path follower should replan: no path yet, ``period_s`` since the last plan, or the
    estimate ``pose`` (at least ``(2,)``) strayed more than ``deviation`` [m] from ``path``."""
    if path is None or since_s >= period_s:
        return True
    return distance_to_polyline(np.asarray(pose, dtype=np.float64)[:2], path) > deviation


NAVIGATORS: Registry[type[Navigator]] = Registry("navigation method")


def register_navigator(name: str):
    """Class decorator: register a :class:`Navigator` subclass under ``name``."""

    def deco(cls: type[Navigator]) -> type[Navigator]:
        cls.name = name
        NAVIGATORS.add(name, cls)
        return cls

    return deco


def build_config(config_cls: type, params: dict[str, Any] | None, where: str = "params") -> Any:
    """Instantiate a frozen config dataclass from user parameters.

    Unknown keys and values of the wrong type raise :class:`ConfigError`
    naming the key and listing the accepted ones.
    """
    params = dict(params or {})
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; accepted: {', '.join(sorted(fields))}")
    try:
        return config_cls(**params)
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from None
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{where}: {err}") from None


def make_navigator(method: str, robot: RobotSpec, params: dict[str, Any] | None, rng: np.random.Generator) -> Navigator:
    """Build the navigator registered as ``method`` with ``params`` over its defaults."""
    cls = NAVIGATORS.get(method)
    config = build_config(cls.Config, params, where=f"params of method {method!r}")
    return cls(robot, config, rng)
