"""Global localization by branch-and-bound scan matching over the whole map.

:class:`GlobalMatcher` finds the pose at which a point cloud (one scan, or a
few scans stacked with odometry: :class:`KeyframeEvidence`) fits the map best,
over every free place and every heading, and says how sure that is: it also
finds the best pose **elsewhere** (farther than ``exclusion_xy`` or
``exclusion_theta`` from the best) and reports the margin between the two in
nats. A corridor or a row of equal rooms gives two near-equal candidates and
a small margin; a stretch of building seen once gives one.

The search follows the branch-and-bound correlative matcher of Hess et al.
(2016, "Real-time loop closure in 2D LIDAR SLAM"): the per-cell score table
(the robust term of :class:`~toponav.localization.scan_match.ScanMatcher`,
``log(z_hit exp(-d^2 / 2 sigma^2) + z_rand) - log(z_rand)`` >= 0, on a search
grid of ``resolution``) is max-pooled over blocks of ``2^h`` cells for
``h = 0..depth``; the sum over the points of a pooled table bounds every pose
in a block, so whole blocks of the map are discarded at once and the result
is the exact best pose on the lattice (``resolution`` x ``angle_step``).
Poses must stand on a free cell.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, inverse, near, transform_points, wrap_angle
from toponav.core.types import LaserScan
from toponav.localization import _global_match_kernels as K
from toponav.localization.field_scoring import likelihood_table, score_field
from toponav.localization.scan_match import ScanMatcher, scan_points_base
from toponav.localization.scan_match_mapping import MAPPING_MATCHER
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid


@dataclass(frozen=True)
class GlobalMatchConfig:
    """Parameters of :class:`GlobalMatcher` (lengths in metres, angles in radians).

    Parameters
    ----------
    resolution
        Cell of the search lattice (the map is max-pooled to it when finer).
    angle_step
        Heading step of the lattice.
    depth
        Levels of the branch and bound: the root blocks are ``2^depth`` cells wide.
    sigma, z_hit, z_rand, max_dist
        The robust per-point score (see the module docstring) and the clip of the distance field.
    voxel
        The cloud is thinned to one point per ``voxel`` square before matching.
    max_points
        At most this many points are matched (evenly subsampled after thinning).
    min_points
        A cloud with fewer points is not matched.
    min_score
        Poses whose mean per-point score is below this share of the best possible are no match.
    effective_points
        Scores are scaled as if they came from this many independent points, so that the
        margin is a log-likelihood ratio that does not grow with the point count.
    exclusion_xy, exclusion_theta
        The second candidate lies at least this far from the best in position, or in heading.
    min_margin
        A match is **unique** when the best beats the second candidate by this many nats
        (``exp(6)`` ~ 400 : 1).
    min_fit
        ... and at least this share of the points lies within ``fit_tolerance`` of a wall.
    fit_tolerance
        Tolerance of that share.
    """

    resolution: float = 0.1
    angle_step: float = math.radians(1.0)
    depth: int = 4
    sigma: float = 0.15
    z_hit: float = 0.8
    z_rand: float = 0.2
    max_dist: float = 1.0
    voxel: float = 0.1
    max_points: int = 500
    min_points: int = 40
    min_score: float = 0.35
    effective_points: float = 60.0
    exclusion_xy: float = 1.0
    exclusion_theta: float = math.radians(30.0)
    min_margin: float = 5.0
    min_fit: float = 0.6
    fit_tolerance: float = 0.2

    def __post_init__(self) -> None:
        for name in ("resolution", "angle_step", "sigma", "z_hit", "z_rand", "max_dist", "voxel",
                     "effective_points", "exclusion_xy", "exclusion_theta", "fit_tolerance"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"global_match.{name} must be positive, got {v!r}")
        for name in ("depth", "max_points", "min_points"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ConfigError(f"global_match.{name} must be an integer >= 1, got {v!r}")
        if self.depth > 12:
            raise ConfigError(f"global_match.depth must be <= 12, got {self.depth!r}")
        if not (self.min_margin >= 0 and math.isfinite(self.min_margin)):
            raise ConfigError(f"global_match.min_margin must be >= 0, got {self.min_margin!r}")
        if not 0.0 <= self.min_score < 1.0:
            raise ConfigError(f"global_match.min_score must be in [0, 1), got {self.min_score!r}")
        if not 0.0 <= self.min_fit <= 1.0:
            raise ConfigError(f"global_match.min_fit must be in [0, 1], got {self.min_fit!r}")


@dataclass(frozen=True)
class GlobalMatch:
    """Outcome of :meth:`GlobalMatcher.match`.

    Attributes
    ----------
    pose
        ``(3,)`` best ``T_map_base`` on the lattice, or None when nothing matched.
    score
        Its score [nats, scaled to ``effective_points``].
    fit
        Share of the points within ``fit_tolerance`` of a wall at ``pose``.
    second_pose, second_score
        The best pose outside the exclusion zone of ``pose``; when none comes within
        ``2 * min_margin`` of the best, None and ``score - 2 * min_margin``.
    margin
        ``score - second_score`` [nats] (at most ``2 * min_margin``).
    unique
        ``margin >= min_margin`` and ``fit >= min_fit``.
    points
        Points matched.
    """

    pose: np.ndarray | None
    score: float
    fit: float
    second_pose: np.ndarray | None
    second_score: float
    margin: float
    unique: bool
    points: int


class GlobalMatcher:
    """Branch-and-bound matcher of ``base_link`` clouds against a whole map (see the module docstring).

    Parameters
    ----------
    grid
        The map; occupied cells are walls, free cells are where the robot may stand.
    config
        Parameters.
    """

    def __init__(self, grid: OccupancyGrid, config: GlobalMatchConfig | None = None) -> None:
        self.config = cfg = config or GlobalMatchConfig()
        self.grid = grid
        g = grid.geometry
        self._fine = LikelihoodField(grid, cfg.max_dist)
        f = max(1, int(round(cfg.resolution / g.resolution)))
        self.factor = f
        self.resolution = f * g.resolution
        self._fine_table = likelihood_table(
            self._fine, z_hit=cfg.z_hit, z_rand=cfg.z_rand, sigma_hit=cfg.sigma, form="gain"
        )
        table = self._fine_table.cells()
        rows, cols = -(-g.rows // f), -(-g.cols // f)
        self.shape = (rows, cols)
        self._table = _block_max(table, f, rows, cols, 0.0).astype(np.float32)
        stand = _block_max(grid.free.astype(np.float32), f, rows, cols, 0.0) > 0
        self._levels, self._free = _pyramid(self._table, stand.astype(np.uint8), cfg.depth)
        n = max(1, int(round(2.0 * math.pi / cfg.angle_step)))
        self.angles = np.arange(n) * (2.0 * math.pi / n)
        self._max_gain = math.log((cfg.z_hit + cfg.z_rand) / cfg.z_rand)

    # -- conversions --------------------------------------------------------------------
    def _to_grid(self, pose_map: np.ndarray) -> tuple[int, int, int]:
        g = self.grid.geometry
        rc = g.world_to_cell_float(pose_map[:2]) / self.factor
        a = int(round(float(g.yaw_to_grid(pose_map[2])) / (2.0 * math.pi) * len(self.angles))) % len(self.angles)
        return a, int(math.floor(rc[1])), int(math.floor(rc[0]))

    def _to_map(self, a: int, cx: int, cy: int) -> np.ndarray:
        g = self.grid.geometry
        xy = g.cell_to_world(np.array([(cy + 0.5) * self.factor - 0.5, (cx + 0.5) * self.factor - 0.5]))
        return np.array([xy[0], xy[1], float(wrap_angle(self.angles[a] + g.origin[2]))])

    def thin(self, points_base) -> np.ndarray:
        """The cloud ``(M, 2)`` as matched: one point per ``voxel`` square, at most ``max_points``."""
        cfg = self.config
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            return pts
        keys = np.floor(pts / cfg.voxel).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        pts = pts[np.sort(first)]
        if len(pts) > cfg.max_points:
            pts = pts[np.linspace(0, len(pts) - 1, cfg.max_points).round().astype(np.int64)]
        return pts

    # -- search -------------------------------------------------------------------------
    def _offsets(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return K.angle_offsets(
            np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]), self.angles, 1.0 / self.resolution
        )

    def _search(
        self, ox, oy, excl: np.ndarray, min_score: float, top: int | None = None
    ) -> tuple[int, int, int, float]:
        cfg = self.config
        top = cfg.depth if top is None else top
        ex_r = cfg.exclusion_xy / self.resolution
        ex_da = int(math.floor(cfg.exclusion_theta / (2.0 * math.pi) * len(self.angles)))
        rows, cols = self.shape
        a, cx, cy, s = K.bnb_search(
            self._levels, self._free, ox, oy, rows, cols, float(min_score), excl, ex_r * ex_r, ex_da, int(top)
        )
        return int(a), int(cx), int(cy), float(s)

    def match(self, points_base) -> GlobalMatch:
        """The best pose of ``points_base`` ``(M, 2)`` over the whole map, and the best elsewhere."""
        cfg = self.config
        pts = self.thin(points_base)
        m = len(pts)
        if m < cfg.min_points:
            return GlobalMatch(None, 0.0, 0.0, None, 0.0, 0.0, False, m)
        scale = cfg.effective_points / m
        ox, oy = self._offsets(pts)
        floor = cfg.min_score * self._max_gain * m  # a cloud that fits nowhere that well is no match
        a1, x1, y1, s1 = self._search(ox, oy, np.zeros((0, 3), dtype=np.int64), floor)
        if a1 < 0:
            return GlobalMatch(None, 0.0, 0.0, None, 0.0, 0.0, False, m)
        pose, r1 = self.refine(self._to_map(a1, x1, y1), pts)
        # The second candidate matters only when it comes within 2 * min_margin of the best:
        # searching above that bar prunes most of the map, and "none found" reads as that margin.
        floor2 = max(floor, s1 - 2.0 * cfg.min_margin / scale)
        a2, x2, y2, s2 = self._search(ox, oy, np.array([[a1, x1, y1]], dtype=np.int64), floor2)
        second = None
        if a2 >= 0:
            second, r2 = self.refine(self._to_map(a2, x2, y2), pts)
        else:
            r2 = r1 - 2.0 * cfg.min_margin / scale
        fit = self.fit(pose, pts)
        s1, s2 = r1, min(r2, r1)
        margin = min((s1 - s2) * scale, 2.0 * cfg.min_margin)
        unique = margin >= cfg.min_margin and fit >= cfg.min_fit
        return GlobalMatch(pose, s1 * scale, fit, second, s2 * scale, margin, bool(unique), m)

    def refine(self, pose_map, pts: np.ndarray) -> tuple[np.ndarray, float]:
        """The best pose ``(3,)`` near a lattice pose, on the map's own grid, and its raw score:
        a search over ``+-`` one lattice cell and heading step with quarter steps, so that a
        long-range point is not charged for the lattice's coarse heading."""
        half_xy, half_th = self.resolution, float(self.angles[1] - self.angles[0]) if len(self.angles) > 1 else 0.0
        ox = np.linspace(-half_xy, half_xy, 9)
        ot = np.linspace(-half_th, half_th, 9)
        gx, gy, gt = np.meshgrid(ox, ox, ot, indexing="ij")
        p = np.asarray(pose_map, dtype=np.float64)
        poses = np.ascontiguousarray(np.stack([p[0] + gx.ravel(), p[1] + gy.ravel(), p[2] + gt.ravel()], axis=1))
        out = score_field(poses, pts, self._fine_table, parallel=False)
        k = int(np.argmax(out))
        best = poses[k].copy()
        best[2] = float(wrap_angle(best[2]))
        return best, float(out[k])

    def fit(self, pose_map, points_base) -> float:
        """Share of ``points_base`` within ``fit_tolerance`` of a wall at ``pose_map``."""
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return 0.0
        d = self._fine.distance_at(transform_points(np.asarray(pose_map, dtype=np.float64), pts))
        return float(np.mean(d <= self.config.fit_tolerance))


