"""The ``topometric`` method: navigation on a floor plan's topometric map.

Algorithm 2 of cognitive navigation using a floor plan, with a laser:

- **Hybrid state**: the previous node of the route and the robot's pose
  relative to it, carried by odometry between nodes. Inside a node's radius
  the pose is corrected by correlative scan matching against the plan
  (:class:`~toponav.localization.scan_match.ScanMatcher`), on the evidence
  of the last few scans stacked by odometry, and only when enough of the
  points agree with the plan's walls (furniture and cubicles the plan lacks
  do not count against a match, and do not pull it).
- **Planning**, on three levels: the logical route (Dijkstra over the
  topometric map's nodes, :func:`~toponav.planning.route.plan_route`); the
  regional nominal path (the route's direction guide points,
  :mod:`toponav.planning.regional`); the local level: the region exit
  points of the current scan (Algorithm 3) and the best of them for the
  next guide point by direction cost (Algorithm 4,
  :mod:`toponav.planning.exits`).
- **Local motion**: the dynamic window toward the chosen exit (or toward the
  next guide point when no exit fits its direction, and toward the goal on
  the final approach), which keeps the motion collision free among
  obstacles the plan lacks; a robot wedged where no forward arc is
  admissible (a door jamb met at an angle) backs up a little first.

The topometric map is built from the plan grid in :meth:`reset`
(:func:`~toponav.topology.build_floorplan.build_floorplan_topomap`), or
loaded from ``prior.extras["topomap_path"]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.control.dwa import DWAConfig, DynamicWindow
from toponav.core.config import nested_config
from toponav.core.errors import ConfigError, NoRoute
from toponav.core.se2 import compose, distance, inverse, near, relative, transform_points, wrap_angle
from toponav.core.types import Command, NavState, NavStatus, Observation, RobotSpec
from toponav.localization.confidence import ConfidenceMonitor, LocalizerState, scan_fit
from toponav.localization.global_match import GlobalMatcher, KeyframeEvidence
from toponav.localization.scan_match import ScanEvidence, ScanMatcher, ScanMatcherConfig, scan_points_base
from toponav.localization.wall_heading import WallHeadingConfig, plan_wall_direction, scan_heading_offset
from toponav.navigation.base import Goal, Navigator, Prior, StartHint, StuckWatchdog, register_navigator
from toponav.planning.exits import ExitConfig, ExitPoint, detect_exits, exit_costs
from toponav.planning.local_map import LocalMapConfig, ObstacleMemory, carrot, plan_detour
from toponav.planning.regional import GuideTracker, RegionalPath, regional_path
from toponav.planning.route import plan_route
from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap
from toponav.topology.graph import TopoMap


@dataclass(frozen=True)
class TopometricConfig:
    """Parameters of the ``topometric`` method (the paper's where it gives them).

    Parameters
    ----------
    node_radius
        Radius ``r`` [m] of a node's region, where scan matching corrects the
        pose (3.5 m in the paper).
    guide_spacing
        Distance [m] between direction guide points (1 m in the paper).
    guide_lookahead
        The next guide point is the first at least this far [m] ahead of the robot on the route.
    evidence_scans
        Scans stacked (by odometry) into one match: the evidence accumulated
        over a sequence of observations within the node radius.
    evidence_period_s
        Time [s] between two scans added to the evidence.
    match_period_s
        Time [s] between two matches inside a node region.
    match_between_nodes
        Also match between nodes (the paper relies on SLAM / odometry there).
    match_kinds
        Node kinds whose region corrects the pose: the junctions and the
        nodes on corridors, where the plan's walls are what the laser sees;
        not rooms and places inside them, whose furniture the plan lacks.
    max_exit_cost
        An exit whose Algorithm-4 cost [rad] exceeds this is not taken; the
        robot heads for the next guide point instead.
    min_exit_distance
        Exits closer than this [m] are passed already and not targeted.
    max_exit_distance
        An exit farther than this [m] is approached through a point this far along the line to it.
    final_approach
        Within this distance [m] of the goal the robot heads for it directly.
    goal_tolerance
        Distance [m] at which the goal counts as reached.
    max_speed
        Cruise speed [m/s]; None takes the robot's limit.
    recovery_after_s
        When the robot has made no progress along the route for this long
        [s] (exits leading it around in a cluttered spot), it heads for the
        next guide point directly until it has gained ``recovery_gain`` [m].
    recovery_gain
        See ``recovery_after_s``.
    visit_cell, visit_full_s, visit_weight
        In recovery, an exit's cost grows by up to ``visit_weight`` [rad]
        with the time the robot has already spent (for this goal) in the
        ``visit_cell`` [m] square around the exit, at full weight after
        ``visit_full_s`` [s]: a robot that cannot follow the route tries the
        ways it has not tried rather than going back and forth between two.
    stuck_timeout_s
        The task fails with ``stuck`` when the estimate has not moved 0.25 m for this long [s].
    backoff_after_s, backoff_s, backoff_speed, max_backoffs
        A robot wedged against a door jamb or a corner finds no admissible
        forward arc, and the dynamic window does not reverse: when the
        estimate has not moved 0.1 m for ``backoff_after_s`` [s], the robot
        backs straight up at ``backoff_speed`` [m/s] for ``backoff_s`` [s]
        (along the way it came, and only while the scan shows nothing
        behind it), at most ``max_backoffs`` times per goal.
    detour
        Plan round what blocks the way on a memory of the scans
        (:mod:`toponav.planning.local_map`: the local SLAM map of the
        paper's Algorithm 2, here a log-odds grid in the odometry frame)
        when the robot makes no progress along the route
        (``recovery_after_s``) or has stood still for ``detour_after_s``
        [s]: to the guide point ahead (within ``local_map.window``) of least
        path cost plus route length left, replanned every
        ``detour_period_s`` [s], followed through the point ``detour_carrot``
        [m] along the path, until the robot has gained ``detour_gain`` [m]
        along the route or ``detour_max_s`` [s] have passed. Without it the
        exits led into 0.9 m cubicle openings with a desk behind them.
    recover_after_failure, relocalize
        When a task ended without the navigator reaching its goal (its own
        ``stuck``, or a collision or time-out the runner ended it with), the
        next task starts with a recovery: one wider scan match wherever the
        robot is (``relocalize``: the matcher's settings for it, accepted
        only on a strong gain), a back-off when the scan behind is clear,
        the route replanned from the corrected estimate, and a detour
        planned at once. Before, a robot left wedged or 1-7 m off failed
        every later task of its route as well.
    lost_inlier_fraction, lost_matches
        The navigator counts itself lost when ``lost_matches`` matches in a
        row inside node regions find less than ``lost_inlier_fraction`` of
        the points on the plan's walls at the estimate; it then
        re-localizes and replans as after a failure (without backing off).
    global_recovery
        After a failed task, first match the keyframes of the last metres over the whole plan
        (:class:`~toponav.localization.global_match.GlobalMatcher`) and take a unique match that
        puts the robot elsewhere; then the wide local match. The same check runs once when the
        estimate reaches a goal: a unique match more than ``arrival_shift`` [m] away moves the
        estimate (the hybrid state believed it had arrived 1-2 m off) and the robot goes on. And
        while the hybrid state is not ``tracking``, every ``unsure_period_s`` [s].
    state_spread0, state_drift
        The hybrid state's spread for its ``tracking`` / ``uncertain`` / ``lost`` state (the
        thresholds of :class:`~toponav.localization.confidence.ConfidenceConfig`): ``state_spread0``
        [m] plus ``state_drift`` times the distance [m] driven since the last accepted scan match.
    wall_heading_correction
        Between matches, correct the heading by the directions of the
        straight runs in the scan against the plan's wall direction (modulo
        90 deg; see :mod:`toponav.localization.wall_heading`), on every scan
        added to the evidence. Off by itself where the plan keeps to no wall
        direction. Not in the paper (it carries the pose on SLAM or
        odometry between nodes): in open space odometry's heading error
        grew to 0.2-0.45 rad and the estimate 5-7 m off.
    exits, scan_match, wall_heading, dwa
        Settings of the exit detector, the scan matcher, the heading correction and the dynamic
        window (whose preferred command passes through with 0.12 m of
        clearance, and 0.02 m safety margin, so that the robot goes through
        doors on its way to an exit).
    """

    node_radius: float = 3.5
    guide_spacing: float = 1.0
    guide_lookahead: float = 1.0
    evidence_scans: int = 5
    evidence_period_s: float = 0.2
    match_period_s: float = 0.5
    match_between_nodes: bool = False
    match_kinds: tuple[str, ...] = ("junction", "subnode", "branch", "end")
    max_exit_cost: float = 1.2
    min_exit_distance: float = 0.6
    max_exit_distance: float = 4.0
    final_approach: float = 1.5
    goal_tolerance: float = 0.2
    max_speed: float | None = None
    recovery_after_s: float = 8.0
    recovery_gain: float = 1.5
    visit_cell: float = 1.0
    visit_full_s: float = 10.0
    visit_weight: float = 3.14
    stuck_timeout_s: float = 20.0
    backoff_after_s: float = 5.0
    backoff_s: float = 1.5
    backoff_speed: float = 0.15
    max_backoffs: int = 3
    detour: bool = True
    detour_after_s: float = 3.0
    detour_period_s: float = 1.0
    detour_carrot: float = 1.5
    detour_gain: float = 3.0
    detour_max_s: float = 60.0
    recover_after_failure: bool = True
    lost_inlier_fraction: float = 0.15
    lost_matches: int = 10
    state_spread0: float = 0.1
    state_drift: float = 0.05
    global_recovery: bool = True
    arrival_shift: float = 0.3
    unsure_period_s: float = 5.0
    relocalize: ScanMatcherConfig = ScanMatcherConfig(
        search_xy=1.5,
        search_theta=0.35,
        max_correction_xy=1.5,
        max_correction_theta=0.35,
        min_gain=8.0,
        min_inlier_fraction=0.5,
    )
    wall_heading_correction: bool = True
    exits: ExitConfig = ExitConfig()
    scan_match: ScanMatcherConfig = ScanMatcherConfig()
    wall_heading: WallHeadingConfig = WallHeadingConfig()
    local_map: LocalMapConfig = LocalMapConfig()
    dwa: DWAConfig = DWAConfig(pass_through_clearance=0.12, safety_margin=0.02)

    def __post_init__(self) -> None:
        for name in (
            "node_radius", "guide_spacing", "guide_lookahead", "evidence_period_s", "match_period_s",
            "max_exit_cost", "max_exit_distance", "final_approach", "goal_tolerance", "stuck_timeout_s",
            "recovery_after_s", "recovery_gain", "visit_cell", "visit_full_s", "backoff_after_s", "backoff_s",
            "backoff_speed", "detour_after_s", "detour_period_s", "detour_carrot", "detour_gain", "detour_max_s",
            "state_spread0", "arrival_shift", "unsure_period_s",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        if not (isinstance(self.state_drift, int | float) and 0 <= self.state_drift < math.inf):
            raise ConfigError(f"state_drift must be >= 0, got {self.state_drift!r}")
        if not self.min_exit_distance >= 0:
            raise ConfigError(f"min_exit_distance must be >= 0, got {self.min_exit_distance!r}")
        if not (isinstance(self.visit_weight, int | float) and self.visit_weight >= 0):
            raise ConfigError(f"visit_weight must be >= 0, got {self.visit_weight!r}")
        if not (isinstance(self.max_backoffs, int) and self.max_backoffs >= 0):
            raise ConfigError(f"max_backoffs must be an integer >= 0, got {self.max_backoffs!r}")
        if not 0.0 <= self.lost_inlier_fraction <= 1.0:
            raise ConfigError(f"lost_inlier_fraction must be in [0, 1], got {self.lost_inlier_fraction!r}")
        if not (isinstance(self.lost_matches, int) and self.lost_matches >= 1):
            raise ConfigError(f"lost_matches must be an integer >= 1, got {self.lost_matches!r}")
        if not (isinstance(self.evidence_scans, int) and self.evidence_scans >= 1):
            raise ConfigError(f"evidence_scans must be an integer >= 1, got {self.evidence_scans!r}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"max_speed must be positive, got {self.max_speed!r}")
        for name, cls in (
            ("exits", ExitConfig), ("scan_match", ScanMatcherConfig), ("relocalize", ScanMatcherConfig),
            ("wall_heading", WallHeadingConfig),
            ("local_map", LocalMapConfig), ("dwa", DWAConfig),
        ):  # fmt: skip
            nested_config(self, name, cls)


def visit_cell(xy, cell: float) -> tuple[int, int]:
    """The ``cell`` [m] square of the map frame that holds ``xy``."""
    return int(math.floor(float(xy[0]) / cell)), int(math.floor(float(xy[1]) / cell))


def dwell_penalty(points_xy, visits: dict, cell: float, weight: float, full_s: float) -> np.ndarray:
    """``(K,)`` added exit cost [rad]: ``weight`` times the time spent in each point's cell over ``full_s``, at most 1.

    ``visits`` maps :func:`visit_cell` squares to the seconds the robot has spent in them.
    """
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    dwell = np.array([visits.get(visit_cell(p, cell), 0.0) for p in pts], dtype=np.float64)
    return weight * np.minimum(1.0, dwell / full_s)


def load_or_build_topomap(prior: Prior, robot: RobotSpec, config: TopometricConfig) -> TopoMap:
    """The prior's topometric map: loaded from ``extras["topomap_path"]`` or built from its grid."""
    path = prior.extras.get("topomap_path")
    if path is not None:
        return TopoMap.load(path)
    if prior.grid is None:
        raise ConfigError("method 'topometric' needs a floor plan grid (prior.map) or a prior.topomap")
    cfg = FloorPlanGraphConfig(
        robot_radius=robot.radius, node_radius=config.node_radius, guide_spacing=config.guide_spacing
    )
    return build_floorplan_topomap(prior.grid, prior.places, cfg)


