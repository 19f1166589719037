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
from toponav.core.errors import ConfigError, NoRoute
from toponav.core.se2 import distance, inverse, transform_points
from toponav.core.types import Command, NavState, NavStatus, Observation, RobotSpec
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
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
    particles, max_beams, sigma_hit, z_hit, z_rand, max_dist, alphas
        Localizer settings, as in :class:`~toponav.localization.mcl.MCLConfig`.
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
        ``(alpha_slow, alpha_fast)`` used instead when the start is unknown
        (global localization), so that a wrong early mode can still be left.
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
    """

    particles: int = 2000
    max_beams: int = 60
    sigma_hit: float = 0.2
    z_hit: float = 0.5
    z_rand: float = 0.5
    max_dist: float = 2.0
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
    global_recovery: tuple[float, float] = (0.001, 0.1)
    converged_updates: int = 5
    global_particles: int = 30000
    stuck_timeout_s: float = 20.0

    def __post_init__(self) -> None:
        for name in ("goal_tolerance", "lookahead", "replan_period_s", "replan_deviation"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"max_speed must be positive, got {self.max_speed!r}")

    def mcl(self, global_start: bool = False) -> MCLConfig:
        slow, fast = self.global_recovery if global_start else (self.recovery_alpha_slow, self.recovery_alpha_fast)
        return MCLConfig(
            particles=self.particles,
            max_beams=self.max_beams,
            sigma_hit=self.sigma_hit,
            z_hit=self.z_hit,
            z_rand=self.z_rand,
            max_dist=self.max_dist,
            alphas=tuple(self.alphas),
            recovery_alpha_slow=slow,
            recovery_alpha_fast=fast,
        )


@register_navigator("metric")
class MetricNavigator(Navigator):
    """MCL + A* + pure pursuit + dynamic window on a prior taken as exact."""

    Config = MetricConfig
    priors = ("grid", "floorplan", "sketch")

    def __init__(self, robot: RobotSpec, config: MetricConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        self._watchdog = StuckWatchdog(config.stuck_timeout_s)
        speed = min(config.max_speed or robot.max_speed, robot.max_speed)
        self._follower = PurePursuit(
            PurePursuitConfig(
                lookahead=config.lookahead,
                goal_tolerance=config.goal_tolerance,
                max_speed=speed,
                max_angular_speed=robot.max_angular_speed,
            )
        )
        self._dwa = DynamicWindow(DWAConfig(), robot)
        self._mcl: MonteCarloLocalizer | None = None
        self._planner: GridPlanner | None = None
        self._goal: Goal | None = None
        self._path: np.ndarray | None = None
        self._last_plan_t = -np.inf
        self._last_cmd = Command()
        self._plan_failures = 0
        self._replans = 0
        self._est = None
        self._localized = False

    # -- lifecycle -----------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        if prior.grid is None:
            raise ConfigError("method 'metric' needs a prior map grid (prior.map)")
        self._mcl = MonteCarloLocalizer(prior.grid, self.config.mcl(start.pose is None), self.rng)
        if start.pose is None:
            self._mcl.init_global(max(self.config.global_particles, self.config.particles))
        else:
            self._mcl.init_pose(np.asarray(start.pose, dtype=np.float64), np.asarray(start.std, dtype=np.float64))
        self._planner = GridPlanner(
            prior.grid,
            self.robot.radius,
            GridPlannerConfig(inflation_radius=self.robot.radius + self.config.inflation_margin),
        )
        self._last_cmd = Command()
        self._est = None
        self._localized = start.pose is not None
        self._converged_run = 0
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        self._goal = goal
        self._path = None
        self._last_plan_t = -np.inf
        self._plan_failures = 0
        self._replans = 0
        self._watchdog.reset()
        self._follower.reset()
        self._status = NavStatus.running()

    # -- control cycle ---------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        assert self._mcl is not None and self._goal is not None, "reset() first"
        if self._status.done:
            return self._stop()
        updated = self._mcl.update(obs.odom, obs.scan)
        est = self._mcl.estimate()
        self._est = est
        obstacles = obs.scan.points_base() if obs.scan is not None else np.zeros((0, 2))

        if not self._localized and updated:
            self._converged_run = self._converged_run + 1 if self._mcl.converged() else 0
            self._localized = self._converged_run >= self.config.converged_updates
            if self._localized:
                self._mcl.resize(self.config.particles)
        if not self._localized:
            # Never localized (global start): wander, avoiding obstacles, until the filter converges.
            self._status = NavStatus.lost("particle filter not converged")
            target = np.array([2.0, 0.0])
            cmd = self._dwa.compute(
                self._last_cmd.v,
                self._last_cmd.w,
                target,
                obstacles,
                Command(0.5 * self._follower.config.max_speed, 0.3),
            )
            self._last_cmd = cmd
            return cmd
        if self._status.state is NavState.LOST:
            self._status = NavStatus.running()
            self._path = None

        d_goal = float(distance(est, self._goal.position))
        if d_goal <= self.config.goal_tolerance:
            self._status = NavStatus.succeeded()
            return self._stop()
        if self._watchdog.stuck(obs.t, est):
            self._status = NavStatus.failed(self._watchdog.reason())
            return self._stop()

        if self._needs_plan(obs.t, est):
            try:
                self._path = self._planner.plan(est[:2], self._goal.position)
                self._plan_failures = 0
                self._replans += 1
                self._follower.reset()
            except NoRoute as err:
                self._plan_failures += 1
                if self._plan_failures >= self.config.max_planning_failures:
                    self._status = NavStatus.failed(f"no_route: {err}")
                    return self._stop()
                if self._path is None:
                    return self._stop()
            self._last_plan_t = obs.t

        preferred, reached, carrot = self._follower.compute(est, self._path)
        if reached:
            self._status = NavStatus.succeeded()
            return self._stop()
        carrot_base = transform_points(inverse(est), np.asarray(carrot, dtype=np.float64)[None, :])[0]
        cmd = self._dwa.compute(self._last_cmd.v, self._last_cmd.w, carrot_base, obstacles, preferred)
        self._last_cmd = cmd
        return cmd

    def _needs_plan(self, t: float, est: np.ndarray) -> bool:
        cfg = self.config
        return replan_due(self._path, est, t - self._last_plan_t, cfg.replan_period_s, cfg.replan_deviation)

    def _stop(self) -> Command:
        self._last_cmd = Command()
        return self._last_cmd

    # -- introspection -----------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self._est is None else self._est.copy()

    def telemetry(self) -> dict:
        out: dict = {}
        if self._mcl is not None:
            out["particles"] = self._mcl.particles
        if self._path is not None:
            out["path"] = self._path
        return out

    def figures(self) -> dict[str, float]:
        return {"replans": float(self._replans)}
