"""A local obstacle memory and a detour planner toward the route.

The ``topometric`` method's local level heads for a region exit or the next
guide point through the dynamic window, which sees only the current scan.
Where furniture or cubicles the plan lacks stand on the nominal path, the
exit toward the guide point can be a 0.9 m cubicle opening with a desk
behind it, and the robot goes in, finds no way on and stays.
:class:`ObstacleMemory` is the paper's local SLAM map between nodes
reduced to what the local planner needs: a log-odds grid in the odometry
frame, hits at the beams' end points and misses along them (so people who
walked on are cleared), and :func:`plan_detour` searches it (Dijkstra,
scikit-image ``MCP_Geometric``) from the robot to the guide points ahead,
choosing the one with the least ``path cost + route length left from it``:
a guide point inside furniture is not reachable, one behind a cubicle
cluster is reached round the cluster when that is shorter than the way the
robot already found closed.

Everything is in the odometry frame [m], where the memory stays consistent
however the map estimate is corrected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError
from toponav.core.se2 import transform_points
from toponav.core.types import LaserScan


@dataclass(frozen=True)
class LocalMapConfig:
    """Parameters of :class:`ObstacleMemory` and :func:`plan_detour`.

    Parameters
    ----------
    cell
        Cell size [m].
    max_range
        Beams are traced this far [m] (shorter ones to their end point).
    beam_step
        Every this many beams are traced.
    hit, miss, clamp
        Log-odds added at an end point, taken along a beam, and their bounds ``(lo, hi)``.
    occupied
        Log-odds above which a cell is an obstacle.
    window
        Half side [m] of the square searched around the robot.
    inflation
        A cell within this distance [m] of an obstacle is not passable (the robot radius plus a margin).
    cost_scaling, cost_weight
        Beyond ``inflation`` a cell costs ``1 + cost_weight * exp(-cost_scaling (d - inflation))``
        per metre: paths keep off obstacles where there is room.
    unknown_cost
        Cost per metre of a cell the scans never reached (seen free ones cost 1).
    snap
        A target inside an obstacle's inflation is reached at the cheapest cell within this distance [m].
    """

    cell: float = 0.1
    max_range: float = 8.0
    beam_step: int = 2
    hit: float = 0.9
    miss: float = 0.4
    clamp: tuple[float, float] = (-2.0, 3.5)
    occupied: float = 0.6
    window: float = 10.0
    inflation: float = 0.35
    cost_scaling: float = 3.0
    cost_weight: float = 5.0
    unknown_cost: float = 3.0
    snap: float = 0.6

    def __post_init__(self) -> None:
        for name in ("cell", "max_range", "hit", "miss", "window", "inflation", "cost_scaling", "snap"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"local_map.{name} must be positive, got {v!r}")
        if not (isinstance(self.beam_step, int) and self.beam_step >= 1):
            raise ConfigError(f"local_map.beam_step must be an integer >= 1, got {self.beam_step!r}")
        lo, hi = self.clamp
        if not lo < 0 < hi:
            raise ConfigError(f"local_map.clamp must be (lo, hi) with lo < 0 < hi, got {self.clamp!r}")
        if not 0 < self.occupied < hi:
            raise ConfigError(f"local_map.occupied must be in (0, clamp[1]), got {self.occupied!r}")
        if not (self.cost_weight >= 0 and self.unknown_cost >= 1):
            raise ConfigError("local_map.cost_weight must be >= 0 and unknown_cost >= 1")


class ObstacleMemory:
    """Log-odds occupancy in the odometry frame over a fixed rectangle.

    Parameters
    ----------
    bounds
        ``(xmin, xmax, ymin, ymax)`` [m] of the odometry frame covered.
    config
        Parameters.
    """

    def __init__(self, bounds, config: LocalMapConfig | None = None) -> None:
        self.config = cfg = config or LocalMapConfig()
        xmin, xmax, ymin, ymax = (float(b) for b in bounds)
        if not (xmax > xmin and ymax > ymin):
            raise ConfigError(f"empty bounds {bounds!r}")
        self.origin = np.array([xmin, ymin])
        self.shape = (int(math.ceil((ymax - ymin) / cfg.cell)), int(math.ceil((xmax - xmin) / cfg.cell)))
        self.logodds = np.zeros(self.shape, dtype=np.float32)
        self.seen = np.zeros(self.shape, dtype=bool)

    def cell_of(self, xy) -> np.ndarray:
        """``(..., 2)`` integer ``(row, col)`` of odometry-frame points (not clipped)."""
        p = np.asarray(xy, dtype=np.float64)
        return np.floor((p[..., ::-1] - self.origin[::-1]) / self.config.cell).astype(np.int64)

    def center_of(self, rc) -> np.ndarray:
        """``(..., 2)`` odometry-frame centres of cells ``(row, col)``."""
        rc = np.asarray(rc, dtype=np.float64)
        return self.origin + (rc[..., ::-1] + 0.5) * self.config.cell

    def _flat(self, rc: np.ndarray) -> np.ndarray:
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < self.shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < self.shape[1])
        rc = rc[ok]
        return np.unique(rc[:, 0] * self.shape[1] + rc[:, 1])

    def add_scan(self, odom_pose, scan: LaserScan) -> None:
        """Trace ``scan`` taken at odometry pose ``odom_pose`` ``(3,)``: misses along the beams, hits at their ends."""
        cfg = self.config
        order = np.argsort(scan.angles, kind="stable")[:: cfg.beam_step]
        r = np.asarray(scan.ranges, dtype=np.float64)[order]
        valid = np.isfinite(r) & (r >= scan.range_min)
        hit = valid & (r < 0.99 * scan.range_max) & (r <= cfg.max_range)
        reach = np.where(valid, np.minimum(r, cfg.max_range), 0.0)
        ang = np.asarray(scan.angles, dtype=np.float64)[order]
        T = np.asarray(scan.T_base_laser, dtype=np.float64)
        pose = np.asarray(odom_pose, dtype=np.float64)
        # Beam directions and the laser's position in the odometry frame.
        lx = transform_points(pose, T[None, :2])[0]
        phi = ang + T[2] + pose[2]
        step = 0.7 * cfg.cell
        t = np.arange(0.0, cfg.max_range, step)
        free = t[None, :] < (reach[:, None] - 0.75 * cfg.cell)
        px = lx[0] + t[None, :] * np.cos(phi)[:, None]
        py = lx[1] + t[None, :] * np.sin(phi)[:, None]
        miss = self._flat(self.cell_of(np.stack([px[free], py[free]], axis=-1)))
        ends = np.stack([lx[0] + r[hit] * np.cos(phi[hit]), lx[1] + r[hit] * np.sin(phi[hit])], axis=-1)
        hits = self._flat(self.cell_of(ends))
        miss = np.setdiff1d(miss, hits, assume_unique=True)
        flat = self.logodds.reshape(-1)
        flat[miss] -= cfg.miss
        flat[hits] += cfg.hit
        np.clip(flat, cfg.clamp[0], cfg.clamp[1], out=flat)
        seen = self.seen.reshape(-1)
        seen[miss] = True
        seen[hits] = True

    def occupied(self) -> np.ndarray:
        """Boolean obstacle mask."""
        return self.logodds > self.config.occupied


@dataclass(frozen=True)
class Detour:
    """A path found by :func:`plan_detour`.

    Attributes
    ----------
    path
        ``(P, 2)`` odometry-frame points from the robot to the chosen target.
    target
        Index of the chosen target.
    cost
        Path cost [m] to it plus its route length left.
    """

    path: np.ndarray
    target: int
    cost: float


def plan_detour(memory: ObstacleMemory, start_xy, targets_xy, remaining) -> Detour | None:
    """The cheapest way from ``start_xy`` to the route: over ``targets_xy`` ``(K, 2)`` (odometry frame)
    minimising the path cost plus ``remaining`` ``(K,)`` [m], the route length left from each.

    Targets outside the window around the start are ignored. None when no target is reachable.
    """
    cfg = memory.config
    start = np.asarray(start_xy, dtype=np.float64).reshape(2)
    tg = np.asarray(targets_xy, dtype=np.float64).reshape(-1, 2)
    rem = np.asarray(remaining, dtype=np.float64).reshape(-1)
    if len(tg) != len(rem):
        raise ConfigError(f"targets ({len(tg)}) and remaining ({len(rem)}) differ in length")
    if len(tg) == 0:
        return None
    c0 = memory.cell_of(start)
    h = int(math.ceil(cfg.window / cfg.cell))
    r0, r1 = max(c0[0] - h, 0), min(c0[0] + h + 1, memory.shape[0])
    q0, q1 = max(c0[1] - h, 0), min(c0[1] + h + 1, memory.shape[1])
    if not (r0 <= c0[0] < r1 and q0 <= c0[1] < q1):
        return None
    occ = memory.logodds[r0:r1, q0:q1] > cfg.occupied
    seen = memory.seen[r0:r1, q0:q1]
    d = ndimage.distance_transform_edt(~occ) * cfg.cell if occ.any() else np.full(occ.shape, np.inf)
    cost = np.where(seen, 1.0, cfg.unknown_cost) + cfg.cost_weight * np.exp(
        -cfg.cost_scaling * np.maximum(d - cfg.inflation, 0.0)
    )
    cost = np.where(d < cfg.inflation, np.inf, cost)
    s = (int(c0[0] - r0), int(c0[1] - q0))
    # The robot may stand within the inflation of a wall it is beside: let it leave.
    rows, cols = np.mgrid[r0:r1, q0:q1]
    near = np.hypot(rows - c0[0], cols - c0[1]) * cfg.cell
    leave = (near <= cfg.inflation + cfg.cell) & ~occ
    cost = np.where(leave & ~np.isfinite(cost), 10.0, cost)
    from skimage.graph import MCP_Geometric

    mcp = MCP_Geometric(cost, fully_connected=True)
    acc, _ = mcp.find_costs([s])
    acc = acc * cfg.cell
    tc = memory.cell_of(tg) - np.array([r0, q0])
    k_snap = int(math.ceil(cfg.snap / cfg.cell))
    best, best_j, best_cell = np.inf, -1, None
    for j, (rr, cc) in enumerate(tc):
        if not (0 <= rr < occ.shape[0] and 0 <= cc < occ.shape[1]):
            continue
        a0, a1 = max(rr - k_snap, 0), min(rr + k_snap + 1, occ.shape[0])
        b0, b1 = max(cc - k_snap, 0), min(cc + k_snap + 1, occ.shape[1])
        sub = acc[a0:a1, b0:b1]
        if not np.isfinite(sub).any():
            continue
        i = int(np.argmin(np.where(np.isfinite(sub), sub, np.inf)))
        ii, jj = divmod(i, sub.shape[1])
        # A snapped cell costs its distance from the target too.
        snap_d = math.hypot(a0 + ii - rr, b0 + jj - cc) * cfg.cell
        total = float(sub[ii, jj]) + snap_d + float(rem[j])
        if total < best:
            best, best_j, best_cell = total, j, (a0 + ii, b0 + jj)
    if best_cell is None:
        return None
    cells = np.asarray(mcp.traceback(best_cell), dtype=np.float64) + np.array([r0, q0])
    return Detour(memory.center_of(cells), best_j, best)


def carrot(path_xy, distance: float) -> np.ndarray:
    """The point ``distance`` [m] along a polyline ``(P, 2)`` (its end when shorter)."""
    p = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    if len(p) == 1:
        return p[0].copy()
    seg = np.hypot(*np.diff(p, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if distance >= s[-1]:
        return p[-1].copy()
    k = int(np.searchsorted(s, distance, side="right")) - 1
    t = (distance - s[k]) / max(seg[k], 1e-12)
    return p[k] + t * (p[k + 1] - p[k])


__all__ = ["Detour", "LocalMapConfig", "ObstacleMemory", "carrot", "plan_detour"]