def _block_max(a: np.ndarray, f: int, rows: int, cols: int, fill: float) -> np.ndarray:
    if f == 1:
        return a.copy()
    p = np.full((rows * f, cols * f), fill, dtype=a.dtype)
    p[: a.shape[0], : a.shape[1]] = a
    return p.reshape(rows, f, cols, f).max(axis=(1, 3))


def _pyramid(table: np.ndarray, stand: np.ndarray, depth: int) -> tuple[np.ndarray, np.ndarray]:
    """Max-pooled tables and standing masks of every level, padded ``2^depth - 1`` cells on the low sides."""
    pad = (1 << depth) - 1
    rows, cols = table.shape
    levels = np.zeros((depth + 1, rows + pad, cols + pad), dtype=np.float32)
    free = np.zeros((depth + 1, rows + pad, cols + pad), dtype=np.uint8)
    levels[0, pad:, pad:] = table
    free[0, pad:, pad:] = stand
    for h in range(1, depth + 1):
        s = 1 << (h - 1)
        for arr in (levels, free):
            prev = arr[h - 1]
            cur = prev.copy()
            cur[:, :-s] = np.maximum(prev[:, :-s], prev[:, s:])
            nxt = cur.copy()
            nxt[:-s, :] = np.maximum(cur[:-s, :], cur[s:, :])
            arr[h] = nxt
    return levels, free


