"""The ``image-mcl`` method: visual topological navigation with image-based Monte Carlo localization.

The prior is one teach run (``Prior.extras["teach_runs"]``). On reset the
navigator builds the visual topological map (:func:`toponav.localization.visual_map.build_visual_map`:
a node every 2 m of odometry, look-alike neighbours merged up to 6 m apart,
each node holding its images; built once per run and process) and starts
the image MCL (:class:`toponav.localization.image_mcl.ImageMCL`): around the
named start place or the start pose, or over the whole map when the start
is unknown (``start: {known: false}``).

For a goal it plans over the nodes (Dijkstra, :func:`toponav.planning.route.plan_route`)
on a directed copy of the graph: an edge costs its length the way the
teacher drove it and ``reverse_cost`` times that against it (a front camera
driving the other way sees nothing it was taught). The route's edges, in
the direction of travel, make one path in the ``map`` frame that the robot
follows with pure pursuit from the image-MCL estimate (the "odometry
between nodes" of the paper, corrected by every image); where the lidar
sees the follower's arc blocked, the dynamic window (:mod:`toponav.control.dwa`,
the metric method's) picks the closest clear arc, the paper's local planner;
blocked for a second (a door the estimate is off-centre in), it aims at the
middle of the gap ahead (:func:`gap_centre`). A route node is
**reached** when the view's similarity to the node's key image exceeds
``reach_similarity`` (0.8, the paper's) with the estimate within
``reach_radius`` of it, or when the estimate comes within ``pass_radius``; the
goal node reached is SUCCEEDED. Until the filter is sure of itself (its ``tracking`` verdict:
a tight cluster whose images match the view) the robot turns on the spot
to look around, at the start and whenever the filter says ``lost``. The estimate not moving for ``stuck_s``
fails the task (``stuck``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from toponav.control.dwa import DWAConfig, DynamicWindow
from toponav.control.follower import PurePursuit, PurePursuitConfig
from toponav.core.errors import ConfigError, NoRoute
from toponav.core.se2 import inverse, transform_points
from toponav.core.types import Command, NavState, NavStatus, Observation, RobotSpec
from toponav.localization.confidence import LocalizerState
from toponav.localization.image_mcl import ImageMCL, ImageMCLConfig
from toponav.localization.visual_map import VisualMap, VisualMapConfig, build_visual_map, feature_config
from toponav.navigation.base import Goal, Navigator, Prior, StartHint, StuckWatchdog, register_navigator
from toponav.planning.route import plan_route
from toponav.topology.graph import TopoMap
from toponav.vision.camera_model import camera_model
from toponav.vision.features import FeatureExtractor


@dataclass(frozen=True)
class ImageMCLNavConfig:
    """Parameters of the ``image-mcl`` method (defaults: the paper's where it gives them).

    Parameters
    ----------
    spacing, merge_within, merge_similarity, image_every, n_features
        The map (:class:`~toponav.localization.visual_map.VisualMapConfig`): a node every 2 m,
        merged neighbours at most 6 m apart, merged above similarity 0.8, an image every 0.5 m.
    particles, top_k, kernel, sigma_xy, inject_ratio
        The filter (:class:`~toponav.localization.image_mcl.ImageMCLConfig`).
    start_std
        Standard deviations ``(x, y)`` [m] of the belief around a named start place (any heading).
    reach_similarity
        A node is reached when the view is more similar than this to its key image ...
    reach_radius
        ... and the estimate is within this distance [m] of it.
    pass_radius
        A node is reached anyway when the estimate comes this close [m].
    reverse_cost
        Cost factor of an edge driven against the teach direction.
    max_speed, max_angular_speed, lookahead
        Pure pursuit on the route path.
    stuck_s
        The estimate not moving 0.25 m for this long [s] fails the task.
    settle_turn_rate, settle_max_s
        Before the first route is planned, and whenever the filter's own verdict is ``lost``, the robot
        turns on the spot at this rate [rad/s] until the filter is ``tracking``, for at most this long [s].
    """

    spacing: float = 2.0
    merge_within: float = 6.0
    merge_similarity: float = 0.8
    image_every: float = 0.5
    n_features: int = 500
    particles: int = 1000
    top_k: int = 5
    kernel: str = "gaussian"
    sigma_xy: float = 0.5
    inject_ratio: float = 0.05
    start_std: tuple[float, float] = (0.3, 0.3)
    reach_similarity: float = 0.8
    reach_radius: float = 0.5
    pass_radius: float = 0.3
    reverse_cost: float = 3.0
    max_speed: float = 0.4
    max_angular_speed: float = 1.0
    lookahead: float = 0.6
    stuck_s: float = 60.0
    settle_turn_rate: float = 0.5
    settle_max_s: float = 40.0

    def __post_init__(self) -> None:
        self.map_config()
        self.filter_config()
        for name in ("reach_radius", "pass_radius", "max_speed", "max_angular_speed", "lookahead", "stuck_s"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        if not 0.0 < self.reach_similarity <= 1.0:
            raise ConfigError(f"reach_similarity must be in (0, 1], got {self.reach_similarity!r}")
        if not self.reverse_cost >= 1.0:
            raise ConfigError(f"reverse_cost must be >= 1, got {self.reverse_cost!r}")

    def map_config(self) -> VisualMapConfig:
        return VisualMapConfig(spacing=self.spacing, merge_within=self.merge_within,
                               merge_similarity=self.merge_similarity, image_every=self.image_every,
                               n_features=int(self.n_features))  # fmt: skip

    def filter_config(self) -> ImageMCLConfig:
        return ImageMCLConfig(particles=int(self.particles), top_k=int(self.top_k), kernel=self.kernel,
                              sigma_xy=self.sigma_xy, inject_ratio=self.inject_ratio)  # fmt: skip


_MAP_CACHE: dict[tuple, tuple[Any, VisualMap]] = {}


def visual_map_for(run, config: VisualMapConfig) -> VisualMap:
    """The visual map of a teach run under ``config``, built once per process (and kept for four runs)."""
    key = (id(run), config)
    got = _MAP_CACHE.get(key)
    if got is None or got[0] is not run:  # the run itself is kept, so its id is not reused meanwhile
        got = (run, build_visual_map(run, np.random.default_rng(0), config))
        if len(_MAP_CACHE) >= 4:
            _MAP_CACHE.pop(next(iter(_MAP_CACHE)))
        _MAP_CACHE[key] = got
    return got[1]


def gap_centre(points_base: np.ndarray, target_base: np.ndarray, ahead: tuple[float, float] = (0.1, 1.2),
               half_width: float = 1.0) -> np.ndarray:  # fmt: skip
    """``target_base`` moved sideways to the middle of the gap the scan ``points_base`` ``(M, 2)`` leave ahead.

    The gap is bounded by the nearest points left and right of the robot's
    axis between ``ahead`` [m] in front of it and within ``half_width`` [m]
    of it; the target keeps its distance ahead (at least 0.5 m). Without
    points on both sides the target is returned unchanged.
    """
    p = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(target_base, dtype=np.float64)[:2]
    p = p[np.all(np.isfinite(p), axis=1)]
    near = p[(p[:, 0] > ahead[0]) & (p[:, 0] < ahead[1]) & (np.abs(p[:, 1]) < half_width)]
    left, right = near[near[:, 1] > 0, 1], near[near[:, 1] < 0, 1]
    if left.size == 0 or right.size == 0:
        return t
    return np.array([max(float(t[0]), 0.5), 0.5 * (float(left.min()) + float(right.max()))])


def directed_graph(tm: TopoMap, reverse_cost: float) -> TopoMap:
    """A directed copy of ``tm``: each edge the way it was taught at its length, and back at ``reverse_cost`` x."""
    out = TopoMap(directed=True, frame=tm.frame)
    for n in tm.nodes:
        out.add_node(n.id, n.pose, name=n.name, kind=n.kind)
    for e in tm.edges:
        out.add_edge(e.source, e.target, length=e.length, cost=e.length, path=e.path)
        if not out.has_edge(e.target, e.source):
            out.add_edge(e.target, e.source, length=e.length, cost=e.length * reverse_cost, path=e.path[::-1].copy())
    return out


@register_navigator("image-mcl")
class ImageMCLNavigator(Navigator):
    """Image MCL on a visual topological map, node to node (see the module docstring)."""

    Config = ImageMCLNavConfig
    priors = ("teach",)

    def __init__(self, robot: RobotSpec, config: ImageMCLNavConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        if robot.camera is None:
            raise ConfigError("method 'image-mcl' needs a camera (robot.camera in the scenario)")
        self.extractor = FeatureExtractor(feature_config(config.map_config()), camera_model(robot.camera))
        self.map: VisualMap | None = None
        self.pf: ImageMCL | None = None
        self._dwa = DynamicWindow(DWAConfig(clear_time=0.5, squeeze_margin=0.03), robot)
        self._last_cmd = Command()
        self._blocked_since: float | None = None

    # -- setup --------------------------------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        runs = prior.extras.get("teach_runs")
        if not runs:
            raise ConfigError("method 'image-mcl' needs a teach prior (prior: {kind: teach, ...})")
        if len(runs) > 1:
            raise ConfigError(f"method 'image-mcl' maps one teach run, the prior has {len(runs)}")
        self.map = visual_map_for(runs[0], self.config.map_config())
        self.graph = directed_graph(self.map.topomap, self.config.reverse_cost)
        self.pf = ImageMCL(self.map, self.config.filter_config(), self.rng)
        tm = self.map.topomap
        if start.pose is None:  # start: {known: false}
            self.pf.init_global()
        elif start.place is not None and self.map.place_nodes(start.place):
            # At a named place: around each of its visits' nodes; the heading is the images' to find (the map
            # frame is the teach odometry, whose axes the user's start heading does not name).
            xy = np.array([tm.node(n).xy for n in self.map.place_nodes(start.place)])
            self.pf.init_place(xy, self.config.start_std[:2])
        else:
            self.pf.init_pose(start.pose, start.std)
        self._t = 0.0
        self._similarity = float("nan")
        self.watchdog = StuckWatchdog(self.config.stuck_s)
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        assert self.map is not None
        self._status = NavStatus.running()
        self.watchdog.reset()
        tm = self.map.topomap
        if goal.name is not None and self.map.place_nodes(goal.name):
            self.goal_nodes = self.map.place_nodes(goal.name)
        else:
            self.goal_nodes = [tm.nearest_node(np.asarray(goal.position, dtype=np.float64)[:2])]
        self.route: list[str] = []
        self.path: np.ndarray | None = None
        self._planned = False
        self._settle_since: float | None = None
        self._nodes_reached = 0

    def _plan(self) -> None:
        assert self.pf is not None and self.map is not None
        est = self.pf.estimate()
        start = self.graph.nearest_node(est[:2])
        best, last = None, None
        for g in self.goal_nodes:  # the cheapest of the goal's visits
            try:
                r = plan_route(self.graph, start, g, cost="cost", heuristic=False)
            except NoRoute as err:
                last = err
                continue
            if best is None or r.cost < best.cost:
                best = r
        if best is None:
            self._status = NavStatus.failed(f"no_route: {last}")
            return
        route = best
        self.route = list(route.nodes)
        pts = [self.graph.node(self.route[0]).xy[None, :]]
        for a, b in zip(self.route[:-1], self.route[1:]):
            pts.append(self.graph.edge(a, b).path[1:])
        self.path = np.concatenate(pts)
        self.next_i = 1 if len(self.route) > 1 else 0
        self.pp = PurePursuit(
            PurePursuitConfig(
                lookahead=self.config.lookahead,
                goal_tolerance=self.config.pass_radius,
                max_speed=min(self.config.max_speed, self.robot.max_speed),
                max_angular_speed=self.config.max_angular_speed,
                slow_radius=0.8,
                rotate_in_place_angle=0.7,
            )
        )
        self._planned = True

    # -- the loop ---------------------------------------------------------------------------------------
    def _reached(self, node_id: str, est: np.ndarray, features) -> bool:
        assert self.map is not None
        xy = self.graph.node(node_id).xy
        d = float(np.hypot(*(est[:2] - xy)))
        if d <= self.config.pass_radius:
            return True
        if d <= self.config.reach_radius and features is not None:
            self._similarity = self.map.database.similarity(features, self.map.key_image(node_id), self.pf.sensor.rng)
            return self._similarity > self.config.reach_similarity
        return False

    def step(self, obs: Observation) -> Command:
        assert self.pf is not None
        self._t = obs.t
        if self._status.state is not NavState.RUNNING:
            return Command()
        features = self.extractor(obs.image) if obs.image is not None else None
        self.pf.update(obs.odom, features)
        est = self.pf.estimate()
        if self.pf.state is LocalizerState.LOST and self._planned:
            self._planned, self._settle_since = False, obs.t
        if not self._planned:
            if self._settle_since is None:
                self._settle_since = obs.t
            if self.pf.state is not LocalizerState.TRACKING and obs.t - self._settle_since < self.config.settle_max_s:
                self.watchdog.reset()
                return Command(0.0, self.config.settle_turn_rate)
            self._settle_since = None
            self._plan()
            if self._status.state is not NavState.RUNNING:
                return Command()
        assert self.path is not None
        while self.next_i < len(self.route) and self._reached(self.route[self.next_i], est, features):
            self.next_i += 1
            self._nodes_reached += 1
        if self.next_i >= len(self.route) or (len(self.route) == 1 and self._reached(self.route[0], est, features)):
            self._status = NavStatus.succeeded()
            return Command()
        if self.watchdog.stuck(obs.t, est):
            self._status = NavStatus.failed(self.watchdog.reason())
            return Command()
        preferred, reached, carrot = self.pp.compute(est, self.path)
        if reached:
            self._status = NavStatus.succeeded()
            return Command()
        if obs.scan is None:
            return preferred
        # the local planner: the follower's command where its arc is clear, else the best clear one
        carrot_base = transform_points(inverse(est), np.asarray(carrot, dtype=np.float64)[None, :])[0]
        points = obs.scan.points_base()
        if self._blocked_since is not None and obs.t - self._blocked_since >= 1.0:
            # blocked in a gap the estimate is off-centre in (a door): aim at the middle of the gap ahead
            carrot_base = gap_centre(points, carrot_base)
        cmd = self._dwa.compute(self._last_cmd.v, self._last_cmd.w, carrot_base, points, preferred)
        if cmd.v < 0.02:
            self._blocked_since = obs.t if self._blocked_since is None else self._blocked_since
        else:
            self._blocked_since = None
        self._last_cmd = cmd
        return cmd

    # -- read-out -----------------------------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self.pf is None else self.pf.estimate()

    def localizer_state(self) -> str | None:
        return None if self.pf is None else str(self.pf.state)

    def telemetry(self) -> dict[str, Any]:
        if self.pf is None:
            return {}
        return {"particles": np.asarray(self.pf.particles).copy(), "path": self.path}

    def figures(self) -> dict[str, float]:
        if self.map is None:
            return {}
        return {
            "nodes": float(len(self.map.topomap)),
            "nodes_before_merge": float(self.map.topomap.attrs.get("nodes_before_merge", len(self.map.topomap))),
            "route_nodes": float(len(self.route)),
            "nodes_reached": float(self._nodes_reached),
        }

    def trace(self) -> dict[str, float]:
        if self.pf is None:
            return {}
        return {"spread": float(self.pf.spread), "similarity": float(self._similarity)}


__all__ = ["ImageMCLNavConfig", "ImageMCLNavigator", "directed_graph", "gap_centre", "visual_map_for"]
