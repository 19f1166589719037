"""The local side of sketch navigation: the window rule and a planner on the current scan.

The sketch's global connectivity planner gives a path on the drawing; the robot
follows the farthest waypoint of that path inside a window of radius ``rho``
around it (:func:`local_target`) and reaches it over a grid built from the
current laser scan alone (:class:`ScanGridPlanner`), so obstacles the sketch
lacks and walls drawn in the wrong place are avoided where they really are.

The scan grid is built in the robot's own metric frame (``base_link``), with
the target brought there through the estimated local scale; this is the same
grid as one built from the scaled scan in sketch coordinates, mapped back
through the local scale, and it lets the lethal zone be the robot's true
radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError, NoRoute
from toponav.planning import _sketch_local_kernels as K
from toponav.planning.grid_search import astar_grid


def local_target(path, position, rho: float, *, contiguous: bool = True) -> int:
    """Index of the local target: the farthest waypoint of ``path`` inside the window.

    Parameters
    ----------
    path
        ``(N, 2)`` waypoints [m], in the order of travel.
    position
        ``(2,)`` the robot's position [m], same frame.
    rho
        Window radius [m].
    contiguous
        Consider only the waypoints before the path first leaves the window.
        The paper takes every waypoint inside it; where the path goes round a
        thin wall and comes back into the window behind it, that target lies
        through the wall, and the robot dithers between it and the way round.
        False gives the paper's rule as written.

    Returns
    -------
    int
        The index of the waypoint within ``rho`` of ``position`` that lies
        farthest from it (the first such waypoint along the path on ties, as
        the paper picks). When no waypoint lies in the window, the nearest one.
    """
    if not (rho > 0 and np.isfinite(rho)):
        raise ConfigError(f"rho must be positive, got {rho!r}")
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        raise ConfigError("path must hold at least one waypoint")
    d = np.hypot(*(p - np.asarray(position, dtype=np.float64)[:2]).T)
    inside = d <= rho
    if not inside.any():
        return int(np.argmin(d))
    if contiguous:
        first = int(np.argmax(inside))
        out = np.flatnonzero(~inside[first:])
        if len(out):
            inside[first + int(out[0]) :] = False
    masked = np.where(inside, d, -1.0)
    return int(np.argmax(masked))  # argmax returns the first maximum


@dataclass(frozen=True)
class ScanGridConfig:
    """Parameters of :class:`ScanGridPlanner`.

    Parameters
    ----------
    resolution
        Cell size [m] of the local grid.
    margin
        The grid reaches this far [m] beyond the target in every direction.
    clearance
        Extra clearance [m] beyond the robot radius over which the cost decays.
    unseen_cost
        Cost of a cell no beam has crossed (1 for a seen free cell), so paths
        prefer space the laser has seen empty without forbidding the rest.
    weight, cost_scaling
        Extra cost ``weight * exp(-cost_scaling * (d - radius))`` at clearance ``d``.
    snap_radius
        A target in a lethal cell moves to the nearest free cell within this distance [m].
    """

    resolution: float = 0.05
    margin: float = 1.0
    clearance: float = 0.3
    unseen_cost: float = 4.0
    weight: float = 3.0
    cost_scaling: float = 5.0
    snap_radius: float = 1.0

    def __post_init__(self) -> None:
        for name in ("resolution", "margin", "snap_radius"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        for name in ("clearance", "weight", "cost_scaling"):
            v = getattr(self, name)
            if not (v >= 0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be >= 0, got {v!r}")
        if not self.unseen_cost >= 1:
            raise ConfigError(f"unseen_cost must be >= 1, got {self.unseen_cost!r}")


class ScanGridPlanner:
    """Shortest collision-free path to a nearby target over a grid made from one scan.

    Parameters
    ----------
    robot_radius
        Radius [m]: cells closer than this to a scan endpoint are lethal.
    config
        Grid parameters.
    """

    def __init__(self, robot_radius: float, config: ScanGridConfig | None = None) -> None:
        if not (robot_radius >= 0 and np.isfinite(robot_radius)):
            raise ConfigError(f"robot_radius must be >= 0, got {robot_radius!r}")
        self.robot_radius = float(robot_radius)
        self.config = config or ScanGridConfig()
        self.last_cost: np.ndarray | None = None
        self.last_origin = np.zeros(2)

    def cost_grid(self, endpoints, hits, half_size: float) -> tuple[np.ndarray, np.ndarray]:
        """The local cost grid around the robot at the origin.

        Parameters
        ----------
        endpoints
            ``(M, 2)`` beam endpoints [m] in ``base_link`` (non-finite rows ignored).
        hits
            ``(M,)`` bool: the beam returned from an obstacle (False: no return,
            the endpoint only marks free space).
        half_size
            Half the side [m] of the square grid.

        Returns
        -------
        cost, origin
            ``(n, n)`` cell costs (``inf`` lethal) and the ``(2,)`` position [m]
            of cell (0, 0)'s corner; row = y, column = x.
        """
        cfg = self.config
        res = cfg.resolution
        n = int(np.ceil(2 * half_size / res))
        origin = np.array([-half_size, -half_size])
        pts = np.asarray(endpoints, dtype=np.float64).reshape(-1, 2)
        hit = np.asarray(hits, dtype=bool).reshape(-1)
        if len(hit) != len(pts):
            raise ConfigError(f"hits must have one flag per endpoint ({len(pts)}), got {len(hit)}")

        seen = np.zeros((n, n), dtype=bool)
        occupied = np.zeros((n, n), dtype=bool)
        K.mark_beams(pts, hit, float(origin[0]), float(origin[1]), float(res), n, seen, occupied)
        cost = np.where(seen, 1.0, cfg.unseen_cost)
        if occupied.any():
            d = ndimage.distance_transform_edt(~occupied) * res
            near = d <= self.robot_radius + cfg.clearance
            cost[near] += cfg.weight * np.exp(-cfg.cost_scaling * np.maximum(d[near] - self.robot_radius, 0.0))
            cost[d < self.robot_radius] = np.inf
        self.last_cost, self.last_origin = cost, origin
        return cost, origin

    def plan(self, endpoints, hits, target) -> np.ndarray:
        """Path ``(K, 2)`` [m] in ``base_link`` from the robot (origin) to ``target``.

        ``target`` is a point ``(2,)``, or candidates ``(K, 2)`` in order of
        preference: the first one the robot fits on is taken (so a global
        waypoint that the scan shows inside a wall gives way to the one before
        it along the path), and only when none fits is the first snapped to the
        nearest free cell.

        Raises
        ------
        NoRoute
            When the robot's own cell is lethal (something within its radius)
            and no free cell lies near it, or when no free cell near the target
            connects to it.
        """
        cfg = self.config
        res = cfg.resolution
        cands = np.asarray(target, dtype=np.float64).reshape(-1, 2)
        half = max(float(np.max(np.abs(cands[0]))) + cfg.margin, cfg.margin + self.robot_radius)
        cost, origin = self.cost_grid(endpoints, hits, half)
        n = cost.shape[0]
        start = self._snap(cost, np.floor((np.zeros(2) - origin) / res).astype(np.int64)[::-1], "robot")
        rc = np.floor((cands - origin) / res).astype(np.int64)[:, ::-1]
        inside = np.all((rc >= 0) & (rc < n), axis=1)
        fits = np.zeros(len(cands), dtype=bool)
        fits[inside] = np.isfinite(cost[rc[inside, 0], rc[inside, 1]])
        if fits.any():
            goal = tuple(int(v) for v in rc[int(np.argmax(fits))])
        else:
            goal = self._snap(cost, np.clip(rc[0], 0, n - 1), "target")
        cells = astar_grid(cost, start, goal)
        path = (cells[:, ::-1] + 0.5) * res + origin
        path[0] = 0.0
        return path

    def path_cost(self, path) -> float:
        """Cost of a path ``(K, 2)`` [m] in ``base_link`` on the last cost grid.

        The integral of cell cost over its length: ``inf`` where it crosses a
        lethal cell, ``unseen_cost`` per metre outside the grid.
        """
        if self.last_cost is None:
            raise ConfigError("path_cost needs a cost grid: call plan() or cost_grid() first")
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(p) < 2:
            return 0.0
        res = self.config.resolution
        seg = np.diff(p, axis=0)
        length = np.hypot(*seg.T)
        k = np.maximum(np.ceil(length / (0.5 * res)).astype(int), 1)
        t = np.concatenate([np.arange(n) / n for n in k])
        i = np.repeat(np.arange(len(seg)), k)
        pts = p[i] + seg[i] * t[:, None]
        rc = np.floor((pts - self.last_origin) / res).astype(np.int64)[:, ::-1]
        n = self.last_cost.shape[0]
        inside = np.all((rc >= 0) & (rc < n), axis=1)
        cell = np.full(len(rc), self.config.unseen_cost)
        cell[inside] = self.last_cost[rc[inside, 0], rc[inside, 1]]
        return float(np.sum(cell * np.repeat(length / k, k)))

    def _snap(self, cost: np.ndarray, rc: np.ndarray, what: str) -> tuple[int, int]:
        r, c = int(rc[0]), int(rc[1])
        if np.isfinite(cost[r, c]):
            return r, c
        k = int(np.ceil(self.config.snap_radius / self.config.resolution))
        r0, r1 = max(r - k, 0), min(r + k + 1, cost.shape[0])
        c0, c1 = max(c - k, 0), min(c + k + 1, cost.shape[1])
        window = np.isfinite(cost[r0:r1, c0:c1])
        if not window.any():
            raise NoRoute(f"local plan: no free cell within {self.config.snap_radius:.2f} m of the {what}")
        rr, cc = np.nonzero(window)
        i = int(np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2))
        return int(rr[i] + r0), int(cc[i] + c0)
