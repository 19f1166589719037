"""A scripted teacher: drives the simulated robot along a route of places as a person with a joystick would.

The teacher may see the true pose (a person sees where the robot is): it
plans each leg between consecutive route places with A* on the true world,
bends the path by a small smooth lateral wobble where there is room, follows
it with pure pursuit (the path keeps off walls and through the middle of
doors, as a person steers) at a speed that changes every few seconds, turns on the
spot where a leg doubles back (the end of a room), and types a place's name
at the frame where the robot passes closest to it, within ``name_within``
(0.3 m). The camera records a frame every ``camera_every`` steps; the
odometry is the simulator's, with its noise.

The same world, route, spec and generator give the same run, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from toponav.control.follower import PurePursuit, PurePursuitConfig, heading_error
from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.teach import PLACE, TeachEvent, TeachRun
from toponav.core.types import CameraSpec, Command, LightingSpec, RobotSpec
from toponav.planning.grid_search import GridPlanner, GridPlannerConfig
from toponav.sim.simulator import Simulator
from toponav.sim.world import World


@dataclass(frozen=True)
class TeacherConfig:
    """How the scripted teacher drives.

    Parameters
    ----------
    speed
        ``(lo, hi)`` [m/s]: every ``speed_period_s`` a new cruising speed is drawn from it.
    speed_period_s
        How often [s] the cruising speed changes.
    wobble
        Amplitude [m] of the smooth lateral departure from the A* path.
    name_within
        A place's name is typed at the closest approach, which must be within this [m].
    camera_every
        A frame every this many simulator steps.
    dt
        Simulator step [s].
    max_leg_s
        A leg that takes longer [s] is an error (the route is not drivable).
    """

    speed: tuple[float, float] = (0.25, 0.45)
    speed_period_s: float = 4.0
    wobble: float = 0.04
    name_within: float = 0.3
    camera_every: int = 2
    dt: float = 0.1
    max_leg_s: float = 300.0

    def __post_init__(self) -> None:
        lo, hi = self.speed
        if not 0 < lo <= hi:
            raise ConfigError(f"teacher speed must be (lo, hi) with 0 < lo <= hi [m/s], got {self.speed!r}")
        if not self.name_within > 0 or not self.speed_period_s > 0 or not self.dt > 0 or not self.max_leg_s > 0:
            raise ConfigError("teacher name_within, speed_period_s, dt and max_leg_s must be positive")
        if self.wobble < 0:
            raise ConfigError(f"teacher wobble must be >= 0 [m], got {self.wobble!r}")
        if int(self.camera_every) < 1:
            raise ConfigError(f"teacher camera_every must be >= 1, got {self.camera_every!r}")


def _wobbled(path: np.ndarray, world: World, rng: np.random.Generator, amplitude: float) -> np.ndarray:
    """``path`` resampled every 5 cm and bent sideways by a smooth random offset of up to ``amplitude``."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    keep = np.r_[True, seg > 1e-9]
    path = path[keep]
    s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(path, axis=0).T))]
    if s[-1] < 0.1:
        return path
    grid = np.linspace(0.0, s[-1], max(int(s[-1] / 0.05), 2) + 1)
    pts = np.column_stack([np.interp(grid, s, path[:, 0]), np.interp(grid, s, path[:, 1])])
    if amplitude <= 0 or len(pts) < 5:
        return pts
    lat = np.zeros_like(grid)
    for _ in range(2):
        lam = rng.uniform(3.0, 8.0)
        lat += np.sin(2 * np.pi * grid / lam + rng.uniform(0, 2 * np.pi))
    # No offset at the ends: the leg still starts and ends on the places.
    lat *= amplitude / 2.0 * np.sin(np.pi * grid / grid[-1])
    tang = np.gradient(pts, axis=0)
    normal = np.column_stack([-tang[:, 1], tang[:, 0]]) / np.maximum(np.hypot(*tang.T), 1e-9)[:, None]
    moved = pts + lat[:, None] * normal
    ok = world.clearance(moved) >= 0.45
    return np.where(ok[:, None], moved, pts)


