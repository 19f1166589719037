"""People walking in the simulated world: moving discs the lidar sees and the robot must not hit.

Each person is a disc of radius ``radius`` (0.25 m) walking at its own speed
(drawn from ``speed``, 0.5..1.0 m/s) along a free-space path (A* on the
world's free space for the disc plus a margin) from where it stands to a
random free point, then on to the next one. People are polite:

- a person never takes a step that would bring it within ``yield_gap``
  (0.75 m, surface to surface, about 1 m centre to robot edge) of the robot,
  unless the step takes it farther from the robot; it stands still instead;
- a person that has stood for ``replan_after_s`` (3 s) picks a new goal
  whose path leads away from the robot (its points 0.2 m and 1 m on are
  farther from the robot than the person is), so that it walks away from a robot that
  waits in front of it instead of standing for ever where every way on
  passes the robot (a corridor the robot blocks).

So a person never walks into the robot: every contact is the robot driving
into someone (standing, or walking past). People do not avoid each other
(their discs may overlap); nothing else is modelled (no groups, no
acceleration).

:class:`Crowd` holds the people and steps them; :class:`CrowdedWorld` wraps a
:class:`~toponav.sim.world.World` so that the robot's collision checks see
them; :meth:`Crowd.cast` intersects lidar beams with them. Everything random
draws from the ``rng`` the crowd is given (the simulator spawns a stream of
its own for it), so the same seed gives the same walks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError, NoRoute
from toponav.planning.grid_search import astar_grid
from toponav.sim._world_kernels import arc_samples
from toponav.sim.world import World

# Goals tried for a path that leads away from a robot a person has been waiting for.
_AWAY_TRIES = 12


def _leads_away(path: np.ndarray, robot_xy: np.ndarray, ahead=(0.2, 1.0)) -> bool:
    """Whether the points ``ahead`` [m] along ``path`` ``(K, 2)`` are all farther from ``robot_xy`` than its start."""
    if len(path) < 2:
        return False
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    x = np.interp(np.minimum(ahead, cum[-1]), cum, path[:, 0])
    y = np.interp(np.minimum(ahead, cum[-1]), cum, path[:, 1])
    d0 = float(np.hypot(*(path[0] - robot_xy)))
    return bool(np.all(np.hypot(x - robot_xy[0], y - robot_xy[1]) > d0))


@dataclass(frozen=True)
class PeopleConfig:
    """People walking in the world.

    Parameters
    ----------
    count
        Number of people (0: none).
    speed
        ``(lo, hi)`` walking speed [m/s]; each person draws its own, uniformly.
    radius
        Disc radius [m] of a person.
    yield_gap
        A person does not step closer than this gap [m] (between the discs'
        edges) to the robot, unless the step takes it away from the robot.
    replan_after_s
        A person that has stood still this long [s] picks a new goal.
    margin
        Extra clearance [m] beyond ``radius`` that people keep from walls and furniture.
    keep_away
        People start at least this far [m] from the robot's start.
    min_trip
        Goals are at least this far [m] (straight line) from where a person is, when possible.
    """

    count: int = 0
    speed: tuple[float, float] = (0.5, 1.0)
    radius: float = 0.25
    yield_gap: float = 0.75
    replan_after_s: float = 3.0
    margin: float = 0.05
    keep_away: float = 2.0
    min_trip: float = 5.0

    def __post_init__(self) -> None:
        if not (isinstance(self.count, int) and self.count >= 0):
            raise ConfigError(f"people count must be an integer >= 0, got {self.count!r}")
        lo, hi = (float(v) for v in self.speed)
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise ConfigError(f"people speed must be (lo, hi) with 0 < lo <= hi [m/s], got {self.speed!r}")
        for name in ("radius", "replan_after_s"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"people {name} must be positive, got {v!r}")
        for name in ("yield_gap", "margin", "keep_away", "min_trip"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ConfigError(f"people {name} must be >= 0, got {v!r}")


class Crowd:
    """People walking in a world (see the module docstring).

    Parameters
    ----------
    config
        How many, how fast, how polite.
    world
        The static ground truth they walk in.
    rng
        Source of their start points, goals and speeds.
    robot_xy
        ``(2,)`` the robot's start position [m] (world frame); people start
        ``keep_away`` from it. They walk in the largest connected part of the
        free space (for their disc plus ``margin``): the corridors and the
        rooms whose doors they fit through.

    Raises
    ------
    ConfigError
        When the world has no free space for a person near the robot.
    """

    def __init__(self, config: PeopleConfig, world: World, rng: np.random.Generator, robot_xy) -> None:
        self.config = config
        self.world = world
        self.rng = rng
        geom = world.grid.geometry
        self._geom = geom
        r = config.radius + config.margin
        free = world.free_space(r)
        lab, n_lab = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
        rxy = np.asarray(robot_xy, dtype=np.float64)[:2]
        # The largest connected free space: the corridors, where people walk (a room behind a
        # narrow door may be cut off for a disc with margin).
        if n_lab > 0:
            sizes = np.bincount(lab.ravel())
            sizes[0] = 0
            self._free = lab == int(sizes.argmax())
        else:
            self._free = free
        cells = np.argwhere(self._free)
        if config.count > 0 and len(cells) == 0:
            raise ConfigError(f"the world has no free space for a person of radius {config.radius} m")
        self._cells = cells
        self._cells_xy = geom.cell_to_world(cells) if len(cells) else np.zeros((0, 2))
        self._cost = np.where(self._free, 1.0, np.inf)
        n = config.count
        self.radii = np.full(n, float(config.radius))
        self.speeds = rng.uniform(config.speed[0], config.speed[1], n) if n else np.zeros(0)
        far = np.hypot(*(self._cells_xy - rxy).T) >= config.keep_away if len(cells) else np.zeros(0, bool)
        # Far from the robot's start; if nowhere is, as far as it gets.
        pool = np.flatnonzero(far) if far.any() else np.argsort(-np.hypot(*(self._cells_xy - rxy).T))[: max(n, 1)]
        self.positions = np.zeros((n, 2))
        for i in range(n):
            self.positions[i] = self._cells_xy[pool[int(rng.integers(len(pool)))]]
        self._paths: list[np.ndarray] = [np.zeros((0, 2))] * n
        self._s = np.zeros(n)
        self._stood = np.zeros(n)
        self.replans = 0
        for i in range(n):
            self._new_goal(i)

    def __len__(self) -> int:
        return len(self.positions)

    def _new_goal(self, i: int, away_from=None) -> None:
        """Plan person ``i`` a path from where it stands to a random free point.

        With ``away_from`` ``(x, y)`` (the robot it has been waiting for), only a
        path that leads away from there (:func:`_leads_away`) will do; when none
        of the goals tried gives one, the person stays put and tries again.
        """
        cfg = self.config
        here = self.positions[i]
        d = np.hypot(*(self._cells_xy - here).T)
        ok = np.flatnonzero(d >= cfg.min_trip)
        pool = ok if len(ok) else np.arange(len(self._cells))
        start = self._geom.world_to_cell(here[None, :])[0]
        for _ in range(5 if away_from is None else _AWAY_TRIES):
            goal = self._cells[pool[int(self.rng.integers(len(pool)))]]
            try:
                cells = astar_grid(self._cost, start, goal)
            except NoRoute:
                continue
            pts = self._geom.cell_to_world(cells)
            pts[0] = here
            if away_from is not None and not _leads_away(pts, np.asarray(away_from, dtype=np.float64)):
                continue
            self._paths[i] = pts
            self._s[i] = 0.0
            self._stood[i] = 0.0
            self.replans += 1
            return
        self._paths[i] = here[None, :].copy()
        self._s[i] = 0.0

    def place(self, i: int, xy) -> None:
        """Put person ``i`` at ``xy`` ``(2,)`` [m]; it walks on from there to a new goal."""
        self.positions[i] = np.asarray(xy, dtype=np.float64)[:2]
        self._paths[i] = self.positions[i][None, :].copy()
        self._s[i] = 0.0
        self._stood[i] = 0.0

    def _advance(self, i: int, step: float) -> np.ndarray:
        """Where person ``i`` would be after walking ``step`` [m] on along its path."""
        path = self._paths[i]
        if len(path) < 2:
            return path[-1].copy() if len(path) else self.positions[i].copy()
        seg = np.hypot(*np.diff(path, axis=0).T)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        s = min(self._s[i] + step, cum[-1])
        k = int(np.searchsorted(cum, s, side="right") - 1)
        k = min(k, len(seg) - 1)
        f = 0.0 if seg[k] <= 0 else (s - cum[k]) / seg[k]
        return path[k] + f * (path[k + 1] - path[k])

    def _path_length(self, i: int) -> float:
        path = self._paths[i]
        return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) >= 2 else 0.0

    def step(self, dt: float, robot_xy, robot_radius: float) -> None:
        """Walk everyone for ``dt`` [s], yielding to the robot at ``robot_xy`` ``(2,)`` [m]."""
        cfg = self.config
        rx, ry = float(robot_xy[0]), float(robot_xy[1])
        for i in range(len(self.positions)):
            if self._s[i] >= self._path_length(i) - 1e-9:
                self._new_goal(i)
            nxt = self._advance(i, self.speeds[i] * dt)
            keep = robot_radius + self.radii[i] + cfg.yield_gap
            d_now = math.hypot(self.positions[i, 0] - rx, self.positions[i, 1] - ry)
            d_new = math.hypot(nxt[0] - rx, nxt[1] - ry)
            if d_new < keep and d_new <= d_now:
                self._stood[i] += dt
                if self._stood[i] >= cfg.replan_after_s:
                    self._new_goal(i, away_from=(rx, ry))
                continue
            self._s[i] = min(self._s[i] + self.speeds[i] * dt, self._path_length(i))
            self.positions[i] = nxt
            self._stood[i] = 0.0

    def standing(self) -> np.ndarray:
        """``(N,)`` bool: who stood still on the last step."""
        return self._stood > 0

    def clearance_xy(self, x: float, y: float) -> float:
        """Distance [m] from ``(x, y)`` to the nearest person's disc (``inf`` without people)."""
        if len(self.positions) == 0:
            return math.inf
        d = np.hypot(self.positions[:, 0] - x, self.positions[:, 1] - y) - self.radii
        return float(d.min())

    def cast(self, origin_xy, angles, max_range: float) -> np.ndarray:
        """Ranges ``(B,)`` [m] from ``origin_xy`` ``(2,)`` along world headings ``angles`` ``(B,)`` to the
        nearest person; ``inf`` where a beam meets nobody within ``max_range``. An origin inside a disc reads 0.
        """
        a = np.asarray(angles, dtype=np.float64)
        out = np.full(a.shape, np.inf)
        if len(self.positions) == 0:
            return out
        o = np.asarray(origin_xy, dtype=np.float64)[:2]
        rel = self.positions - o
        dist = np.hypot(*rel.T)
        near = dist <= max_range + self.radii
        if not near.any():
            return out
        rel, R = rel[near], self.radii[near]
        dx, dy = np.cos(a), np.sin(a)
        # |t d - c|^2 = R^2  ->  t^2 - 2 t (d.c) + |c|^2 - R^2 = 0
        b = dx[:, None] * rel[None, :, 0] + dy[:, None] * rel[None, :, 1]
        c = (rel * rel).sum(axis=1)[None, :] - R[None, :] ** 2
        disc = b * b - c
        hit = disc >= 0.0
        sq = np.sqrt(np.where(hit, disc, 0.0))
        t = np.where(c <= 0.0, 0.0, b - sq)
        t = np.where(hit & (t >= 0.0), t, np.inf)
        return t.min(axis=1)


class CrowdedWorld:
    """A :class:`~toponav.sim.world.World` with people in it, for the robot's collision checks.

    It answers :meth:`clearance_xy` and :meth:`arc_clear` as the static world
    does, with the people's discs as further obstacles, and passes every
    other attribute through to the static world.
    """

    def __init__(self, world: World, crowd: Crowd) -> None:
        self.static = world
        self.crowd = crowd

    def __getattr__(self, name: str):
        return getattr(self.static, name)

    def clearance_xy(self, x: float, y: float) -> float:
        return min(self.static.clearance_xy(x, y), self.crowd.clearance_xy(x, y))

    def arc_clear(self, pose, v: float, w: float, dt: float, radius: float, spacing: float) -> bool:
        if not self.static.arc_clear(pose, v, w, dt, radius, spacing):
            return False
        crowd = self.crowd
        if len(crowd) == 0:
            return True
        pts = arc_samples(float(pose[0]), float(pose[1]), float(pose[2]), float(v), float(w), float(dt), float(spacing))
        for px, py in pts:
            if crowd.clearance_xy(float(px), float(py)) < radius:
                return False
        return True


__all__ = ["Crowd", "CrowdedWorld", "PeopleConfig"]
