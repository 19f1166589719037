"""The ``metric`` baseline: take the prior map as exact.

MCL on the prior grid (odometry motion model, likelihood-field sensor model),
A* on the inflated prior grid, pure pursuit along the path and a dynamic
window for obstacles the map lacks. This is what a user would pick instead of
a topological method, and what the source papers compare against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toponav.control.dwa import DWAConfig, DynamicWindow
from toponav.control.follower import PurePursuit, PurePursuitConfig
from toponav.control.recovery import ScanMemory, blind_points, rear_clear
from toponav.core.config import nested_config
from toponav.core.errors import ConfigError, NoRoute
from toponav.core.se2 import distance, inverse, transform_points
from toponav.core.types import Command, NavState, NavStatus, Observation, RobotSpec
from toponav.localization.confidence import LocalizerState
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.localization.relocalize import RelocalizeConfig, Relocalizer
from toponav.navigation.base import (
    Goal,
    Navigator,
    Prior,
    StartHint,
    StuckWatchdog,
    register_navigator,
    replan_due,
)
from toponav.planning.grid_search import GridPlanner, GridPlannerConfig


@dataclass(frozen=True)
class MetricConfig:
    """Parameters of the ``metric`` baseline (Nav2 AMCL-like defaults).

    Parameters
    ----------
    particles, max_beams, sigma_hit, z_hit, z_rand, max_dist, alphas, sensor_model, temperature
        Localizer settings, as in :class:`~toponav.localization.mcl.MCLConfig`.
        The laser model is the tempered product of per-beam likelihoods
        (``likelihood_field_product``, temperature 10), not AMCL's
        ``1 + sum pz**3``: along a corridor whose walls repeat, AMCL's weak
        weighting lets the cloud spread faster than the few distinctive beams
        pull it back (0.5 m off in a 30 m corridor with a door niche every
        5 m, where the product stays within 0.25 m; see docs/real-maps.md).
        The motion noise ``alphas`` are below Nav2's 0.2 defaults: with
        AMCL's weak ``1 + sum(pz^3)`` likelihood, 0.2 lets the cloud spread
        faster than the scans can pull it back in repetitive layouts (open-plan
        cubicle rows), and the filter splits.
    goal_tolerance
        Distance [m] at which the navigator declares the goal reached.
    lookahead
        Pure-pursuit carrot distance [m].
    replan_period_s
        Replanning period [s] from the current estimate.
    replan_deviation
        Replan at once when the estimate strays this far [m] from the path.
    inflation_margin
        Extra clearance [m] beyond the robot radius where the planner's cost decays.
    max_speed
        Cruise speed [m/s]; None takes the robot's limit.
    max_planning_failures
        Consecutive planning failures after which the task fails with ``no_route``.
    recovery_alpha_slow, recovery_alpha_fast
        Augmented-MCL recovery (random particle injection) when the start pose is
        given; 0, 0 disables it, as in Nav2's defaults.
    global_recovery
        ``(alpha_slow, alpha_fast)`` used instead when the start is unknown. Off: the global
        matcher of the re-localization policy finds the robot and catches a wrong mode; random
        particles injected for the rest of the run would let a look-alike cluster take the
        estimate over while tracking (office-open: a 6.5 m jump 390 s after the start).
    stuck_timeout_s
        The task fails with ``stuck`` when the estimated position has not moved
        0.25 m for this long [s] (a deadlock: wrong localization against a wall,
        or no admissible motion).
    global_particles
        Particles spread over the free space for a global start; once the
        filter has converged the set is resampled down to ``particles``.
    converged_updates
        After a global start, the filter must report convergence on this many
        consecutive measurement updates before the robot heads for the goal.
    dwa
        The dynamic window (:class:`~toponav.control.dwa.DWAConfig`). Arcs need
        to be clear for ``clear_time = 0.5`` s of travel, not the whole 1.5 s
        horizon: with the whole horizon no arc fits a door the path turns
        through, and the robot creeps at 1 cm/s until it is declared stuck.
        ``squeeze_margin = 0.03``: where no forward arc keeps the 5 cm safety
        margin (a 0.6 m door for a 0.5 m robot), slow arcs that keep 3 cm may
        pass (not less: the lidar's range noise is 1 cm).
    lost_updates
        Consecutive measurement updates in which the filter says ``lost`` (see
        :mod:`toponav.localization.confidence`) before the robot stops and
        re-localizes: the particles are spread around the last estimate
        (``reseed_std``, ``reseed_particles``; ``reseed_global_share`` of them over
        the whole map, for a robot that was carried far), and, when that has not
        found the robot within ``reseed_timeout_s`` [s] or the robot is lost again
        soon after, all over the whole map.
    backoff_after_s, backoff_s, backoff_speed, max_backoffs
        When the estimate has not moved ``0.15`` m for ``backoff_after_s`` [s]
        (a gap the map shows wider than the robot finds it, furniture in the
        way), the robot backs straight up at ``backoff_speed`` [m/s] for
        ``backoff_s`` [s] where the recent scans show room behind it, marks
        the place it could not pass (``block_radius`` [m], ``block_cost`` extra
        per cell) and replans; at most ``max_backoffs`` times per goal. Marks
        last for the whole run, so the next goals avoid the place too.
    start_snap
        A start (the estimate) in inflated space moves up to this far [m] to
        a cell the robot fits in before planning.
    narrow_margin, narrow_cost
        Cells whose clearance is below the robot radius plus ``narrow_margin``
        [m] cost ``narrow_cost`` more to the planner: a gap under 0.7 m for a
        0.5 m robot is taken only when the way round is some 10-20 m longer.
    """

    particles: int = 2000
    max_beams: int = 60
    sigma_hit: float = 0.2
    z_hit: float = 0.5
    z_rand: float = 0.5
    max_dist: float = 2.0
    sensor_model: str = "likelihood_field_product"
    temperature: float = 10.0
    alphas: tuple[float, float, float, float] = (0.05, 0.02, 0.05, 0.02)
    goal_tolerance: float = 0.15
    lookahead: float = 0.6
    replan_period_s: float = 5.0
    replan_deviation: float = 1.0
    inflation_margin: float = 0.4
    max_speed: float | None = None
    max_planning_failures: int = 30
    recovery_alpha_slow: float = 0.0
    recovery_alpha_fast: float = 0.0
    global_recovery: tuple[float, float] = (0.0, 0.0)
    converged_updates: int = 5
    global_particles: int = 30000
    stuck_timeout_s: float = 20.0
    dwa: DWAConfig = DWAConfig(clear_time=0.5, squeeze_margin=0.03)
    lost_updates: int = 3
    reseed_std: tuple[float, float, float] = (1.5, 1.5, 0.6)
    reseed_particles: int = 10000
    reseed_timeout_s: float = 25.0
    reseed_global_share: float = 0.3
    backoff_after_s: float = 6.0
    backoff_s: float = 2.0
    backoff_speed: float = 0.15
    max_backoffs: int = 4
    block_radius: float = 0.5
    block_cost: float = 25.0
    start_snap: float = 1.0
    narrow_margin: float = 0.1
    narrow_cost: float = 20.0
    mark_range: float = 3.0
    mark_unmapped_beyond: float = 0.15

    def __post_init__(self) -> None:
        nested_config(self, "dwa", DWAConfig)
        for name in ("goal_tolerance", "lookahead", "replan_period_s", "replan_deviation"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"max_speed must be positive, got {self.max_speed!r}")
        for name in ("reseed_timeout_s", "backoff_after_s", "backoff_s", "backoff_speed", "block_radius"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0.0 <= self.reseed_global_share <= 1.0:
            raise ConfigError(f"reseed_global_share must be in [0, 1], got {self.reseed_global_share!r}")
        for name in ("block_cost", "start_snap"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("lost_updates", "reseed_particles", "max_backoffs"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= (0 if name == "max_backoffs" else 1)):
                raise ConfigError(f"{name} must be a positive integer, got {v!r}")
        std = tuple(float(v) for v in self.reseed_std)
        if len(std) != 3 or not all(v > 0 and np.isfinite(v) for v in std):
            raise ConfigError(f"reseed_std must be three positive numbers, got {self.reseed_std!r}")
        object.__setattr__(self, "reseed_std", std)

    def relocalize(self) -> RelocalizeConfig:
        """The lost -> re-seed -> found policy of these settings."""
        return RelocalizeConfig(
            lost_updates=self.lost_updates,
            found_updates=self.converged_updates,
            reseed_std=tuple(self.reseed_std),
            reseed_particles=max(self.reseed_particles, self.particles),
            reseed_global_share=self.reseed_global_share,
            reseed_timeout_s=self.reseed_timeout_s,
            global_particles=max(self.global_particles, self.particles),
            tracking_particles=self.particles,
        )

    def mcl(self, global_start: bool = False) -> MCLConfig:
        slow, fast = self.global_recovery if global_start else (self.recovery_alpha_slow, self.recovery_alpha_fast)
        return MCLConfig(
            particles=self.particles,
            max_beams=self.max_beams,
            sigma_hit=self.sigma_hit,
            z_hit=self.z_hit,
            z_rand=self.z_rand,
            max_dist=self.max_dist,
            sensor_model=self.sensor_model,
            temperature=self.temperature,
            alphas=tuple(self.alphas),
            recovery_alpha_slow=slow,
            recovery_alpha_fast=fast,
        )


@register_navigator("metric")
class MetricNavigator(Navigator):
    """MCL + A* + pure pursuit + dynamic window on a prior taken as exact.

    Three recoveries keep one bad moment from ending a tour: the filter says
    when it is lost and the robot stops to re-localize; a robot that cannot
    get through where the map says it can backs up, marks the place and
    replans; and ``no_route`` is reported only when the map itself holds no
    route to the goal from where the robot was last known to be.
    """

    Config = MetricConfig
    priors = ("grid", "floorplan", "sketch")

    def __init__(self, robot: RobotSpec, config: MetricConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        self._watchdog = StuckWatchdog(config.stuck_timeout_s)
        self._progress = StuckWatchdog(config.backoff_after_s, min_motion=0.15)
        speed = min(config.max_speed or robot.max_speed, robot.max_speed)
        self._follower = PurePursuit(
            PurePursuitConfig(
                lookahead=config.lookahead,
                goal_tolerance=config.goal_tolerance,
                max_speed=speed,
                max_angular_speed=robot.max_angular_speed,
            )
        )
        self._dwa = DynamicWindow(config.dwa, robot)
        self._memory = ScanMemory()
        self._mcl: MonteCarloLocalizer | None = None
        self._planner: GridPlanner | None = None
        self._goal: Goal | None = None
        self._path: np.ndarray | None = None
        self._last_plan_t = -np.inf
        self._last_cmd = Command()
        self._plan_failures = 0
        self._replans = 0
        self._est = None
        self._reloc: Relocalizer | None = None
        self._trusted: np.ndarray | None = None
        self._backoff_until: float | None = None
        self._block_at: np.ndarray | None = None
        self._goal_backoffs = 0
        self._relocalizations = 0
        self._backoffs = 0
        self._lost_time = 0.0
        self._t_prev: float | None = None

    # -- lifecycle -----------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        if prior.grid is None:
            raise ConfigError("method 'metric' needs a prior map grid (prior.map)")
        self._mcl = MonteCarloLocalizer(prior.grid, self.config.mcl(start.pose is None), self.rng)
        self._reloc = Relocalizer(self._mcl, self.config.relocalize())
        if start.pose is None:
            self._reloc.start_global(0.0)
        else:
            self._reloc.start_at(0.0, start.pose, start.std)
        self._planner = GridPlanner(
            prior.grid,
            self.robot.radius,
            GridPlannerConfig(
                inflation_radius=self.robot.radius + self.config.inflation_margin,
                narrow_margin=self.config.narrow_margin,
                narrow_cost=self.config.narrow_cost,
            ),
        )
        self._last_cmd = Command()
        self._est = None
        self._trusted = None if start.pose is None else np.asarray(start.pose, dtype=np.float64)[:2].copy()
        self._memory.reset()
        self._relocalizations = 0
        self._backoffs = 0
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        self._goal = goal
        self._path = None
        self._last_plan_t = -np.inf
        self._plan_failures = 0
        self._replans = 0
        self._watchdog.reset()
        self._progress.reset()
        self._follower.reset()
        self._backoff_until = None
        self._goal_backoffs = 0
        self._lost_time = 0.0
        self._status = NavStatus.running() if self._reloc.localized else NavStatus.lost("re-localizing")

    # -- control cycle ---------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        assert self._mcl is not None and self._goal is not None, "reset() first"
        if self._status.done:
            return self._stop()
        dt = 0.0 if self._t_prev is None else max(0.0, obs.t - self._t_prev)
        self._t_prev = obs.t
        updated = self._mcl.update(obs.odom, obs.scan)
        est = self._mcl.estimate()
        self._est = est
        obstacles = obs.scan.points_base() if obs.scan is not None else np.zeros((0, 2))
        if obs.scan is not None:
            self._memory.add(obs.t, obs.odom, obstacles)
            # What the lidar saw a moment ago behind it counts as an obstacle too.
            fov = float(np.ptp(obs.scan.angles)) if len(obs.scan.angles) else 0.0
            hidden = blind_points(self._memory.points_base(obs.odom), fov, 1.0)
            if len(hidden):
                obstacles = np.concatenate([obstacles, hidden], axis=0)

        keyframe = self._reloc.observe(obs.odom, obs.scan)
        if updated or keyframe:
            n_events = len(self._reloc.events)
            self._judge_localization(obs.t, est, updated, keyframe)
            if len(self._reloc.events) > n_events:  # a match or re-seed moved the filter
                est = self._est = self._mcl.estimate()
        if not self._reloc.localized:
            self._lost_time += dt
            return self._explore(obs, obstacles)
        if self._status.state is NavState.LOST:
            self._status = NavStatus.running()
            self._path = None
            self._watchdog.reset()
            self._progress.reset()

        d_goal = float(distance(est, self._goal.position))
        if d_goal <= self.config.goal_tolerance:
            self._status = NavStatus.succeeded()
            return self._stop()
        if self._watchdog.stuck(obs.t, est):
            self._status = NavStatus.failed(self._watchdog.reason())
            return self._stop()
        back = self._backoff(obs, est)
        if back is not None:
            return back

        if self._needs_plan(obs.t, est):
            cmd = self._replan(obs.t, est)
            if cmd is not None:
                return cmd

        preferred, reached, carrot = self._follower.compute(est, self._path)
        if reached:
            self._status = NavStatus.succeeded()
            return self._stop()
        carrot_base = transform_points(inverse(est), np.asarray(carrot, dtype=np.float64)[None, :])[0]
        cmd = self._dwa.compute(self._last_cmd.v, self._last_cmd.w, carrot_base, obstacles, preferred)
        self._last_cmd = cmd
        return cmd

    # -- localization ----------------------------------------------------------------
    def _judge_localization(self, t: float, est: np.ndarray, updated: bool = True, keyframe: bool = False) -> None:
        """Follow the re-localization policy (:class:`~toponav.localization.relocalize.Relocalizer`):
        remember where the filter was last sure of the robot, and react to its re-seeds."""
        reloc = self._reloc
        n_events = len(reloc.events)
        was_localized = reloc.localized
        reloc.judge(t, updated=updated, keyframe=keyframe)
        for ev in reloc.events[n_events:]:
            if ev.kind in ("localized", "matched"):
                self._trusted = self._mcl.estimate()[:2].copy()
                if ev.kind == "matched" and was_localized:
                    # found elsewhere than the filter thought, without a re-seed in between
                    self._relocalizations += 1
                    self._path = None
            elif ev.kind.startswith("reseed"):
                self._on_reseed()
        if reloc.localized and reloc.state is LocalizerState.TRACKING:
            self._trusted = est[:2].copy()

    def _start_reseed(self, t: float, *, global_: bool) -> None:
        self._reloc.reseed(t, global_=global_)
        self._on_reseed()

    def _on_reseed(self) -> None:
        self._relocalizations += 1
        self._path = None
        self._backoff_until = None
        self._status = NavStatus.lost("localization lost: re-localizing")

    def _explore(self, obs: Observation, obstacles: np.ndarray) -> Command:
        """Not localized: wander slowly where the scan shows room, so that new views come in."""
        if self._status.state is not NavState.LOST:
            self._status = NavStatus.lost("particle filter not converged")
        cmd = self._dwa.compute(
            self._last_cmd.v,
            self._last_cmd.w,
            np.array([2.0, 0.0]),
            obstacles,
            Command(0.5 * self._follower.config.max_speed, 0.3),
        )
        self._last_cmd = cmd
        return cmd

    # -- planning ---------------------------------------------------------------------
    def _replan(self, t: float, est: np.ndarray) -> Command | None:
        """Plan from the estimate; a command when the robot must not follow the old path."""
        cfg = self.config
        self._last_plan_t = t
        try:
            self._path = self._planner.plan(est[:2], self._goal.position, start_snap=cfg.start_snap)
            self._plan_failures = 0
            self._replans += 1
            self._follower.reset()
            return None
        except NoRoute as err:
            self._plan_failures += 1
            if self._planner.has_marks:
                # What the robot marked (a person it took for furniture, a door since opened) may
                # close the only way: forget the marks and plan on the map alone.
                self._planner.clear_marks()
                self._last_plan_t = -np.inf
                return self._stop()
            if not self._route_exists():
                self._status = NavStatus.failed(f"no_route: {err}")
                return self._stop()
            # The map has a way from where the robot was last known to be: the estimate is what is
            # wrong (it sits in a wall or a pocket the goal is not connected to). Find the robot again.
            if self._plan_failures >= 3:
                self._start_reseed(t, global_=self._relocalizations > 0 and self._plan_failures > 6)
                return self._stop()
            return self._stop() if self._path is None else None

    def _route_exists(self) -> bool:
        """Whether the prior map connects the last trusted position to the goal."""
        if self._trusted is None:
            return True
        return self._planner.connected(self._trusted, self._goal.position)

    def _needs_plan(self, t: float, est: np.ndarray) -> bool:
        cfg = self.config
        return replan_due(self._path, est, t - self._last_plan_t, cfg.replan_period_s, cfg.replan_deviation)

    # -- getting unstuck ------------------------------------------------------------
    def _backoff(self, obs: Observation, est: np.ndarray) -> Command | None:
        """Back up out of a place the robot cannot pass, mark it and replan; else None."""
        cfg = self.config
        if self._backoff_until is not None:
            if obs.t < self._backoff_until and self._rear_clear(obs):
                self._last_cmd = Command(-cfg.backoff_speed, 0.0)
                return self._last_cmd
            self._backoff_until = None
            if self._block_at is not None:
                self._planner.add_penalty(self._block_at, cfg.block_radius, cfg.block_cost)
                self._block_at = None
            self._path = None  # replan now, around the mark
            self._progress.reset()
            self._last_cmd = Command()
            return None
        if not self._progress.stuck(obs.t, est):
            return None
        self._progress.reset()
        if self._reloc.state is not LocalizerState.TRACKING:
            # Not moving and not sure where it is: the path may lead into a wall only because the
            # estimate is wrong. Find the robot again before trying harder.
            self._start_reseed(obs.t, global_=False)
            return self._stop()
        if self._goal_backoffs >= cfg.max_backoffs or self._path is None:
            return None
        self._mark_unmapped(obs, est)
        self._block_at = self._blocked_point(est)
        self._goal_backoffs += 1
        self._backoffs += 1
        if self._rear_clear(obs):
            self._backoff_until = obs.t + cfg.backoff_s
            self._last_cmd = Command(-cfg.backoff_speed, 0.0)
            return self._last_cmd
        # No room behind: mark and replan from here.
        self._backoff_until = obs.t
        return None

    def _mark_unmapped(self, obs: Observation, est: np.ndarray) -> None:
        """Put what the scan shows within reach and the map lacks (furniture, boxes) into the
        planner's map, so that the next plan goes round it."""
        if obs.scan is None:
            return
        pts = transform_points(est, obs.scan.points_base())
        d_robot = np.hypot(*(pts - est[:2]).T)
        unexplained = self._mcl.field.distance_at(pts) > self.config.mark_unmapped_beyond
        self._planner.mark_obstacles(pts[unexplained & (d_robot <= self.config.mark_range)])

    def _blocked_point(self, est: np.ndarray) -> np.ndarray:
        """The point of the path about half a metre past the robot: where it could not get through."""
        path = self._path
        i = int(np.argmin(np.hypot(*(path - est[:2]).T)))
        seg = np.hypot(*np.diff(path[i:], axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(seg)])
        j = i + int(np.searchsorted(along, 0.5))
        return path[min(j, len(path) - 1)].copy()

    def _rear_clear(self, obs: Observation) -> bool:
        if obs.scan is None:
            return False
        return rear_clear(
            self._memory.points_base(obs.odom), self.robot.radius, self.config.backoff_speed * self.config.backoff_s,
            margin=0.02,
        )

    def _stop(self) -> Command:
        self._last_cmd = Command()
        return self._last_cmd

    # -- introspection -----------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self._est is None else self._est.copy()

    def localizer_state(self) -> str | None:
        """``tracking``, ``uncertain`` or ``lost``: the filter's verdict (None before reset)."""
        return None if self._reloc is None else self._reloc.state.value

    def telemetry(self) -> dict:
        out: dict = {}
        if self._mcl is not None:
            out["particles"] = self._mcl.particles
        if self._path is not None:
            out["path"] = self._path
        return out

    def figures(self) -> dict[str, float]:
        return {
            "replans": float(self._replans),
            "relocalizations": float(self._relocalizations),
            "backoffs": float(self._backoffs),
            "lost_time_s": float(self._lost_time),
        }

    def trace(self) -> dict[str, float]:
        if self._mcl is None:
            return {}
        m = self._mcl.monitor
        return {"scan_fit": m.fit, "localized": float(self._reloc.localized)}