class KeyframeEvidence:
    """Scans kept whenever the odometry has moved, placed by scan matching, stacked into one cloud.

    A scan is kept when the odometry moved ``min_move`` [m] or turned ``min_turn`` [rad] since
    the last kept one (the first always is); the last ``size`` kept scans make the cloud.
    Wheel odometry drifts by several per cent, which smears a cloud of ten metres of driving;
    so each keyframe is placed, relative to those before it, by matching its points against
    theirs (a small local map; the correlative
    :class:`~toponav.localization.scan_match.ScanMatcher` with the mapping front end's
    settings), in the manner of a SLAM front end; a keyframe of which less than
    ``min_overlap`` of the points lands within 0.1 m of the points before it, at its best
    placement, drops them (the robot was carried away: consecutive keyframes half a metre
    apart overlap by 55-100 % on the logs, a carried robot's by a third). The placement is done when a cloud is
    asked for, so that keeping keyframes costs nothing while nobody matches. The cloud
    depends on the scans and odometry only, never on a pose estimate, so it stays true when
    the estimate is wrong.
    """

    def __init__(
        self,
        size: int = 16,
        min_move: float = 0.5,
        min_turn: float = 0.5,
        max_beams: int = 180,
        max_range: float = 20.0,
        local_keyframes: int = 6,
        local_resolution: float = 0.05,
        min_overlap: float = 0.45,
    ) -> None:
        if (
            size < 1
            or max_beams < 1
            or local_keyframes < 1
            or not (max_range > 0 and min_move >= 0 and min_turn >= 0 and local_resolution > 0)
        ):
            raise ConfigError(
                "KeyframeEvidence needs size, max_beams, local_keyframes >= 1, max_range, local_resolution > 0 "
                f"and min_move, min_turn >= 0, got {size}, {max_beams}, {local_keyframes}, {max_range}, "
                f"{local_resolution}, {min_move}, {min_turn}"
            )
        self.size = int(size)
        self.min_move = float(min_move)
        self.min_turn = float(min_turn)
        self.max_beams = int(max_beams)
        self.max_range = float(max_range)
        self.local_keyframes = int(local_keyframes)
        self.local_resolution = float(local_resolution)
        if not 0.0 <= min_overlap <= 1.0:
            raise ConfigError(f"KeyframeEvidence min_overlap must be in [0, 1], got {min_overlap!r}")
        self.min_overlap = float(min_overlap)
        # (odom, points_base, placed pose in the evidence frame or None until placed)
        self._items: deque[list] = deque(maxlen=self.size)
        self.n_matched = 0
        self.n_breaks = 0

    def __len__(self) -> int:
        return len(self._items)

    def clear(self) -> None:
        self._items.clear()

    def add(self, odom, scan: LaserScan) -> bool:
        """Offer a scan taken at odometry pose ``odom`` ``(3,)``; True when it was kept."""
        odom = np.asarray(odom, dtype=np.float64).reshape(3)
        if self._items:
            last = self._items[-1][0]
            rel = compose(inverse(last), odom)
            if math.hypot(rel[0], rel[1]) < self.min_move and abs(float(rel[2])) < self.min_turn:
                return False
        self._items.append([odom.copy(), scan_points_base(scan, self.max_beams, self.max_range), None])
        return True

    def path_length(self) -> float:
        """Odometric path [m] through the kept scans."""
        o = [it[0] for it in self._items]
        return float(sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(o, o[1:], strict=False)))

    def _place(self) -> None:
        items = self._items
        if items and items[0][2] is None:
            items[0][2] = items[0][0].copy()
        i = 1
        while i < len(items):
            if items[i][2] is not None:
                i += 1
                continue
            prev = items[i - 1]
            pred = compose(prev[2], compose(inverse(prev[0]), items[i][0]))
            items[i][2] = pred
            ref = [items[j] for j in range(max(0, i - self.local_keyframes), i)]
            local = np.concatenate([transform_points(it[2], it[1]) for it in ref], axis=0)
            pts = items[i][1]
            if len(local) < 20 or len(pts) < MAPPING_MATCHER.min_points:
                i += 1
                continue
            grid = _points_grid(local, self.local_resolution, MAPPING_MATCHER.search_xy + 1.0)
            res = ScanMatcher(grid, MAPPING_MATCHER).match(pred, pts)
            if res.accepted and res.inlier_fraction >= self.min_overlap:
                items[i][2] = res.pose
                self.n_matched += 1
                i += 1
                continue
            # The scan does not fit the keyframes before it: the robot was carried, or the
            # odometry jumped. What came before is no longer where the odometry says; drop it.
            for _ in range(i):
                items.popleft()
            items[0][2] = items[0][0].copy()
            self.n_breaks += 1
            i = 1

    def cloud(self, odom=None, last: int | None = None, placed: bool = True) -> np.ndarray:
        """``(M, 2)`` points of the last ``last`` (default: all) kept scans in the ``base_link``
        frame at odometry pose ``odom`` (default: the last kept), placed by scan matching (see
        the class docstring) or, with ``placed=False``, by the odometry alone (no matching cost)."""
        if not self._items:
            return np.zeros((0, 2))
        if placed:
            self._place()
        k = 2 if placed else 0
        head = self._items[-1]
        ref = head[k] if odom is None else compose(head[k], compose(inverse(head[0]), np.asarray(odom, float)))
        inv_ref = inverse(ref)
        items = list(self._items)[-last:] if last else list(self._items)
        return np.concatenate([transform_points(compose(inv_ref, it[k]), it[1]) for it in items], axis=0)


