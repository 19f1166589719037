"""The ``place-graph`` method: non-metrical navigation through visual path control.

The prior is one or more teach runs (``Prior.extras["teach_runs"]``). The
navigator builds the place graph (:func:`toponav.topology.build_teach.build_teach_graph`,
nodes at the named places, edges holding the taught frames), extracts the
frames' SIFT features once, and for a goal name plans the route of least
teach time (Dijkstra over the graph, :func:`toponav.planning.route.plan_route`).
It starts at the node the user named (``start.place``), as in the paper.

Each edge of the route is followed by the control rule
(:mod:`toponav.control.visual_path`):

- **at a node** it turns on the spot until the first frame of the next edge
  is aligned (``|r|`` under ``align_tolerance``);
- **along the edge** the carrot is a taught frame. Every image: the rule
  against the carrot frame decides LOST / advance / move; the carrot also
  advances when the rule's vector points behind the robot (the carrot was
  passed). The robot steers by the rule against a frame ``lookahead`` metres
  (of teach odometry) past the carrot, shortened where the taught path turns
  by more than ``lookahead_turn`` so that the lookahead never lies past a turn
  the robot has not taken (the paper's collision with a filing cabinet):
  ``w = k_turn r + k_direction v sin(phi)`` with ``phi`` the bearing of ``X``;
- **LOST** (the rule's test on the carrot frame): the robot stops and
  searches for the taught frame it sees: first the frames near the carrot,
  then the whole edge, then the edges meeting at its two nodes; a frame with
  more than ``K_advance`` matches resumes the edge there (a frame on a
  neighbouring edge re-plans from that edge). Lost for ``lost_timeout_s``:
  FAILED(lost);
- the last frame of the last edge reached: SUCCEEDED.

The method keeps no metric estimate; :meth:`estimate` is the teach-odometry
pose of the carrot frame (the ``map`` frame of a teach prior).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from toponav.control.visual_path import ADVANCE, LOST, RuleOutput, VisualPathConfig, control_rule
from toponav.core.errors import ConfigError, NoRoute, UnknownPlace
from toponav.core.teach import TeachRun
from toponav.core.types import Command, NavStatus, Observation, RobotSpec
from toponav.navigation.base import Goal, Navigator, Prior, StartHint, register_navigator
from toponav.planning.route import plan_route
from toponav.topology.build_teach import NamedPlaces, TeachGraph, build_teach_graph
from toponav.vision.camera_model import camera_model
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features, match


@dataclass(frozen=True)
class PlaceGraphConfig:
    """Parameters of the ``place-graph`` method (the rule's defaults are the paper's).

    Parameters
    ----------
    scale_threshold, k_conf, k_lost, k_advance, at_test, k_vote_share, ratio, align_tolerance
        The control rule (:class:`~toponav.control.visual_path.VisualPathConfig`).
    n_features
        SIFT keypoints per frame.
    max_speed
        Cruising speed [m/s].
    max_angular_speed
        Turn rate limit [rad/s].
    k_turn
        Gain [1/s] on the rule's rotation ``r``.
    k_direction
        Gain [1/m] on the sideways part of ``X``: ``w += k_direction v sin(phi)``.
    lookahead, lookahead_turn
        Steering frame: this far [m] of teach odometry past the carrot, and no
        farther than where the taught heading has turned by ``lookahead_turn`` [rad].
    rotate_first
        Turn on the spot while ``|r|`` exceeds this [rad].
    max_advance
        Most carrot advances per image.
    search_per_image
        Taught frames tried per image while LOST.
    lost_timeout_s
        LOST this long [s] fails the task.
    stuck_s
        The carrot not advancing for this long [s] fails the task (``stuck``).
    """

    scale_threshold: float = 1.1
    k_conf: float = 0.2
    k_lost: int = 10
    k_advance: int = 35
    at_test: str = "confidence"
    k_vote_share: float = 0.12
    ratio: float = 0.8
    align_tolerance: float = math.radians(10.0)
    n_features: int = 500
    max_speed: float = 0.3
    max_angular_speed: float = 0.8
    k_turn: float = 0.5
    k_direction: float = 15.0
    lookahead: float = 0.6
    lookahead_turn: float = math.radians(25.0)
    rotate_first: float = math.radians(30.0)
    max_advance: int = 2
    search_per_image: int = 6
    lost_timeout_s: float = 40.0
    stuck_s: float = 60.0

    def __post_init__(self) -> None:
        self.rule()  # validates the rule's fields
        for name in (
            "max_speed",
            "max_angular_speed",
            "k_turn",
            "k_direction",
            "lookahead",
            "lookahead_turn",
            "rotate_first",
            "lost_timeout_s",
            "stuck_s",
        ):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        for name in ("n_features", "max_advance", "search_per_image"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")

    def rule(self) -> VisualPathConfig:
        return VisualPathConfig(
            scale_threshold=self.scale_threshold,
            k_conf=self.k_conf,
            k_lost=int(self.k_lost),
            k_advance=int(self.k_advance),
            at_test=self.at_test,
            k_vote_share=self.k_vote_share,
            ratio=self.ratio,
            align_tolerance=self.align_tolerance,
        )


_FEATURE_CACHE: dict[tuple, list[Features]] = {}


def teach_features(run: TeachRun, config: FeatureConfig) -> list[Features]:
    """Every frame's features of ``run`` (its own when it carries features of this kind, else extracted once
    per process and kept)."""
    if run.features is not None and run.features and run.features[0].kind == config.kind:
        return run.features
    key = (id(run), config)
    got = _FEATURE_CACHE.get(key)
    if got is None:
        if run.images is None or run.camera is None:
            raise ConfigError("teach run has neither features nor images with a camera model to extract them from")
        fx = FeatureExtractor(config, camera_model(run.camera))
        got = [fx(im) for im in run.images]
        if len(_FEATURE_CACHE) >= 4:
            _FEATURE_CACHE.pop(next(iter(_FEATURE_CACHE)))
        _FEATURE_CACHE[key] = got
    return got


@dataclass
class _Leg:
    """One edge of the route in the direction of travel: its run, frames and heading offset."""

    source: str
    target: str
    run: int
    frames: np.ndarray
    offset: float
    ahead: np.ndarray  # per position in frames: index of the steering frame


@register_navigator("place-graph")
class PlaceGraphNavigator(Navigator):
    """Visual path control on a place graph of named places (see the module docstring)."""

    Config = PlaceGraphConfig
    priors = ("teach",)

    def __init__(self, robot: RobotSpec, config: PlaceGraphConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        if robot.camera is None:
            raise ConfigError("method 'place-graph' needs a camera (robot.camera in the scenario)")
        self.rule_config = config.rule()
        self.feature_config = FeatureConfig(kind="sift", n_features=int(config.n_features))
        self.extractor = FeatureExtractor(self.feature_config, camera_model(robot.camera))
        self.graph: TeachGraph | None = None

    # -- setup ----------------------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        runs = prior.extras.get("teach_runs")
        if not runs:
            raise ConfigError("method 'place-graph' needs a teach prior (prior: {kind: teach, ...})")
        self.graph = build_teach_graph(list(runs), NamedPlaces())
        self.features = [teach_features(r, self.feature_config) for r in self.graph.runs]
        if start.place is not None:
            self.node = self.graph.node_of(start.place)
        elif start.pose is not None:
            self.node = self.graph.topomap.nearest_node(start.pose[:2])
        else:
            raise ConfigError("method 'place-graph' starts at a named place (start.place)")
        self._cmd = Command()
        self._lost_events = 0
        self._recoveries = 0
        self._t = 0.0
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        assert self.graph is not None
        self._status = NavStatus.running()
        self._task_lost, self._task_recoveries = 0, 0
        if goal.name is None:
            raise UnknownPlace("method 'place-graph' goes to named places only")
        self.goal_node = self.graph.node_of(goal.name)
        self._plan(self.node)

    def _plan(self, from_node: str) -> None:
        assert self.graph is not None
        tm = self.graph.topomap
        try:
            route = plan_route(tm, from_node, self.goal_node, cost="time", heuristic=False)
        except NoRoute as err:
            self._status = NavStatus.failed(f"no_route: {err}")
            self.legs: list[_Leg] = []
            return
        self.legs = [self._leg(a, b) for a, b in zip(route.nodes[:-1], route.nodes[1:])]
        self.leg_i = 0
        self.pos = 0
        self.phase = "orient"
        self._lost_since: float | None = None
        self._search: list[tuple[int, int, int]] = []  # (leg-or--1, run, frame) candidates while LOST
        self._advanced_at = self._t
        if not self.legs:
            self._status = NavStatus.succeeded()

    def _leg(self, u: str, v: str) -> _Leg:
        assert self.graph is not None
        run, frames, rev = self.graph.frames(u, v)
        odom = self.graph.runs[run].odom[frames]
        s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(odom[:, :2], axis=0).T))]
        th = np.unwrap(odom[:, 2])
        ahead = np.empty(len(frames), dtype=np.int64)
        cfg = self.config
        for i in range(len(frames)):
            j = int(np.searchsorted(s, s[i] + cfg.lookahead))
            j = min(j, len(frames) - 1)
            turned = np.flatnonzero(np.abs(th[i : j + 1] - th[i]) > cfg.lookahead_turn)
            if turned.size:
                j = i + max(int(turned[0]) - 1, 0)
            ahead[i] = max(j, i)
        return _Leg(u, v, run, frames, math.pi if rev else 0.0, ahead)

    # -- the loop -------------------------------------------------------------------------
    def _taught(self, run: int, frame: int) -> Features:
        return self.features[run][int(frame)]

    def step(self, obs: Observation) -> Command:
        self._t = float(obs.t)
        if self._status.done or not self.legs:
            return Command()
        if obs.image is None:
            return self._cmd  # between images: hold the last command
        live = self.extractor(obs.image)
        if self._status.state.value == "lost":
            self._cmd = self._recover(live)
        else:
            self._cmd = self._follow(live)
        if not self._status.done and self._t - self._advanced_at > self.config.stuck_s:
            self._status = NavStatus.failed(f"stuck: the carrot has not advanced in {self.config.stuck_s:.0f} s")
            self._cmd = Command()
        return self._cmd

    def _rule(self, live: Features, leg: _Leg, pos: int) -> RuleOutput:
        return control_rule(live, self._taught(leg.run, leg.frames[pos]), self.rule_config, leg.offset)

    def _follow(self, live: Features) -> Command:
        cfg = self.config
        leg = self.legs[self.leg_i]
        out = self._rule(live, leg, self.pos)
        self._last = out
        if out.decision == LOST:
            return self._enter_lost()
        if self.phase == "orient":
            if abs(out.rotation) > cfg.align_tolerance:
                return Command(0.0, self._turn(out.rotation))
            self.phase = "follow"
        for _ in range(int(cfg.max_advance)):
            passed = out.confidence >= cfg.k_conf and math.cos(out.direction - out.rotation) < 0.0
            if out.decision != ADVANCE and not passed:
                break
            if self.pos >= len(leg.frames) - 1:
                return self._arrive()
            self.pos += 1
            self._advanced_at = self._t
            out = self._rule(live, leg, self.pos)
            self._last = out
            if out.decision == LOST:
                return self._enter_lost()
        j = int(leg.ahead[self.pos])
        steer = out if j == self.pos else self._rule(live, leg, j)
        if steer.decision == LOST:
            steer = out
        if abs(steer.rotation) > cfg.rotate_first:
            return Command(0.0, self._turn(steer.rotation))
        phi = steer.direction
        v = cfg.max_speed * max(math.cos(phi), 0.0) if j > self.pos else cfg.max_speed * 0.5 * max(math.cos(phi), 0.0)
        w = cfg.k_turn * steer.rotation + cfg.k_direction * v * math.sin(phi)
        return Command(float(v), self._clip(w))

    def _turn(self, r: float) -> float:
        return self._clip(self.config.k_turn * r if abs(r) > 0.05 else math.copysign(0.06, r))

    def _clip(self, w: float) -> float:
        m = self.config.max_angular_speed
        return float(min(max(w, -m), m))

    def _arrive(self) -> Command:
        leg = self.legs[self.leg_i]
        self.node = leg.target
        if self.leg_i + 1 >= len(self.legs):
            self._status = NavStatus.succeeded()
            return Command()
        self.leg_i += 1
        self.pos = 0
        self.phase = "orient"
        return Command()

    # -- LOST and recovery ----------------------------------------------------------------
    def _enter_lost(self) -> Command:
        self._status = NavStatus.lost("LOST: the taught frame is not recognised")
        self._lost_events += 1
        self._task_lost += 1
        self._lost_since = self._t
        self._search = self._candidates()
        self._search_best: tuple[int, int, int, int] | None = None
        return Command()

    def _candidates(self) -> list[tuple[int, int, int]]:
        """``(leg index or -1, run, frame)`` to try: near the carrot, the whole edge, then the neighbouring edges."""
        assert self.graph is not None
        leg = self.legs[self.leg_i]
        n = len(leg.frames)
        near = [p for p in range(self.pos - 5, self.pos + 16) if 0 <= p < n]
        rest = [p for p in range(0, n, 2) if p not in near]
        out = [(self.leg_i, leg.run, int(leg.frames[p])) for p in near + rest]
        tm = self.graph.topomap
        seen = {frozenset((leg.source, leg.target))}
        for node in (leg.source, leg.target):
            for other in tm.neighbors(node):
                key = frozenset((node, other))
                if key in seen:
                    continue
                seen.add(key)
                run, frames, _ = self.graph.frames(node, other)
                out += [(-1, run, int(f)) for f in frames[::3]]
        return out

    def _recover(self, live: Features) -> Command:
        cfg = self.config
        if self._lost_since is not None and self._t - self._lost_since > cfg.lost_timeout_s:
            self._status = NavStatus.failed(f"lost: no taught frame recognised in {cfg.lost_timeout_s:.0f} s")
            return Command()
        if not self._search:
            self._search = self._candidates()  # another sweep (the view may have come back)
        batch, self._search = self._search[: cfg.search_per_image], self._search[cfg.search_per_image :]
        best = None
        for leg_i, run, frame in batch:
            n = len(match(live, self._taught(run, frame), ratio=cfg.ratio))
            if n > cfg.k_advance and (best is None or n > best[0]):
                best = (n, leg_i, run, frame)
        if best is None:
            return Command()
        _, leg_i, run, frame = best
        self._resume(leg_i, run, frame)
        return Command()

    def _resume(self, leg_i: int, run: int, frame: int) -> None:
        assert self.graph is not None
        self._recoveries += 1
        self._task_recoveries += 1
        self._status = NavStatus.running()
        self._lost_since = None
        self._advanced_at = self._t
        if leg_i >= 0:
            leg = self.legs[leg_i]
            self.pos = int(np.flatnonzero(leg.frames == frame)[0])
            self.phase = "orient"
            return
        # On a neighbouring edge: take it towards whichever end leads on to the goal sooner.
        tm = self.graph.topomap
        for e in tm.edges:
            if int(e.attrs["run"]) == run and int(e.attrs["first"]) <= frame <= int(e.attrs["last"]):
                break
        else:  # pragma: no cover - candidates come from edges
            return
        best = None
        for a, b in ((e.source, e.target), (e.target, e.source)):
            try:
                cost = plan_route(tm, b, self.goal_node, cost="time", heuristic=False).cost
            except NoRoute:
                continue
            if best is None or cost < best[0]:
                best = (cost, a, b)
        if best is None:
            return
        _, a, b = best
        leg = self._leg(a, b)
        self._plan(b)
        self.legs = [leg] + self.legs
        self.leg_i = 0
        self.pos = int(np.flatnonzero(leg.frames == frame)[0])
        self.phase = "orient"
        self._status = NavStatus.running()

    # -- reporting ------------------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        if self.graph is None or not self.legs:
            return None
        leg = self.legs[min(self.leg_i, len(self.legs) - 1)]
        return self.graph.runs[leg.run].odom[leg.frames[min(self.pos, len(leg.frames) - 1)]].copy()

    def figures(self) -> dict[str, float]:
        return {"lost_events": float(self._task_lost), "recoveries": float(self._task_recoveries)}

    def trace(self) -> dict[str, float]:
        if not self.legs:
            return {}
        leg = self.legs[min(self.leg_i, len(self.legs) - 1)]
        last = getattr(self, "_last", None)
        out = {
            "leg": float(self.leg_i),
            "teach_run": float(leg.run),
            "teach_frame": float(leg.frames[min(self.pos, len(leg.frames) - 1)]),
            "edge_first": float(leg.frames.min()),
            "edge_last": float(leg.frames.max()),
            "lost": float(self._status.state.value == "lost"),
        }
        if last is not None:
            out.update(
                nmatches=float(last.nmatches), vote_share=float(last.vote_share), confidence=float(last.confidence)
            )
        return out

    def telemetry(self) -> dict[str, Any]:
        if self.graph is None:
            return {}
        return {"path": self.graph.runs[0].odom[:, :2]}


__all__ = ["PlaceGraphConfig", "PlaceGraphNavigator", "teach_features"]
