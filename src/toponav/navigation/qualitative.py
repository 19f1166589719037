"""The ``qualitative`` method: path following in a topo-metric map with qualitative localization from
vision and odometry (Bazeille, Battesti and Filliat).

The prior is a teach run (``Prior.extras["teach_runs"]``). The navigator
builds the topo-metric map once per run
(:func:`toponav.localization.qualitative.build_qualitative_map`: a node
every 0.5 m or 10 deg, Bayesian loop closures verified by 2-point RANSAC,
graph relaxation), then for each goal:

- **route**: Dijkstra over the relaxed graph from the node nearest the
  believed pose (facing its way) to the goal place's node of least cost (a
  place taught on several passes has a node per pass). Odometry edges are one-way, in the taught
  direction (the robot must face the way the images were taken, the paper's
  "orientation of the robot in each node"); closure edges join places seen
  twice both ways, so a loop the teacher drove is cut short when a closure
  ties its two ends (the paper's Fig. 6 shortcut). The node sequence is
  discretised every 1 cm into the global path;
- **localization**: :class:`~toponav.localization.qualitative.QualitativeLocalizer`
  (an image every 0.5 m or 10 deg; at each accepted closure the pose snaps
  to the node, turned by the image shift; odometry in between);
- **control**, at every step: the point of the global path nearest the
  believed pose (searched forward from the last one), the join point
  ``join_ahead`` (40 cm) further along it; the local path is the line from
  the pose to the join point followed by the global path; the target is its
  first point farther than ``target_distance`` (20 cm); a PID on the
  heading error to the target gives the turn rate at the constant speed
  ``speed`` (the robot turns on the spot when the error exceeds
  ``rotate_first``). The goal is reached when the believed pose is within
  ``goal_tolerance`` of the path's end.

``vision: false`` gives the same navigator on odometry alone (the paper's
comparison).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from toponav.core.errors import ConfigError, NoRoute, UnknownPlace
from toponav.core.se2 import wrap_angle
from toponav.core.types import Command, NavStatus, Observation, RobotSpec
from toponav.localization.qualitative import (
    LocalizerConfig,
    QualitativeLocalizer,
    QualitativeMap,
    QualitativeMapConfig,
    build_qualitative_map,
)
from toponav.navigation.base import Goal, Navigator, Prior, StartHint, StuckWatchdog, register_navigator
from toponav.planning.route import plan_route
from toponav.vision.loop_closure import LoopClosureConfig


@dataclass(frozen=True)
class QualitativeConfig:
    """Parameters of the ``qualitative`` method (defaults: the paper's).

    Parameters
    ----------
    node_distance, node_angle
        Map nodes every this far [m] / this much turn [rad].
    process_distance, process_angle
        While navigating, an image is processed every this far [m] / this much turn [rad].
    n_features, vocabulary_size
        ORB keypoints per image; visual words.
    min_inliers
        RANSAC support a closure needs.
    accept
        Posterior of a place (and its neighbours) that triggers verification.
    join_ahead
        The local path joins the global path this far [m] ahead of the nearest point.
    target_distance
        The target is the first local-path point farther than this [m].
    speed
        Constant forward speed [m/s].
    kp, ki, kd
        PID gains on the heading error [1/s, 1/s^2, 1].
    max_angular_speed
        Turn-rate limit [rad/s].
    rotate_first
        Turn on the spot while the heading error exceeds this [rad].
    goal_tolerance
        Arrived when the believed pose is this close [m] to the path's end.
    vision
        False: odometry only (no closures while navigating).
    stuck_s
        Fail with ``stuck`` after this long [s] without moving 0.25 m.
    """

    node_distance: float = 0.5
    node_angle: float = math.radians(10.0)
    process_distance: float = 0.5
    process_angle: float = math.radians(10.0)
    n_features: int = 300
    vocabulary_size: int = 500
    min_inliers: int = 15
    accept: float = 0.4
    join_ahead: float = 0.4
    target_distance: float = 0.2
    speed: float = 0.3
    kp: float = 1.5
    ki: float = 0.0
    kd: float = 0.1
    max_angular_speed: float = 1.0
    rotate_first: float = math.radians(60.0)
    goal_tolerance: float = 0.15
    vision: bool = True
    stuck_s: float = 30.0

    def __post_init__(self) -> None:
        for name in (
            "join_ahead",
            "target_distance",
            "speed",
            "kp",
            "max_angular_speed",
            "rotate_first",
            "goal_tolerance",
            "stuck_s",
        ):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        if self.ki < 0 or self.kd < 0:
            raise ConfigError("ki and kd must be >= 0")
        self.map_config()
        self.localizer_config()

    def map_config(self) -> QualitativeMapConfig:
        lc = LoopClosureConfig(min_inliers=int(self.min_inliers), accept=self.accept)
        return QualitativeMapConfig(
            node_distance=self.node_distance,
            node_angle=self.node_angle,
            n_features=int(self.n_features),
            vocabulary_size=int(self.vocabulary_size),
            closure=lc,
        )

    def localizer_config(self) -> LocalizerConfig:
        lc = LoopClosureConfig(min_inliers=int(self.min_inliers), accept=self.accept, exclude_recent=0)
        return LocalizerConfig(self.process_distance, self.process_angle, lc, bool(self.vision))


_MAPS: dict[tuple, QualitativeMap] = {}


def qualitative_map(runs, config: QualitativeMapConfig) -> QualitativeMap:
    """The map of ``runs`` under ``config``, built once per process (the runs are kept by the scenario loader)."""
    key = (tuple(id(r) for r in runs), config)
    got = _MAPS.get(key)
    if got is None or any(a is not b for a, b in zip(got.runs, runs)):
        got = build_qualitative_map(list(runs), config)
        if len(_MAPS) >= 4:
            _MAPS.pop(next(iter(_MAPS)))
        _MAPS[key] = got
    return got


@register_navigator("qualitative")
class QualitativeNavigator(Navigator):
    """Path following on a topo-metric map with qualitative localization (see the module docstring)."""

    Config = QualitativeConfig
    priors = ("teach",)

    def __init__(self, robot: RobotSpec, config: QualitativeConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        if robot.camera is None and config.vision:
            raise ConfigError("method 'qualitative' needs a camera (robot.camera in the scenario), or vision: false")
        self.map: QualitativeMap | None = None

    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        runs = prior.extras.get("teach_runs")
        if not runs:
            raise ConfigError("method 'qualitative' needs a teach prior (prior: {kind: teach, ...})")
        self.map = qualitative_map(runs, self.config.map_config())
        self.loc = QualitativeLocalizer(self.map, self.config.localizer_config(), self.rng)
        if start.pose is not None:
            pose0 = np.asarray(start.pose, dtype=np.float64)
        elif start.place is not None and start.place in self.map.names:
            pose0 = self.map.poses[self.map.names[start.place]].copy()
        else:
            raise ConfigError("method 'qualitative' needs the start pose or a taught place name (start.place)")
        self._pose0 = pose0
        self._started = False
        self._watch = StuckWatchdog(self.config.stuck_s)
        self._pose = pose0.copy()
        self._closures_total = 0
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        assert self.map is not None
        self._status = NavStatus.running()
        self._task_images = 0
        self._task_closures = 0
        self._task_seconds = 0.0
        self._step_closure = -1.0
        self._step_processed = 0.0
        self._watch.reset()
        if goal.name is not None:
            if goal.name not in self.map.names:
                raise UnknownPlace(
                    f"method 'qualitative': place {goal.name!r} was not named while teaching; taught:"
                    f" {', '.join(sorted(self.map.names))}"
                )
            self.goal_nodes = list(self.map.place_nodes[goal.name])
        else:
            d = np.hypot(*(self.map.poses[:, :2] - np.asarray(goal.position)[:2]).T)
            self.goal_nodes = [int(np.argmin(d))]
        self.goal_node = self.goal_nodes[0]
        self._need_plan = True
        self._err_prev: float | None = None
        self._err_int = 0.0

    def _plan(self, pose: np.ndarray) -> None:
        assert self.map is not None
        poses = self.map.poses
        d = np.hypot(*(poses[:, :2] - pose[:2]).T)
        dth = np.abs(wrap_angle(poses[:, 2] - pose[2]))
        # the nearest node facing roughly the robot's way (a node is a view)
        score = d + 1.0 * (dth > math.radians(60.0))
        start = int(np.argmin(score))
        # the place's node of least route cost (a place passed several times has a node per visit)
        route, last_err = None, None
        for g in self.goal_nodes:
            try:
                r = plan_route(
                    self.map.topomap, self.map.node_id(start), self.map.node_id(g), "length", heuristic=False
                )
            except NoRoute as err:
                last_err = err
                continue
            if route is None or r.cost < route.cost:
                route, self.goal_node = r, g
        if route is None:
            self._status = NavStatus.failed(f"no_route: {last_err}")
            self.path = np.zeros((0, 2))
            return
        idx = [int(n[1:]) for n in route.nodes]
        self.route_nodes = idx
        pts = poses[idx, :2]
        self.path = _discretise(pts, 0.01)
        self.path_s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(self.path, axis=0).T))]
        self.near_i = 0
        self.join_i = 0

    def step(self, obs: Observation) -> Command:
        assert self.map is not None
        cfg = self.config
        if not self._started:
            self.loc.start(self._pose0, obs.odom)
            self._started = True
        if self._status.done:
            return Command()
        if self._need_plan:
            self._plan(self.loc.estimate(obs.odom))
            self._need_plan = False
            if self._status.done:
                return Command()
        self._step_closure = -1.0
        self._step_dtheta = 0.0
        self._step_processed = 0.0
        if obs.image is not None and self.loc.due(obs.odom):
            t0 = time.thread_time()  # CPU time of this thread: the figure without other jobs' share of the core
            cl = self.loc.observe(obs.odom, obs.image)
            self._task_seconds += time.thread_time() - t0
            self._task_images += 1
            self._step_processed = 1.0
            if cl is not None:
                self._task_closures += 1
                self._closures_total += 1
                self._step_closure = float(cl.node)
                self._step_dtheta = float(cl.dtheta)
        pose = self.loc.estimate(obs.odom)
        self._pose = pose
        if len(self.path) == 0:
            self._status = NavStatus.failed("no_route: empty path")
            return Command()
        if float(np.hypot(*(pose[:2] - self.path[-1]))) <= cfg.goal_tolerance:
            self._status = NavStatus.succeeded()
            return Command()
        if self._watch.stuck(float(obs.t), pose[:2]):
            self._status = NavStatus.failed(self._watch.reason())
            return Command()
        target = self._target(pose)
        err = wrap_angle(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2])
        dt = 0.1
        de = 0.0 if self._err_prev is None else wrap_angle(err - self._err_prev) / dt
        self._err_prev = err
        self._err_int = float(np.clip(self._err_int + err * dt, -1.0, 1.0))
        w = cfg.kp * err + cfg.ki * self._err_int + cfg.kd * de
        w = float(np.clip(w, -cfg.max_angular_speed, cfg.max_angular_speed))
        if abs(err) > cfg.rotate_first:
            return Command(0.0, w)
        return Command(cfg.speed, w)

    def _update_join(self, pose: np.ndarray) -> None:
        """The nearest path point (searched forward from the last, up to 2 m) and the join point ahead of it."""
        if len(self.path) == 0:
            return
        lo = self.near_i
        hi_s = self.path_s[lo] + 2.0
        hi = int(np.searchsorted(self.path_s, hi_s)) + 1
        seg = self.path[lo:hi]
        k = lo + int(np.argmin(np.hypot(*(seg - pose[:2]).T)))
        self.near_i = max(self.near_i, k)
        self.join_i = int(np.searchsorted(self.path_s, self.path_s[self.near_i] + self.config.join_ahead))
        self.join_i = min(self.join_i, len(self.path) - 1)

    def _target(self, pose: np.ndarray) -> np.ndarray:
        self._update_join(pose)
        cfg = self.config
        join = self.path[self.join_i]
        if float(np.hypot(*(join - pose[:2]))) > cfg.target_distance:
            return join
        rest = self.path[self.join_i :]
        far = np.flatnonzero(np.hypot(*(rest - pose[:2]).T) > cfg.target_distance)
        return rest[int(far[0])] if far.size else self.path[-1]

    # -- reporting ------------------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self.map is None else self._pose.copy()

    def figures(self) -> dict[str, float]:
        n = self._task_images
        return {
            "images": float(n),
            "closures": float(self._task_closures),
            "closure_rate": float(self._task_closures / n) if n else 0.0,
            "ms_per_image": 1e3 * self._task_seconds / n if n else 0.0,
            "route_nodes": float(len(getattr(self, "route_nodes", []))),
            "route_length_m": float(self.path_s[-1]) if getattr(self, "path_s", None) is not None else 0.0,
        }

    def trace(self) -> dict[str, float]:
        # closure_node: the map node of this step's accepted closure (-1: none), closure_dtheta its heading
        # change; processed: an image was
        # processed this step (the loop-closure benchmark scores both against the truth).
        return {
            "closures": float(self._closures_total),
            "closure_node": float(getattr(self, "_step_closure", -1.0)),
            "closure_dtheta": float(getattr(self, "_step_dtheta", 0.0)),
            "processed": float(getattr(self, "_step_processed", 0.0)),
        }

    def telemetry(self) -> dict[str, Any]:
        if self.map is None:
            return {}
        return {"path": getattr(self, "path", np.zeros((0, 2)))}


def _discretise(pts: np.ndarray, step: float) -> np.ndarray:
    """The polyline through ``pts`` ``(K, 2)`` resampled every ``step`` [m] (its vertices kept)."""
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        d = float(np.hypot(*(b - a)))
        n = max(int(math.ceil(d / step)), 1)
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


__all__ = ["QualitativeConfig", "QualitativeNavigator", "qualitative_map"]