def teach(
    world: World,
    robot: RobotSpec,
    places: dict[str, np.ndarray],
    route: list[str],
    rng: np.random.Generator,
    *,
    lighting: LightingSpec | None = None,
    config: TeacherConfig | None = None,
    meta: dict | None = None,
) -> TeachRun:
    """Drive ``route`` (place names, visited in order) and record the teach run.

    Parameters
    ----------
    world
        The true world.
    robot
        The robot; it must have a camera (its lighting is replaced by ``lighting`` when given).
    places
        Place name -> ``(2,)`` world position [m].
    route
        At least two place names; consecutive names must differ.
    rng
        Source of the teacher's choices and of the simulator's noise.

    Raises
    ------
    UnknownPlace
        A route name that ``places`` lacks.
    ConfigError
        No camera, a route of fewer than two places, or a leg that cannot be driven.
    """
    cfg = config or TeacherConfig()
    if robot.camera is None:
        raise ConfigError("teaching needs a robot with a camera (robot.camera)")
    if len(route) < 2:
        raise ConfigError(f"a teach route needs at least two places, got {route!r}")
    for name in route:
        if name not in places:
            raise UnknownPlace(f"teach route: unknown place {name!r}; known: {', '.join(sorted(places))}")
    for a, b in zip(route[:-1], route[1:]):
        if a == b:
            raise ConfigError(f"teach route: place {a!r} twice in a row")
    cam: CameraSpec = robot.camera if lighting is None else replace(robot.camera, lighting=lighting)
    robot = replace(robot, camera=cam)
    # A person drives through the middle of a door and keeps off the walls: a wide, steep inflation.
    planner = GridPlanner(
        world.grid, robot.radius, GridPlannerConfig(inflation_radius=robot.radius + 1.0, weight=20.0, cost_scaling=2.0)
    )
    teacher_rng, sim_rng = rng.spawn(2)
    xy = [np.asarray(places[n], dtype=np.float64)[:2] for n in route]
    legs = [_wobbled(planner.plan(a, b), world, teacher_rng, cfg.wobble) for a, b in zip(xy[:-1], xy[1:])]
    first = legs[0][min(len(legs[0]) - 1, 10)]
    start = np.array([*xy[0], np.arctan2(first[1] - xy[0][1], first[0] - xy[0][0])])
    sim = Simulator(world, robot, start, sim_rng, dt=cfg.dt, image_every=cfg.camera_every)

    t, odom, truth, images = [], [], [], []
    events: list[TeachEvent] = []
    pending = 0  # index in route of the next name to type
    best: tuple[float, int] | None = None  # (distance, frame) of the closest approach so far

    def record() -> None:
        nonlocal pending, best
        obs = sim.observe()
        if obs.image is None or (t and obs.t <= t[-1]):
            return
        t.append(obs.t)
        odom.append(obs.odom)
        truth.append(sim.truth)
        images.append(obs.image)
        if pending >= len(route):
            return
        d = float(np.hypot(*(sim.truth[:2] - xy[pending])))
        if d <= cfg.name_within and (best is None or d < best[0]):
            best = (d, len(t) - 1)
        elif best is not None and (d > cfg.name_within or d > best[0] + 0.05):
            events.append(TeachEvent(best[1], t[best[1]], PLACE, route[pending]))
            pending, best = pending + 1, None

    speed = float(teacher_rng.uniform(*cfg.speed))
    next_change = cfg.speed_period_s
    for li, leg in enumerate(legs):
        pp = PurePursuit(
            PurePursuitConfig(
                lookahead=0.5,
                goal_tolerance=0.08,
                max_speed=cfg.speed[1],
                slow_radius=0.6,
                rotate_in_place_angle=0.6,
                min_speed=0.05,
            )
        )
        t_leg = sim.t
        # Turn on the spot towards the leg first (a room's far end: the way back).
        while abs(heading_error(sim.truth, leg[min(len(leg) - 1, 10)])) > 0.3:
            err = heading_error(sim.truth, leg[min(len(leg) - 1, 10)])
            record()
            sim.step(Command(0.0, float(np.clip(2.0 * err, -1.0, 1.0))))
            if sim.t - t_leg > cfg.max_leg_s:
                raise ConfigError(f"teach route: could not turn towards {route[li + 1]!r}")
        while True:
            if sim.t >= next_change:
                speed = float(teacher_rng.uniform(*cfg.speed))
                next_change = sim.t + cfg.speed_period_s
            cmd, reached, _ = pp.compute(sim.truth, leg)
            record()
            if reached:
                break
            scale = min(1.0, speed / max(abs(cmd.v), 1e-9)) if cmd.v > speed else 1.0
            sim.step(Command(cmd.v * scale, cmd.w * scale))
            if sim.collision_count:
                raise ConfigError(f"teach route: the teacher collided on the way to {route[li + 1]!r}")
            if sim.t - t_leg > cfg.max_leg_s:
                raise ConfigError(f"teach route: {route[li + 1]!r} not reached in {cfg.max_leg_s:.0f} s")
    # Run on a few frames so that the last name is typed at its closest approach.
    for _ in range(3 * cfg.camera_every):
        record()
        sim.step(Command(0.0, 0.0))
    if best is not None and pending < len(route):
        events.append(TeachEvent(best[1], t[best[1]], PLACE, route[pending]))
        pending += 1
    if pending < len(route):
        raise ConfigError(f"teach route: never came within {cfg.name_within} m of {route[pending]!r}")
    info = {
        "route": list(route),
        "source": "simulated teacher",
        "places_world": {n: [float(v) for v in places[n][:2]] for n in dict.fromkeys(route)},
        **(meta or {}),
    }
    return TeachRun(
        t=np.array(t),
        odom=np.array(odom),
        images=images,
        truth=np.array(truth),
        events=tuple(events),
        camera=cam,
        meta=info,
    )


__all__ = ["TeacherConfig", "teach"]