@register_navigator("topometric")
class TopometricNavigator(Navigator):
    """Hybrid-state localization, route / nominal path / exit-point planning, dynamic window."""

    Config = TopometricConfig
    priors = ("floorplan",)

    def __init__(self, robot: RobotSpec, config: TopometricConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        self._watchdog = StuckWatchdog(config.stuck_timeout_s)
        self._speed = min(config.max_speed or robot.max_speed, robot.max_speed)
        self._dwa = DynamicWindow(config.dwa, robot)
        self.topomap: TopoMap | None = None
        self._matcher: ScanMatcher | None = None
        self._evidence = ScanEvidence(config.evidence_scans, max_range=robot.lidar.max_range * 0.8)
        self._monitor = ConfidenceMonitor()
        self._since_match = 0.0
        self._state_odom: np.ndarray | None = None
        self._keyframes = KeyframeEvidence(max_range=robot.lidar.max_range * 0.8)
        self._global: GlobalMatcher | None = None
        self._last_global = None
        self._last_unsure_t = -math.inf
        self._prior_grid = None
        self._T_map_odom = np.zeros(3)
        self._odom_seen = False
        self._est: np.ndarray | None = None
        self._goal: Goal | None = None
        self._path: RegionalPath | None = None
        self._tracker: GuideTracker | None = None
        self._last_cmd = Command()
        self._target_map: np.ndarray | None = None
        self._exits: list[ExitPoint] = []
        self._prev_node: str | None = None
        self._reset_counters()

    def _reset_counters(self) -> None:
        self._matches = 0
        self._rejected = 0
        self._heading_fixes = 0
        self._detours = 0
        self._detour_plans = 0
        self._detour_fails = 0
        self._detour_steps = 0
        self._recoveries_after_failure = 0
        self._relocalized = 0
        self._global_fixes = 0
        self._unsure_fixes = 0
        self._recover_pending = False
        self._recover_backoff = True
        self._lost_count = 0
        self._lost = 0
        self._end_detour()
        self._exit_steps = 0
        self._guide_steps = 0
        self._last_evidence_t = -np.inf
        self._last_match_t = -np.inf
        self._best_progress = -np.inf
        self._progress_t = 0.0
        self._recovery_until: float | None = None
        self._recoveries = 0
        self._unsticks = 0
        self._backoffs = 0
        self._reset_backoff()

    def _end_detour(self) -> None:
        self._detour_from: float | None = None
        self._detour_t0 = 0.0
        self._detour_plan_t = -np.inf
        self._detour_path: np.ndarray | None = None

    def _reset_backoff(self) -> None:
        self._still_xy: np.ndarray | None = None
        self._still_t = 0.0
        self._backoff_until: float | None = None
        self._goal_backoffs = 0

    # -- lifecycle -----------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        if start.pose is None:
            raise ConfigError("method 'topometric' needs a known start pose (start at a node, as in the paper)")
        self.topomap = load_or_build_topomap(prior, self.robot, self.config)
        self._wall_dir: float | None = None
        self._wide_matcher: ScanMatcher | None = None
        if prior.grid is not None:
            self._matcher = ScanMatcher(prior.grid, self.config.scan_match)
            if self.config.recover_after_failure:
                self._wide_matcher = ScanMatcher(prior.grid, self.config.relocalize)
            if self.config.wall_heading_correction:
                phi, conc = plan_wall_direction(prior.grid)
                if conc >= self.config.wall_heading.min_plan_concentration:
                    self._wall_dir = phi
        self._node_ids = self.topomap.node_ids
        self._node_xy = np.array([self.topomap.node(n).xy for n in self._node_ids]).reshape(-1, 2)
        self._node_r = np.array([self.topomap.node(n).radius or self.config.node_radius for n in self._node_ids])
        self._node_match = np.array([self.topomap.node(n).kind in self.config.match_kinds for n in self._node_ids])
        self._start_pose = np.asarray(start.pose, dtype=np.float64).copy()
        self._plan_bounds = self._map_bounds(prior)
        self._memory: ObstacleMemory | None = None
        self._odom_seen = False
        self._est = self._start_pose.copy()
        self._evidence.clear()
        self._keyframes.clear()
        self._last_global = None
        self._last_unsure_t = -math.inf
        if prior.grid is not self._prior_grid:
            self._global = None
        self._prior_grid = prior.grid
        self._monitor.reset()
        self._since_match = 0.0
        self._state_odom: np.ndarray | None = None
        self._last_cmd = Command()
        self._prev_node = self.topomap.nearest_node(self._est[:2])
        self._reset_counters()
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        assert self.topomap is not None, "reset() first"
        # A task that ended short of its goal (failed, or ended by the runner) leaves the robot wedged
        # or lost: recover first (see ``recover_after_failure``).
        if (
            self.config.recover_after_failure
            and self._goal is not None
            and self._odom_seen
            and self._est is not None
            and (
                self._status.state is NavState.FAILED
                # Ended by the runner (time-out, collision) away from the goal; near it, the runner's success.
                or (self._status.state is NavState.RUNNING and distance(self._est, self._goal.position) > 2.0)
            )
        ):
            self._recover_pending, self._recover_backoff = True, True
            self._recoveries_after_failure += 1
        self._goal = goal
        self._status = NavStatus.running()
        self._arrival_checked = False
        self._watchdog.reset()
        self._best_progress = -np.inf
        self._recovery_until = None
        self._end_detour()
        self._visits: dict[tuple[int, int], float] = {}
        self._last_t: float | None = None
        self._reset_backoff()
        self._plan_route()

    def _plan_route(self) -> None:
        """The route, regional path and tracker from the current estimate to the goal."""
        assert self.topomap is not None and self._goal is not None
        goal = self._goal
        est = self._est if self._est is not None else self._start_pose
        start_id = self.topomap.nearest_node(est[:2])
        places = self.topomap.places
        goal_id = places.get(goal.name) if goal.name else None
        if goal_id is None:
            goal_id = self.topomap.nearest_node(goal.position)
        try:
            route = plan_route(self.topomap, start_id, goal_id, heuristic=False)
        except NoRoute as err:
            self._status = NavStatus.failed(f"no_route: {err}")
            self._path, self._tracker = None, None
            return
        self._path = regional_path(self.topomap, route.nodes, goal.position, self.config.guide_spacing)
        self._tracker = GuideTracker(self._path, self.config.guide_lookahead)
        self._tracker.update(est[:2])
        self._prev_node = route.nodes[self._tracker.previous_node()]

    # -- control cycle ---------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        assert self.topomap is not None and self._goal is not None, "reset() first"
        odom = np.asarray(obs.odom, dtype=np.float64)
        if not self._odom_seen:
            self._T_map_odom = compose(self._start_pose, inverse(odom))
            self._odom_seen = True
            if self.config.detour:
                self._memory = self._make_memory()
        est = compose(self._T_map_odom, odom)
        if obs.scan is not None:
            est = self._localize(obs, odom, est)
        self._est = est
        if self._status.done or self._path is None or self._tracker is None:
            return self._stop()

        goal = self._goal.position
        d_goal = float(distance(est, goal))
        if d_goal <= self.config.goal_tolerance and not self._arrival_checked:
            # Before saying "arrived": does the plan put the last metres' keyframes elsewhere?
            self._arrival_checked = True
            if self._global_relocalize(odom, min_shift=self.config.arrival_shift):
                est = self._est
                d_goal = float(distance(est, goal))
                self._plan_route()
        if d_goal <= self.config.goal_tolerance:
            self._status = NavStatus.succeeded()
            return self._stop()
        if self._watchdog.stuck(obs.t, est):
            self._status = NavStatus.failed(self._watchdog.reason())
            return self._stop()

        if self._last_t is not None:
            cell = visit_cell(est[:2], self.config.visit_cell)
            self._visits[cell] = self._visits.get(cell, 0.0) + max(obs.t - self._last_t, 0.0)
        self._last_t = obs.t
        if self._recover_pending:
            back = self._recover(obs, odom, est)
            if back is not None:
                return back
            est = self._est
        back = self._backoff(obs, est)
        if back is not None:
            return back
        m = self._tracker.update(est[:2])
        self._watch_progress(obs.t)
        self._prev_node = self._path.nodes[self._tracker.previous_node()]
        guide = self._path.guide[m]
        target_map = self._choose_target(obs, est, guide, d_goal)
        self._target_map = target_map
        target = transform_points(inverse(est), target_map[None, :])[0]
        obstacles = obs.scan.points_base() if obs.scan is not None else np.zeros((0, 2))
        cmd = self._dwa.compute(self._last_cmd.v, self._last_cmd.w, target, obstacles, self._preferred(target))
        cmd = self._unstick(cmd, target)
        self._last_cmd = cmd
        return cmd

    def _recover(self, obs: Observation, odom: np.ndarray, est: np.ndarray) -> Command | None:
        """After a failed task: re-localize wide, back off, replan, and start with a detour."""
        cfg = self.config
        if self._recover_backoff and self._backoff_until is None and self._rear_clear(obs):
            self._backoff_until = obs.t + cfg.backoff_s
            self._backoffs += 1
            self._last_cmd = Command(-cfg.backoff_speed, 0.0)
            return self._last_cmd
        if self._backoff_until is not None and obs.t < self._backoff_until and self._rear_clear(obs):
            self._last_cmd = Command(-cfg.backoff_speed, 0.0)
            return self._last_cmd
        self._recover_pending = False
        self._recover_backoff = True
        self._backoff_until = None
        self._last_cmd = Command()
        found = self._global_relocalize(odom)
        if not found and self._wide_matcher is not None and len(self._evidence) >= cfg.evidence_scans:
            odom_last = self._evidence.last_odom()
            res = self._wide_matcher.match(compose(self._T_map_odom, odom_last), self._evidence.cloud())
            if res.accepted and res.inlier_fraction >= res.prior_inlier_fraction:
                self._relocalized += 1
                self._T_map_odom = compose(res.pose, inverse(odom_last))
                self._est = compose(self._T_map_odom, odom)
        self._plan_route()
        if self._path is not None and self._tracker is not None:
            # Start round whatever stopped the last task.
            self._detour_from, self._detour_t0 = self._tracker.progress, obs.t
            self._detour_plan_t = -np.inf
            self._detours += 1
        self._still_xy, self._still_t = self._est[:2].copy(), obs.t
        return None

    def _check_unsure(self, t: float, odom: np.ndarray, est: np.ndarray) -> np.ndarray:
        """While the hybrid state is not ``tracking`` (far from the last accepted match, or the scan
        does not fit the plan), match the keyframes over the plan every ``unsure_period_s``: a
        unique match elsewhere moves the estimate (and the route is planned again), one at the
        estimate counts as an accepted match."""
        cfg = self.config
        if not cfg.global_recovery or self._monitor.state is LocalizerState.TRACKING or self._path is None:
            return est
        if t - self._last_unsure_t < cfg.unsure_period_s:
            return est
        self._last_unsure_t = t
        if self._global_relocalize(odom):
            self._unsure_fixes += 1
            self._plan_route()
            return self._est
        m = self._last_global
        if m is not None and m.unique:
            self._since_match = 0.0  # the plan's one best place is where the estimate is
        return est

    def _global_relocalize(self, odom: np.ndarray, min_shift: float = 0.5) -> bool:
        """After a failure, and once on arriving: match the keyframes of the last metres over the
        whole plan (:class:`~toponav.localization.global_match.GlobalMatcher`); a unique match
        elsewhere than the estimate (> ``min_shift`` [m] or 0.3 rad) becomes the estimate. True
        when it did."""
        if not self.config.global_recovery or self._prior_grid is None or len(self._keyframes) < 2:
            return False
        if self._global is None:
            self._global = GlobalMatcher(self._prior_grid)
        m = self._global.match(self._keyframes.cloud(odom))
        self._last_global = m
        if not m.unique or m.pose is None:
            return False
        if near(m.pose, compose(self._T_map_odom, odom), min_shift, 0.3):
            return False
        self._relocalized += 1
        self._global_fixes += 1
        self._T_map_odom = compose(m.pose, inverse(odom))
        self._est = m.pose.copy()
        return True

    def _backoff(self, obs: Observation, est: np.ndarray) -> Command | None:
        """Back up out of a wedge (see ``backoff_*`` in the config): the reverse command, or None."""
        cfg = self.config
        if self._backoff_until is not None:
            if obs.t < self._backoff_until and self._rear_clear(obs):
                self._last_cmd = Command(-cfg.backoff_speed, 0.0)
                return self._last_cmd
            self._backoff_until = None
            self._still_xy, self._still_t = est[:2].copy(), obs.t
            # The dynamic window plans forward from a standstill.
            self._last_cmd = Command()
            return None
        if self._still_xy is None or float(np.hypot(*(est[:2] - self._still_xy))) > 0.1:
            self._still_xy, self._still_t = est[:2].copy(), obs.t
            return None
        if (
            obs.t - self._still_t > cfg.backoff_after_s
            and self._goal_backoffs < cfg.max_backoffs
            and self._rear_clear(obs)
        ):
            self._backoff_until = obs.t + cfg.backoff_s
            self._goal_backoffs += 1
            self._backoffs += 1
            self._last_cmd = Command(-cfg.backoff_speed, 0.0)
            return self._last_cmd
        return None

    def _rear_clear(self, obs: Observation) -> bool:
        """Whether the scan shows nothing in the strip the robot sweeps backing up ``backoff_s``.

        The points of the last second's scans (the evidence the matcher uses),
        moved into the current frame by odometry, count too: turning on the
        spot carries a wall end out of the lidar's field of view into the
        blind sector behind it. A post straight behind that no scan has seen
        goes unseen: the robot backs up along the way it came, where it just was.
        """
        if obs.scan is None:
            return False
        pts = obs.scan.points_base()
        if len(self._evidence):
            seen = transform_points(relative(np.asarray(obs.odom, dtype=np.float64), self._evidence.last_odom()),
                                    self._evidence.cloud())  # fmt: skip
            pts = np.concatenate([pts, seen], axis=0)
        r = self.robot.radius
        reach = r + self.config.backoff_speed * self.config.backoff_s + 0.15
        x, y = pts[:, 0], pts[:, 1]
        # The strip itself, and the rearmost beams: a lidar of less than 360 deg does not see straight
        # back, but a wall behind shows at the edges of its field of view.
        rear = np.abs(np.arctan2(y, x)) > 2.1
        # From just ahead of the centre: an obstacle touching the robot's side a little behind it is hit too.
        behind = (x < 0.1) & (x > -reach) & ((np.abs(y) < r + 0.08) | (rear & (np.abs(y) < 1.2 * reach)))
        return not bool(behind.any())

    def _localize(self, obs: Observation, odom: np.ndarray, est: np.ndarray) -> np.ndarray:
        """Accumulate evidence; inside a node region, correct the pose by scan matching."""
        cfg = self.config
        assert obs.scan is not None
        if obs.t - self._last_evidence_t >= cfg.evidence_period_s - 1e-9:
            self._evidence.add(odom, obs.scan)
            self._keyframes.add(odom, obs.scan)
            self._last_evidence_t = obs.t
            if self._memory is not None:
                self._memory.add_scan(odom, obs.scan)
            est = self._correct_heading(obs.scan, odom, est)
            self._judge_state(obs.scan, odom, est)
            est = self._check_unsure(obs.t, odom, est)
        if self._matcher is None or len(self._evidence) < cfg.evidence_scans:
            return est
        if obs.t - self._last_match_t < cfg.match_period_s - 1e-9:
            return est
        inside = np.hypot(*(self._node_xy - est[:2]).T) <= self._node_r
        in_node = bool(np.any(inside & self._node_match))
        if not (in_node or cfg.match_between_nodes):
            return est
        self._last_match_t = obs.t
        # The cloud is in the frame of the last scan added: match the estimate of that instant.
        odom_last = self._evidence.last_odom()
        est_last = compose(self._T_map_odom, odom_last)
        res = self._matcher.match(est_last, self._evidence.cloud())
        if not res.accepted or res.inlier_fraction < res.prior_inlier_fraction:
            self._rejected += 1
            # Lost: in a corridor node's region, match after match finds the plan's walls nowhere near.
            self._lost_count = self._lost_count + 1 if res.prior_inlier_fraction < cfg.lost_inlier_fraction else 0
            if self._lost_count >= cfg.lost_matches and not self._recover_pending:
                self._lost_count = 0
                self._lost += 1
                self._recover_pending, self._recover_backoff = True, False
            return est
        self._lost_count = 0
        self._matches += 1
        self._since_match = 0.0
        self._T_map_odom = compose(res.pose, inverse(odom_last))
        return compose(self._T_map_odom, odom)

    def _judge_state(self, scan, odom: np.ndarray, est: np.ndarray) -> None:
        """The hybrid state's confidence (the states of MCL): the scan fit against the plan at the
        estimate, and as spread the drift the odometry may have gathered since the last accepted
        match (``state_drift`` of the distance driven, from ``state_spread0``)."""
        cfg = self.config
        if self._state_odom is not None:
            self._since_match += float(math.hypot(*(odom[:2] - self._state_odom[:2])))
        self._state_odom = np.asarray(odom, dtype=np.float64).copy()
        if self._matcher is None:
            return
        pts = scan_points_base(scan, 90, self.robot.lidar.max_range * 0.8)
        fit = scan_fit(self._matcher.field, est, pts, self._monitor.config.fit_tolerance)
        self._monitor.update(fit, cfg.state_spread0 + cfg.state_drift * self._since_match)

    def localizer_state(self) -> str | None:
        """``tracking`` / ``uncertain`` / ``lost`` of the hybrid state (see ``_judge_state``); None
        before reset."""
        return None if self._est is None else self._monitor.state.value

    def _correct_heading(self, scan, odom: np.ndarray, est: np.ndarray) -> np.ndarray:
        """Turn the estimate about its position by a share of the wall-direction heading error."""
        if self._wall_dir is None:
            return est
        wcfg = self.config.wall_heading
        off = scan_heading_offset(scan, float(est[2]), self._wall_dir, wcfg)
        if off is None:
            return est
        self._heading_fixes += 1
        fixed = np.array([est[0], est[1], float(wrap_angle(est[2] - wcfg.gain * off))])
        self._T_map_odom = compose(fixed, inverse(odom))
        return fixed

    def _watch_progress(self, t: float) -> None:
        """Enter / leave the recovery mode (guide points only) on the progress along the route."""
        assert self._tracker is not None
        p = self._tracker.progress
        if self._recovery_until is not None:
            if p >= self._recovery_until:
                self._recovery_until = None
                self._best_progress, self._progress_t = p, t
            return
        if p > self._best_progress + 0.3:
            self._best_progress, self._progress_t = p, t
        elif t - self._progress_t > self.config.recovery_after_s:
            self._recovery_until = p + self.config.recovery_gain
            self._recoveries += 1

    def _choose_target(self, obs: Observation, est: np.ndarray, guide: np.ndarray, d_goal: float) -> np.ndarray:
        """The local way-point in the map frame: the best exit, the next guide point, or the goal."""
        cfg = self.config
        assert self._path is not None and self._goal is not None
        goal_xy = np.asarray(self._goal.position, dtype=np.float64)[:2]
        if obs.scan is None:
            self._guide_steps += 1
            return goal_xy if d_goal <= cfg.final_approach else guide[:2]
        detour = None
        if d_goal <= cfg.final_approach:
            # Straight for the goal, unless the scan shows the way there blocked (a post, a wall
            # corner) and a detour is under way: heading into it, the robot stood there for good.
            goal_base = transform_points(inverse(est), goal_xy[None, :])[0]
            if self._reachable(goal_base, obs.scan.points_base(), leave=True):
                self._guide_steps += 1
                return goal_xy
            detour = self._detour_target(obs, est)
            if detour is None:
                self._guide_steps += 1
                return goal_xy
            return detour
        detour = self._detour_target(obs, est)
        if detour is not None:
            return detour
        exits = [e for e in detect_exits(obs.scan, cfg.exits) if e.distance >= cfg.min_exit_distance]
        obstacles = obs.scan.points_base()
        reachable = [e for e in exits if self._reachable(e.point, obstacles)]
        exits = reachable or exits
        self._exits = exits
        if exits:
            cost = exit_costs(exits, float(est[2]), guide)
            if self._recovery_until is not None:
                at = transform_points(est, np.array([e.point for e in exits]))
                cost = cost + dwell_penalty(at, self._visits, cfg.visit_cell, cfg.visit_weight, cfg.visit_full_s)
            k = int(np.argmin(cost))
            # In recovery (no progress along the route), any reachable exit beats a blocked guide point.
            if cost[k] <= cfg.max_exit_cost or (self._recovery_until is not None and reachable):
                self._exit_steps += 1
                p = exits[k].point
                dist = float(np.hypot(*p))
                if dist > cfg.max_exit_distance:
                    p = p * (cfg.max_exit_distance / dist)
                return transform_points(est, p[None, :])[0]
        self._guide_steps += 1
        return guide[:2].copy()

    def _map_bounds(self, prior: Prior) -> tuple[float, float, float, float]:
        """The plan's extent in the map frame (the topometric map's nodes when there is no grid)."""
        if prior.grid is not None:
            return tuple(float(b) for b in prior.grid.geometry.bounds())  # type: ignore[return-value]
        xy = self._node_xy
        return float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max())

    def _make_memory(self) -> ObstacleMemory:
        """An obstacle memory over the plan's extent (and 10 m around it) in the odometry frame."""
        xmin, xmax, ymin, ymax = self._plan_bounds
        corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
        c = transform_points(inverse(self._T_map_odom), corners)
        m = 10.0
        return ObstacleMemory(
            (c[:, 0].min() - m, c[:, 0].max() + m, c[:, 1].min() - m, c[:, 1].max() + m), self.config.local_map
        )

    def _detour_target(self, obs: Observation, est: np.ndarray) -> np.ndarray | None:
        """In a detour (see ``detour`` in the config), the map-frame point to head for; else None."""
        cfg = self.config
        if self._memory is None or self._tracker is None or self._path is None:
            return None
        p = self._tracker.progress
        if self._detour_from is None:
            still = self._still_xy is not None and obs.t - self._still_t > cfg.detour_after_s
            if not (self._recovery_until is not None or still):
                return None
            self._detour_from, self._detour_t0 = p, obs.t
            self._detour_plan_t = -np.inf
            self._detours += 1
        elif p >= self._detour_from + cfg.detour_gain or obs.t - self._detour_t0 > cfg.detour_max_s:
            self._end_detour()
            return None
        T_odom_map = inverse(self._T_map_odom)
        if obs.t - self._detour_plan_t >= cfg.detour_period_s - 1e-9:
            self._detour_plan_t = obs.t
            path = self._path
            # Only guide points that gain on the route: else the cheapest is the one the robot stands at.
            ahead = (path.s >= self._detour_from + cfg.detour_gain) & (path.s <= p + 2.0 * cfg.local_map.window)
            ahead[-1] |= path.s[-1] < self._detour_from + cfg.detour_gain  # the goal itself, when nearer
            idx = np.flatnonzero(ahead)
            tg = transform_points(T_odom_map, path.guide[idx, :2])
            rem = path.length - path.s[idx]
            odom_xy = transform_points(T_odom_map, est[None, :2])[0]
            res = plan_detour(self._memory, odom_xy, tg, rem)
            self._detour_plans += 1
            if res is None:
                self._detour_fails += 1
                self._detour_path = None
            else:
                self._detour_path = res.path
        if self._detour_path is None:
            return None
        self._detour_steps += 1
        odom_xy = transform_points(T_odom_map, est[None, :2])[0]
        # Follow from the path point nearest the robot (it has moved since the plan).
        k = int(np.argmin(np.hypot(*(self._detour_path - odom_xy).T)))
        rest = self._detour_path[k:]
        if len(rest) < 2 or float(np.hypot(*np.diff(rest, axis=0).T).sum()) < 0.4:
            self._end_detour()  # there: the ordinary targets take over
            return None
        return transform_points(self._T_map_odom, self._visible_carrot(rest, obs, est)[None, :])[0]

    def _visible_carrot(self, rest: np.ndarray, obs: Observation, est: np.ndarray) -> np.ndarray:
        """The farthest point of the detour path ``rest`` (odometry frame), up to ``detour_carrot`` [m]
        along it, that the robot reaches in a straight line clear of the scan (see :meth:`_reachable`).

        The path keeps ``local_map.inflation`` off what it passes, but the straight line to a point
        1.5 m along it cuts the corners: round a post or a wall end beside the robot that line ran
        into it, and the robot, turned toward it with no forward arc admissible, stood there.
        """
        cfg = self.config
        far = carrot(rest, cfg.detour_carrot)
        if obs.scan is None:
            return far
        obstacles = obs.scan.points_base()
        T_base_odom = inverse(relative(self._T_map_odom, est))  # odometry frame -> base_link
        s_all = np.arange(cfg.detour_carrot, 0.25, -0.1)
        pts = np.array([carrot(rest, s) for s in s_all])
        base = transform_points(T_base_odom, pts)
        for p, q in zip(pts, base, strict=True):
            if self._reachable(q, obstacles, leave=True):
                return p
        return pts[-1]

    def _reachable(self, p: np.ndarray, obstacles: np.ndarray, leave: bool = False) -> bool:
        """Whether the straight line from the robot to ``p`` (base frame) keeps clear of the scan points.

        Clear is the robot radius plus the dynamic window's safety margin. With ``leave`` (the detour's
        carrot, the final approach), a point already nearer than that (the robot stands against it)
        blocks only a line that comes 2 cm closer still, as the dynamic window judges its arcs: else
        every line counted as blocked by the wall the robot stood against, the one that leads away
        from it too. (The exits keep the strict test: with ``leave`` there too, houseexpo-1451 tour 0
        fell from 5 to 1 of 6 tasks.)
        """
        if len(obstacles) == 0:
            return True
        L2 = float(p @ p)
        if L2 <= 1e-12:
            return True
        t = np.clip(obstacles @ p / L2, 0.0, 1.0)
        d = np.hypot(*(obstacles - t[:, None] * p[None, :]).T)
        d0 = np.hypot(*obstacles.T)
        limit = self.robot.radius + self.config.dwa.safety_margin
        if leave:
            limit = np.minimum(limit, d0 - 0.02)
        return bool(np.all(d >= limit))

    def _unstick(self, cmd: Command, target: np.ndarray) -> Command:
        """Leave a standstill of the dynamic window's scoring (a tight door, a target behind a
        corner): the admissible arc that heads best for the target, else a turn toward it."""
        res = self._dwa.last
        if res is None or res.mode != "scored" or abs(cmd.v) > 0.01 or abs(cmd.w) > 0.05:
            return cmd
        bearing = float(math.atan2(target[1], target[0]))
        v, w = res.candidates[:, 0], res.candidates[:, 1]
        ok = res.admissible & (v > 0.01)
        if ok.any():
            after = np.abs(np.angle(np.exp(1j * (bearing - w * self.config.dwa.sim_time))))
            gain = np.where(ok, v * np.cos(np.minimum(after, np.pi / 2)), -np.inf)
            k = int(np.argmax(gain))
            if gain[k] > 0:
                self._unsticks += 1
                return Command(float(v[k]), float(w[k]))
        self._unsticks += 1
        lo, hi = self._dwa.window(self._last_cmd.v, self._last_cmd.w)[2:]
        return Command(0.0, float(np.clip(math.copysign(0.6, bearing), lo, hi)))

    def _preferred(self, target: np.ndarray) -> Command:
        bearing = float(math.atan2(target[1], target[0]))
        w = float(np.clip(2.0 * bearing, -self.robot.max_angular_speed, self.robot.max_angular_speed))
        d = float(np.hypot(*target))
        v = self._speed * max(0.0, math.cos(bearing)) ** 2 * min(1.0, d / 0.5)
        if abs(bearing) > math.pi / 3:
            v = 0.0
        return Command(v, w)

    def _stop(self) -> Command:
        self._last_cmd = Command()
        return self._last_cmd

    # -- introspection -----------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self._est is None else self._est.copy()

    def hybrid_state(self) -> tuple[str | None, np.ndarray | None]:
        """The previous node and the pose ``(3,)`` relative to it (its frame: its position, map axes)."""
        if self._prev_node is None or self._est is None or self.topomap is None:
            return self._prev_node, None
        xy = self.topomap.node(self._prev_node).xy
        return self._prev_node, relative(np.array([xy[0], xy[1], 0.0]), self._est)

    def telemetry(self) -> dict:
        out: dict = {}
        if self._path is not None:
            out["path"] = self._path.guide[:, :2].copy()
        if self._target_map is not None:
            out["target"] = self._target_map.copy()
        if self._prev_node is not None:
            out["prev_node"] = self._prev_node
        return out

    def figures(self) -> dict[str, float]:
        return {
            "matches": float(self._matches),
            "rejected_matches": float(self._rejected),
            "heading_fixes": float(self._heading_fixes),
            "detours": float(self._detours),
            "detour_plans": float(self._detour_plans),
            "detour_fails": float(self._detour_fails),
            "detour_steps": float(self._detour_steps),
            "recoveries_after_failure": float(self._recoveries_after_failure),
            "relocalized": float(self._relocalized),
            "global_fixes": float(self._global_fixes),
            "unsure_fixes": float(self._unsure_fixes),
            "lost": float(self._lost),
            "exit_steps": float(self._exit_steps),
            "guide_steps": float(self._guide_steps),
            "recoveries": float(self._recoveries),
            "unsticks": float(self._unsticks),
            "backoffs": float(self._backoffs),
        }
