"""The ``sketch`` method: navigation on a hand-drawn sketch map.

Localization is Monte Carlo on the state (x, y, theta, a, b): the pose in the
sketch and two local scale factors along the sketch's dominant wall direction
(:class:`~toponav.localization.scale_mcl.ScaleMCL`). Planning couples a global
connectivity planner (shortest path on the sketch) with a local planner on the
current scan: the local target is the farthest global waypoint inside a window
of radius ``rho`` around the estimate, and the path to it is planned over a
grid built from the scan, which is what the robot follows.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from toponav.control.dwa import DWAConfig, DynamicWindow
from toponav.control.follower import PurePursuit, PurePursuitConfig
from toponav.core.errors import ConfigError, NoRoute, ToponavError
from toponav.core.se2 import distance, relative, transform_points
from toponav.core.types import Command, NavState, NavStatus, Observation, RobotSpec
from toponav.localization.scale_mcl import ScaleMCL, ScaleMCLConfig, scale_scan
from toponav.localization.scale_relocalize import ScaleRelocalizeConfig, ScaleRelocalizer
from toponav.maps.grid import OccupancyGrid
from toponav.maps.sketch import dominant_direction
from toponav.navigation.base import (
    Goal,
    Navigator,
    Prior,
    StartHint,
    StuckWatchdog,
    distance_to_polyline,
    register_navigator,
    replan_due,
)
from toponav.planning.grid_search import GridPlanner, GridPlannerConfig
from toponav.planning.sketch_local import ScanGridConfig, ScanGridPlanner, local_target


@dataclass(frozen=True)
class SketchConfig:
    """Parameters of the ``sketch`` method.

    Parameters
    ----------
    particles, max_beams, sigma_hit, alphas, scale_sigma, unobserved_scale_noise, laplace_scale, temperature
        Localizer settings, as in :class:`~toponav.localization.scale_mcl.ScaleMCLConfig`.
    scale_jump_rate, scale_jump_sigma, scale_reversion, virtual_min_fit
        Localizer settings, as in :class:`~toponav.localization.scale_mcl.ScaleMCLConfig`.
    rho
        Radius [sketch m] of the local window; the local target is the
        farthest waypoint of the global path inside it.
    goal_tolerance
        Distance [sketch m] from the goal at which the task is declared done.
    sketch_clearance
        Lethal radius [sketch m] of the global planner on the drawing: small,
        since the drawing's scale is unknown and a narrow drawn door must stay
        passable; only connectivity matters there.
    sketch_inflation
        Clearance [sketch m] beyond ``sketch_clearance`` over which the global
        planner prefers the middle of drawn corridors.
    replan_period_s
        Period [s] of the global replanning from the current estimate.
    replan_deviation
        Replan at once when the estimate strays this far [sketch m] from the path.
    path_switch_gain
        A periodic replan replaces the current path only when it is this much
        (relative) shorter than what is left of it, so that two near-equal
        routes do not make the robot dither between them.
    seen_memory_s
        The global planner also avoids what the scaled scans of the last this
        many seconds showed [s], each return grown by the robot's radius (in
        sketch metres): a drawn passage the robot does not fit through in the
        world closes while the robot is at it, and the route goes another way.
        0 plans on the drawing alone.
    no_progress_s
        When the route left to the goal has not shrunk 0.3 m in this long [s],
        the local target is taken to be out of reach (a drawn passage the
        robot cannot find or use): a disc of 0.5 sketch m around it is closed
        to the global planner for ``seen_memory_s`` and the route replanned.
    local_period_s
        Period [s] of the local planning on the scan.
    lookahead
        Pure-pursuit carrot distance [m] along the local path.
    max_speed
        Cruise speed [m/s]; None takes the robot's limit.
    stuck_timeout_s
        The task fails with ``stuck`` when the estimate has not moved 0.25 m in this long [s].
    max_planning_failures
        Consecutive global planning failures after which the task fails with ``no_route``.
    relocalize
        Find the robot again by scan matching over the drawing at a lattice of scales
        (:class:`~toponav.localization.scale_relocalize.ScaleRelocalizer`) when a task has
        failed, when no route can be planned from the estimate, or when the filter says
        ``lost``; a route is reported missing (``no_route``) only once the match has confirmed
        the estimate or found nothing better. False keeps the paper's filter alone.
    relocalize_turn_speed
        Turn rate [rad/s] in place while looking for a match with no route to follow.
    relocalize_goal_m
        A task that ends (a new goal arrives) with the estimate farther than this [sketch m] from
        its goal counts as failed, and the estimate is doubted.
    """

    particles: int = 2000
    max_beams: int = 60
    sigma_hit: float = 0.2
    alphas: tuple[float, float, float, float] = (0.1, 0.05, 0.1, 0.05)
    scale_sigma: float = 0.03
    unobserved_scale_noise: float = 0.1
    scale_jump_rate: float = 0.1
    scale_jump_sigma: float = 0.2
    scale_reversion: float = 0.1
    virtual_min_fit: float = 0.5
    laplace_scale: tuple[float, float] = (0.1, 0.1)
    temperature: float = 0.2
    rho: float = 3.0
    goal_tolerance: float = 0.3
    sketch_clearance: float = 0.1
    sketch_inflation: float = 0.6
    replan_period_s: float = 2.0
    replan_deviation: float = 0.8
    path_switch_gain: float = 0.1
    seen_memory_s: float = 10.0
    no_progress_s: float = 10.0
    local_period_s: float = 0.2
    lookahead: float = 0.6
    max_speed: float | None = None
    stuck_timeout_s: float = 30.0
    max_planning_failures: int = 30
    relocalize: bool = True
    relocalize_turn_speed: float = 0.4
    relocalize_goal_m: float = 2.0

    def __post_init__(self) -> None:
        for name in ("rho", "goal_tolerance", "replan_period_s", "replan_deviation", "local_period_s", "lookahead"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        if not self.seen_memory_s >= 0:
            raise ConfigError(f"seen_memory_s must be >= 0, got {self.seen_memory_s!r}")
        if not self.sketch_clearance >= 0 or not self.sketch_inflation >= 0:
            raise ConfigError("sketch_clearance and sketch_inflation must be >= 0")
        if self.max_speed is not None and not self.max_speed > 0:
            raise ConfigError(f"max_speed must be positive, got {self.max_speed!r}")

    def mcl(self) -> ScaleMCLConfig:
        return ScaleMCLConfig(
            particles=self.particles,
            max_beams=self.max_beams,
            sigma_hit=self.sigma_hit,
            alphas=tuple(self.alphas),
            scale_sigma=self.scale_sigma,
            unobserved_scale_noise=self.unobserved_scale_noise,
            scale_jump_rate=self.scale_jump_rate,
            scale_jump_sigma=self.scale_jump_sigma,
            scale_reversion=self.scale_reversion,
            virtual_min_fit=self.virtual_min_fit,
            laplace_scale=tuple(self.laplace_scale),
            temperature=self.temperature,
        )


def _rot(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


@register_navigator("sketch")
class SketchNavigator(Navigator):
    """Scale-augmented MCL + global connectivity planner + local window planner on the scan."""

    Config = SketchConfig
    priors = ("sketch",)

    def __init__(self, robot: RobotSpec, config: SketchConfig, rng: np.random.Generator) -> None:
        super().__init__(robot, config, rng)
        self._watchdog = StuckWatchdog(config.stuck_timeout_s)
        speed = min(config.max_speed or robot.max_speed, robot.max_speed)
        self._follower = PurePursuit(
            PurePursuitConfig(
                lookahead=config.lookahead,
                goal_tolerance=0.1,
                max_speed=speed,
                max_angular_speed=robot.max_angular_speed,
            )
        )
        self._dwa = DynamicWindow(DWAConfig(), robot)
        self._local = ScanGridPlanner(robot.radius, ScanGridConfig())
        self._mcl: ScaleMCL | None = None
        self._reloc: ScaleRelocalizer | None = None
        self._t = 0.0
        self._planner: GridPlanner | None = None
        self._thin_planner: GridPlanner | None = None
        self._start: StartHint | None = None
        self._goal: Goal | None = None
        self.direction = 0.0
        self._est: np.ndarray | None = None
        self._path: np.ndarray | None = None
        self._local_path: np.ndarray | None = None
        self._local_target: np.ndarray | None = None
        self._last_cmd = Command()

    # -- lifecycle -----------------------------------------------------------------
    def reset(self, prior: Prior, start: StartHint, goal: Goal) -> None:
        if prior.grid is None:
            raise ConfigError("method 'sketch' needs the sketch as a map (prior.map)")
        if start.pose is None:
            raise ConfigError("method 'sketch' needs the start pose on the sketch (start.known: true)")
        try:
            self.direction = float(dominant_direction(prior.grid))
        except ToponavError:
            self.direction = 0.0  # no straight walls found: keep the sketch's own axes
        self._mcl = ScaleMCL(prior.grid, self.config.mcl(), self.rng, self.direction)
        self._reloc = ScaleRelocalizer(self._mcl, ScaleRelocalizeConfig()) if self.config.relocalize else None
        self._match_now = False
        self._status = NavStatus.running()
        self._goal = None
        self._start = start
        self._initialised = False
        self._thin_planner = None
        self._seen: deque[tuple[float, np.ndarray]] = deque()
        self._closed: deque[tuple[float, np.ndarray]] = deque()
        self._last_seen_t = -np.inf
        self._planner = GridPlanner(
            prior.grid,
            self.config.sketch_clearance,
            GridPlannerConfig(
                inflation_radius=self.config.sketch_clearance + self.config.sketch_inflation, snap_radius=1.0
            ),
        )
        self._est = np.array([*np.asarray(start.pose, dtype=np.float64)[:3], 1.0, 1.0])
        self._last_cmd = Command()
        self.set_goal(goal)

    def set_goal(self, goal: Goal) -> None:
        if self._reloc is not None and self._goal is not None and self._est is not None:
            # The last task failed (its own verdict, or it was cut off away from its goal): a wrong
            # estimate is the likeliest cause, and it would doom this one.
            st = self._status.state
            away = float(distance(self._est[:3], self._goal.position)) > self.config.relocalize_goal_m
            if st is NavState.FAILED or (st is not NavState.SUCCEEDED and away):
                self._doubt("task_failed")
        self._noroute_doubt = False
        self._goal = goal
        self._path = None
        self._progress = 0
        self._last_plan_t = -np.inf
        self._last_local_t = -np.inf
        self._plan_failures = 0
        self._replans = 0
        self._local_failures = 0
        self._best_rest = np.inf
        self._best_rest_t = -np.inf
        self._watchdog.reset()
        self._status = NavStatus.running()

    # -- control cycle ---------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        assert self._mcl is not None and self._goal is not None and self._start is not None, "reset() first"
        if self._status.done:
            return self._stop()
        if not self._initialised:
            self._mcl.init_pose(
                np.asarray(self._start.pose, dtype=np.float64),
                np.asarray(self._start.std, dtype=np.float64),
                scan=obs.scan,
            )
            self._initialised = True
        self._t = float(obs.t)
        updated = self._mcl.update(obs.odom, obs.scan)
        if self._reloc is not None:
            keyframe = self._reloc.observe(obs.odom, obs.scan)
            if updated and self._reloc.judge(obs.t):
                self._match_now = True  # a doubt that started now: match at once
            if keyframe and self._reloc.check(obs.t):
                self._match_now = True
            if self._reloc.doubting and (keyframe or self._match_now):
                self._match_now = False
                if self._reloc.step(obs.t):
                    self._after_reseed()
        est = self._mcl.estimate()
        self._est = est
        pose = est[:3]

        if float(distance(pose, self._goal.position)) <= self.config.goal_tolerance:
            if self._reloc is not None and self._reloc.doubting:
                # "Arrived" by an estimate in doubt: stand and look until the match settles it.
                self._last_cmd = Command(0.0, self.config.relocalize_turn_speed)
                return self._last_cmd
            self._status = NavStatus.succeeded()
            return self._stop()
        if self._watchdog.stuck(obs.t, pose):
            self._status = NavStatus.failed(self._watchdog.reason())
            return self._stop()

        if self.config.seen_memory_s > 0 and obs.scan is not None and obs.t - self._last_seen_t >= 1.0:
            self._remember(obs, est)
        force = self._check_progress(obs.t, pose)
        if force or self._needs_plan(obs.t, pose):
            try:
                new, blocked = self._plan_global(pose[:2], obs.t)
                blocked = blocked or force
                if blocked or not self._keep_path(new, pose):
                    self._path, self._progress = new, 0
                    self._replans += 1
                self._plan_failures = 0
            except NoRoute as err:
                self._plan_failures += 1
                if self._reloc is not None and not self._noroute_doubt:
                    # No route from the estimate: first ask whether the estimate is where the robot is.
                    self._noroute_doubt = True
                    self._doubt("no_route")
                if self._reloc is not None and self._reloc.doubting:
                    self._plan_failures = 0
                elif self._plan_failures >= self.config.max_planning_failures:
                    self._status = NavStatus.failed(f"no_route: {err}")
                    return self._stop()
                if self._path is None:
                    if self._reloc is not None and self._reloc.doubting:
                        # Nothing to follow: turn in place so that new views reach the matcher.
                        self._last_cmd = Command(0.0, self.config.relocalize_turn_speed)
                        return self._last_cmd
                    return self._stop()
            self._last_plan_t = obs.t

        if self._local_path is None or obs.t - self._last_local_t >= self.config.local_period_s - 1e-9:
            self._plan_local(obs, est)
            self._last_local_t = obs.t
        obstacles = obs.scan.points_base() if obs.scan is not None else np.zeros((0, 2))
        # The local path lives in the base frame of the instant it was planned; odometry brings it here.
        path_now = transform_points(relative(obs.odom, self._local_odom), self._local_path)
        preferred, _, carrot = self._follower.compute(np.zeros(3), path_now)
        cmd = self._dwa.compute(self._last_cmd.v, self._last_cmd.w, carrot, obstacles, preferred)
        self._last_cmd = cmd
        return cmd

    def _doubt(self, reason: str) -> None:
        assert self._reloc is not None
        if not self._reloc.doubting:
            self._reloc.doubt(self._t, reason)
            self._match_now = True

    def _after_reseed(self) -> None:
        """The filter moved to a global match: what was planned or remembered at the old estimate goes."""
        self._path = None
        self._progress = 0
        self._last_plan_t = -np.inf
        self._plan_failures = 0
        self._local_path = None
        self._seen.clear()
        self._closed.clear()
        self._best_rest, self._best_rest_t = np.inf, -np.inf
        self._watchdog.reset()

    def _remember(self, obs: Observation, est: np.ndarray) -> None:
        """Keep the scaled scan's returns near the robot, in the sketch, for :meth:`_plan_global`."""
        pts = obs.scan.points_base()
        pts = pts[np.hypot(*pts.T) <= self.config.rho + 1.0] if len(pts) else pts
        self._seen.append((obs.t, scale_scan(pts, est[:3], est[3], est[4], self.direction)))
        self._last_seen_t = obs.t
        while self._seen and obs.t - self._seen[0][0] > self.config.seen_memory_s:
            self._seen.popleft()

    def _check_progress(self, t: float, pose: np.ndarray) -> bool:
        """Close the local target's surroundings when the route to the goal has stopped shrinking."""
        if self._path is None:
            return False
        i = self._closest(self._path, pose[:2])
        rest = float(np.sum(np.hypot(*np.diff(self._path[i:], axis=0).T)))
        rest += float(np.hypot(*(self._path[i] - pose[:2])))
        if rest < self._best_rest - 0.3 or not np.isfinite(self._best_rest_t):
            self._best_rest, self._best_rest_t = rest, t
            return False
        if t - self._best_rest_t < self.config.no_progress_s or self._local_target is None:
            return False
        self._closed.append((t, np.asarray(self._local_target, dtype=np.float64).copy()))
        self._best_rest, self._best_rest_t = np.inf, -np.inf
        return True

    def _seen_planner(self, t: float) -> GridPlanner | None:
        """A planner on the drawing plus the remembered returns, each grown by the robot's radius."""
        while self._closed and t - self._closed[0][0] > self.config.seen_memory_s:
            self._closed.popleft()
        pts = [p for _, p in self._seen if len(p)]
        if not pts and not self._closed:
            return None
        grid = self._planner.grid
        geo = grid.geometry

        def discs(points: np.ndarray, radius: float) -> np.ndarray:
            r = max(0, int(np.ceil(radius / geo.resolution)))
            dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
            inside = dy**2 + dx**2 <= r * r
            off = np.stack([dy[inside], dx[inside]], axis=-1)
            return (geo.world_to_cell(points)[:, None, :] + off[None, :, :]).reshape(-1, 2)

        scale = float(np.max(self._est[3:5])) if self._est is not None else 1.0
        parts = [np.zeros((0, 2), dtype=np.int64)]
        if pts:
            parts.append(discs(np.vstack(pts), self.robot.radius * scale - self.config.sketch_clearance))
        if self._closed:
            parts.append(discs(np.array([c for _, c in self._closed]), 0.5))
        cells = np.vstack(parts)
        cells = cells[np.all((cells >= 0) & (cells < np.array(geo.shape)), axis=1)]
        data = grid.data.copy()
        cells = cells[grid.free[cells[:, 0], cells[:, 1]]]
        data[cells[:, 0], cells[:, 1]] = 100
        return GridPlanner(OccupancyGrid(data, geo), self._planner.robot_radius, self._planner.config)

    def _plan_global(self, xy: np.ndarray, t: float) -> tuple[np.ndarray, bool]:
        """Shortest path on the sketch, and whether the current path runs into what the robot has seen.

        Planned around the remembered returns when it can, on the drawing
        alone when that fails, and where a drawn passage is too narrow for the
        lethal radius, on the ink alone.
        """
        seen = self._seen_planner(t) if self.config.seen_memory_s > 0 else None
        if seen is not None:
            try:
                path = seen.plan(xy, self._goal.position)
                return path, self._runs_into(seen, xy)
            except NoRoute:
                pass
        try:
            return self._planner.plan(xy, self._goal.position), False
        except NoRoute:
            if self._thin_planner is None:
                self._thin_planner = GridPlanner(
                    self._planner.grid, 0.0, GridPlannerConfig(inflation_radius=self.config.sketch_inflation)
                )
            return self._thin_planner.plan(xy, self._goal.position), False

    def _runs_into(self, planner: GridPlanner, xy: np.ndarray) -> bool:
        """Whether the current path, within the window ahead, crosses a cell ``planner`` finds lethal."""
        if self._path is None:
            return False
        ahead = self._path[self._progress :]
        near = ahead[np.hypot(*(ahead - xy).T) <= self.config.rho]
        if len(near) < 2:
            return False
        rc = planner.grid.geometry.world_to_cell(near[1:])
        ok = np.all((rc >= 0) & (rc < np.array(planner.grid.shape)), axis=1)
        return bool(np.any(planner.lethal[rc[ok, 0], rc[ok, 1]]))

    def _keep_path(self, new: np.ndarray, pose: np.ndarray) -> bool:
        """Hysteresis: keep the current path unless the new one is clearly shorter or the robot left it."""
        old = self._path
        if old is None or distance_to_polyline(pose[:2], old) > self.config.replan_deviation:
            return False
        i = self._closest(old, pose[:2])
        rest = float(np.sum(np.hypot(*np.diff(old[i:], axis=0).T))) + float(np.hypot(*(old[i] - pose[:2])))
        length = float(np.sum(np.hypot(*np.diff(new, axis=0).T)))
        return length >= (1.0 - self.config.path_switch_gain) * rest

    def _closest(self, path: np.ndarray, xy: np.ndarray) -> int:
        """Index of the path vertex nearest ``xy`` at or after the progress so far (a path may double back)."""
        ahead = path[self._progress :]
        k = self._progress + int(np.argmin(np.hypot(*(ahead - xy).T)))
        self._progress = k
        return k

    def _plan_local(self, obs: Observation, est: np.ndarray) -> None:
        """Local target in the window, brought to ``base_link`` through the local scale; path on the scan."""
        pose = est[:3]
        ahead = self._path[self._closest(self._path, pose[:2]) :]
        i = local_target(ahead, pose[:2], self.config.rho)
        self._local_target = ahead[i]
        # The target, then the waypoints before it back to the robot: the first the scan shows room for is used.
        target_base = self.map_to_base(ahead[i::-1][:: max(1, int(round(0.25 / self._step(ahead))))], est)
        if obs.scan is not None:
            scan = obs.scan
            r = np.where(np.isfinite(scan.ranges), scan.ranges, scan.range_max)
            hit = scan.valid()
            ends = transform_points(
                scan.T_base_laser, np.stack([r * np.cos(scan.angles), r * np.sin(scan.angles)], axis=-1)
            )
        else:
            ends, hit = np.zeros((0, 2)), np.zeros(0, dtype=bool)
        old = None
        if self._local_path is not None and self._local_failures == 0:
            old = transform_points(relative(obs.odom, self._local_odom), self._local_path)
            k = int(np.argmin(np.hypot(*old.T)))
            old = np.vstack([np.zeros(2), old[k + 1 :]])
        try:
            new = self._local.plan(ends, hit, target_base)
            self._local_failures = 0
            # Hysteresis: a new path that goes round the other side of something for about the same cost would
            # make the robot turn back and forth; the old one stays while it is clear and not much dearer.
            if (
                old is not None
                and len(old) >= 2
                and float(np.hypot(*(old[-1] - new[-1]))) < 0.5
                and self._local.path_cost(old) <= (1.0 + self.config.path_switch_gain) * self._local.path_cost(new)
            ):
                new = old
            self._local_path = new
        except NoRoute:
            self._local_failures += 1
            self._local_path = np.vstack([np.zeros(2), target_base[0]])
        self._local_odom = np.asarray(obs.odom, dtype=np.float64).copy()
        self._follower.reset()

    @staticmethod
    def _step(path: np.ndarray) -> float:
        """Typical spacing [sketch m] of the path's waypoints."""
        return float(np.median(np.hypot(*np.diff(path, axis=0).T))) if len(path) > 1 else 1.0

    def map_to_base(self, points_map: np.ndarray, est: np.ndarray | None = None) -> np.ndarray:
        """Sketch points ``(N, 2)`` to ``base_link`` [m] through the estimated local scale."""
        e = self._est if est is None else est
        R = _rot(self.direction)
        M_inv = R @ np.diag([1.0 / e[3], 1.0 / e[4]]) @ R.T
        d = (np.asarray(points_map, dtype=np.float64) - e[:2]) @ M_inv.T
        return d @ _rot(-e[2]).T

    def _needs_plan(self, t: float, pose: np.ndarray) -> bool:
        cfg = self.config
        return replan_due(self._path, pose, t - self._last_plan_t, cfg.replan_period_s, cfg.replan_deviation)

    def _stop(self) -> Command:
        self._last_cmd = Command()
        return self._last_cmd

    # -- introspection -----------------------------------------------------------------
    def estimate(self) -> np.ndarray | None:
        return None if self._est is None else self._est[:3].copy()

    def trace(self) -> dict[str, float]:
        if self._est is None:
            return {}
        return {"scale_a": float(self._est[3]), "scale_b": float(self._est[4])}

    def localizer_state(self) -> str | None:
        """The scale MCL's verdict (``tracking`` / ``uncertain`` / ``lost``); None before reset."""
        return None if self._mcl is None else self._mcl.state.value

    def telemetry(self) -> dict:
        out: dict = {"direction": self.direction}
        if self._mcl is not None:
            out["particles"] = self._mcl.particles[:, :3]
            out["scales"] = self._mcl.particles[:, 3:5]
        if self._path is not None:
            out["path"] = self._path
        if self._local_target is not None:
            out["local_target"] = self._local_target
        return out

    def figures(self) -> dict[str, float]:
        out = {"replans": float(self._replans)}
        if self._reloc is not None:
            ev = [e.kind for e in self._reloc.events]
            out["doubts"] = float(ev.count("doubt"))
            out["reseeds"] = float(ev.count("reseed"))
            out["global_matches"] = float(self._reloc.n_matches)
        if self._est is not None:
            out["scale_a"] = float(self._est[3])
            out["scale_b"] = float(self._est[4])
        return out