class MatchConfirmation:
    """Counts consecutive unique global matches that agree with each other once the earlier one
    is carried along by the odometry (within ``dxy`` [m] and ``dth`` [rad]): one view can look
    unique by accident, a stretch of driving rarely does.

    Examples
    --------
    >>> import numpy as np
    >>> c = MatchConfirmation()
    >>> c.add(np.array([1.0, 2.0, 0.0]), np.zeros(3))
    1
    >>> c.add(np.array([1.5, 2.0, 0.0]), np.array([0.5, 0.0, 0.0]))  # driven 0.5 m ahead: agrees
    2
    >>> c.add(np.array([9.0, 2.0, 0.0]), np.array([1.0, 0.0, 0.0]))  # elsewhere: counts from 1
    1
    """

    def __init__(self, dxy: float = 0.5, dth: float = 0.3) -> None:
        self.dxy = float(dxy)
        self.dth = float(dth)
        self.count = 0
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self.count = 0
        self._last = None

    def add(self, pose, odom) -> int:
        """A unique match at ``pose`` ``(3,)``, made at odometry pose ``odom``; the count so far."""
        pose = np.asarray(pose, dtype=np.float64).reshape(3).copy()
        odom = np.asarray(odom, dtype=np.float64).reshape(3).copy()
        if self.count and self._last is not None:
            carried = compose(self._last[0], compose(inverse(self._last[1]), odom))
            self.count = self.count + 1 if near(carried, pose, self.dxy, self.dth) else 1
        else:
            self.count = 1
        self._last = (pose, odom)
        return self.count


def _points_grid(points: np.ndarray, resolution: float, margin: float) -> OccupancyGrid:
    """An occupancy grid (occupied where ``points`` fall, free elsewhere) around ``points`` ``(N, 2)``."""
    lo = points.min(axis=0) - margin
    hi = points.max(axis=0) + margin
    cols, rows = (np.ceil((hi - lo) / resolution).astype(np.int64) + 1).tolist()
    occ = np.zeros((rows, cols), dtype=bool)
    c = np.floor((points - lo) / resolution).astype(np.int64)
    occ[c[:, 1], c[:, 0]] = True
    return OccupancyGrid.from_masks(occ, resolution, (float(lo[0]), float(lo[1]), 0.0))
