"""Correlative scan matching against a plan, with evidence accumulated over several scans.

:class:`ScanMatcher` scores candidate poses of a point cloud against the
plan's likelihood field (a robust per-point term
``log(z_hit exp(-d^2 / 2 sigma^2) + z_rand) - log(z_rand)``, so that points
on furniture the plan lacks cost nothing), searches a window around a prior
pose coarse to fine, and returns the posterior mean under a Gaussian prior on
the correction (Olson's correlative matching): along a direction the scan
does not constrain (a straight corridor) the prior keeps the estimate where
it was instead of letting it slide.

:class:`ScanEvidence` keeps the last few scans with their odometry and
stacks them into one cloud in the latest ``base_link`` frame, so that a
match uses the evidence of a short stretch of motion, not of one scan.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, inverse, relative, transform_points, wrap_angle
from toponav.core.types import LaserScan
from toponav.localization.field_scoring import likelihood_table, score_field
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid


@dataclass(frozen=True)
class ScanMatcherConfig:
    """Parameters of :class:`ScanMatcher` (lengths in metres, angles in radians).

    Parameters
    ----------
    sigma, z_hit, z_rand
        Per-point likelihood ``z_hit exp(-d^2 / 2 sigma^2) + z_rand`` of a point
        at distance ``d`` from the nearest plan wall.
    max_dist
        Clip distance of the likelihood field.
    search_xy, search_theta
        Half-width of the search window around the prior pose.
    step_xy, step_theta
        Coarse search steps; the fine search halves the window around the
        coarse maximum with quarter steps.
    prior_std_xy, prior_std_theta
        Standard deviation of the Gaussian prior on the correction.
    effective_points
        The summed log-likelihood is scaled as if it came from this many
        independent points (neighbouring points are far from independent).
    inlier_dist
        A point within this distance of a plan wall at the result is an inlier.
    min_inlier_fraction
        A match with fewer inliers is not accepted.
    min_points
        A cloud with fewer points is not matched.
    max_correction_xy, max_correction_theta
        A match that moves the pose farther than this from the prior is not accepted.
    min_gain
        A match is accepted only when it raises the log-posterior by at least
        this much over the prior pose (see :attr:`MatchResult.gain`): many
        small corrections the scan barely supports (furniture seen through
        a door) would otherwise add up to a drift.
    """

    sigma: float = 0.15
    z_hit: float = 0.8
    z_rand: float = 0.2
    max_dist: float = 1.0
    search_xy: float = 0.6
    search_theta: float = 0.26
    step_xy: float = 0.1
    step_theta: float = 0.035
    prior_std_xy: float = 0.25
    prior_std_theta: float = 0.1
    effective_points: float = 40.0
    inlier_dist: float = 0.2
    min_inlier_fraction: float = 0.35
    min_points: int = 30
    max_correction_xy: float = 0.6
    max_correction_theta: float = 0.26
    min_gain: float = 2.0

    def __post_init__(self) -> None:
        for name in (
            "sigma", "z_hit", "z_rand", "max_dist", "search_xy", "search_theta", "step_xy", "step_theta",
            "prior_std_xy", "prior_std_theta", "effective_points", "inlier_dist", "max_correction_xy",
            "max_correction_theta",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"scan_match.{name} must be positive, got {v!r}")
        if not self.min_gain >= 0:
            raise ConfigError(f"scan_match.min_gain must be >= 0, got {self.min_gain!r}")
        if not 0.0 <= self.min_inlier_fraction <= 1.0:
            raise ConfigError(f"scan_match.min_inlier_fraction must be in [0, 1], got {self.min_inlier_fraction!r}")
        if not (isinstance(self.min_points, int) and self.min_points >= 1):
            raise ConfigError(f"scan_match.min_points must be an integer >= 1, got {self.min_points!r}")


@dataclass(frozen=True)
class MatchResult:
    """Outcome of :meth:`ScanMatcher.match`.

    Attributes
    ----------
    pose
        ``(3,)`` matched ``T_map_base``.
    inlier_fraction
        Share of the points within ``inlier_dist`` of a plan wall at ``pose``.
    prior_inlier_fraction
        The same share at the prior pose.
    accepted
        Whether the match passes ``min_inlier_fraction`` and the correction limits.
    correction
        ``(3,)`` ``pose`` relative to the prior pose (in the prior's frame).
    points
        Number of points matched.
    gain
        Log-posterior of ``pose`` minus that of the prior pose [nats, scaled
        to ``effective_points``]: how much the scan supports the correction.
    """

    pose: np.ndarray
    inlier_fraction: float
    prior_inlier_fraction: float
    accepted: bool
    correction: np.ndarray
    points: int
    gain: float = 0.0


class ScanMatcher:
    """Correlative matcher of ``base_link`` point clouds against a plan grid.

    Parameters
    ----------
    grid
        The plan (occupied cells are walls) in the ``map`` frame.
    config
        Parameters.
    field
        A likelihood field of ``grid`` to reuse (its ``max_dist`` overrides the config's).
    """

    def __init__(
        self, grid: OccupancyGrid, config: ScanMatcherConfig | None = None, field: LikelihoodField | None = None
    ) -> None:
        self.config = cfg = config or ScanMatcherConfig()
        self.field = field if field is not None else LikelihoodField(grid, cfg.max_dist)
        self.table = likelihood_table(self.field, z_hit=cfg.z_hit, z_rand=cfg.z_rand, sigma_hit=cfg.sigma, form="gain")

    def score(self, poses, points_base) -> np.ndarray:
        """Summed per-point log-likelihood ``(K,)`` of ``points_base`` ``(M, 2)`` at ``poses`` ``(K, 3)``."""
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        return score_field(poses, points_base, self.table, parallel=False)

    def inlier_fraction(self, pose, points_base) -> float:
        """Share of ``points_base`` within ``inlier_dist`` of a wall when the robot is at ``pose``."""
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return 0.0
        d = self.field.distance_at(transform_points(np.asarray(pose, dtype=np.float64), pts))
        return float(np.mean(d <= self.config.inlier_dist))

    def _search(self, center, prior, pts, half_xy, half_th, step_xy, step_th) -> tuple[np.ndarray, np.ndarray]:
        nx = max(1, int(round(half_xy / step_xy)))
        nt = max(1, int(round(half_th / step_th)))
        ox = np.linspace(-half_xy, half_xy, 2 * nx + 1)
        ot = np.linspace(-half_th, half_th, 2 * nt + 1)
        gx, gy, gt = np.meshgrid(ox, ox, ot, indexing="ij")
        poses = np.stack([center[0] + gx.ravel(), center[1] + gy.ravel(), center[2] + gt.ravel()], axis=1)
        return poses, self._log_posterior(prior, poses, pts)

    def _log_posterior(self, prior, poses, pts) -> np.ndarray:
        cfg = self.config
        ll = self.score(poses, pts) * (cfg.effective_points / max(len(pts), 1))
        rel = relative(prior, poses)
        d2 = (rel[:, 0] ** 2 + rel[:, 1] ** 2) / cfg.prior_std_xy**2 + (rel[:, 2] / cfg.prior_std_theta) ** 2
        return ll - 0.5 * d2

    def match(self, prior_pose, points_base) -> MatchResult:
        """Match ``points_base`` ``(M, 2)`` around ``prior_pose`` ``(3,)``.

        Returns the posterior mean pose of the fine search (see the module docstring).
        """
        cfg = self.config
        prior = np.asarray(prior_pose, dtype=np.float64).reshape(3)
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        f0 = self.inlier_fraction(prior, pts)
        if len(pts) < cfg.min_points:
            return MatchResult(prior.copy(), f0, f0, False, np.zeros(3), len(pts), 0.0)
        poses, lp = self._search(prior, prior, pts, cfg.search_xy, cfg.search_theta, cfg.step_xy, cfg.step_theta)
        best = poses[int(np.argmax(lp))]
        poses, lp = self._search(best, prior, pts, cfg.step_xy, cfg.step_theta, cfg.step_xy / 4.0, cfg.step_theta / 4.0)
        w = np.exp(lp - lp.max())
        w /= w.sum()
        mean_xy = w @ poses[:, :2]
        d_th = wrap_angle(poses[:, 2] - best[2])
        pose = np.array([mean_xy[0], mean_xy[1], float(wrap_angle(best[2] + w @ d_th))])
        f = self.inlier_fraction(pose, pts)
        corr = relative(prior, pose)
        lp0, lp1 = self._log_posterior(prior, np.stack([prior, pose]), pts)
        gain = float(lp1 - lp0)
        small = float(np.hypot(corr[0], corr[1])) <= cfg.max_correction_xy and abs(corr[2]) <= cfg.max_correction_theta
        ok = f >= cfg.min_inlier_fraction and small and gain >= cfg.min_gain
        return MatchResult(pose, f, f0, bool(ok), corr, len(pts), gain)


def scan_points_base(scan: LaserScan, max_beams: int, max_range: float) -> np.ndarray:
    """``(M, 2)`` end points [m] in ``base_link`` of up to ``max_beams`` returns no farther than
    ``max_range``, evenly spaced among the returns: :meth:`LaserScan.endpoints(max_beams,
    max_range=max_range, among="returns") <toponav.core.types.LaserScan.endpoints>`."""
    return scan.endpoints(int(max_beams), max_range=float(max_range), among="returns")


class ScanEvidence:
    """The last ``size`` scans with their odometry, stacked in the latest ``base_link`` frame.

    Parameters
    ----------
    size
        Number of scans kept.
    max_beams
        Beams kept per scan (evenly subsampled).
    max_range
        Returns farther than this [m] are dropped (no-return beams always are).
    """

    def __init__(self, size: int = 5, max_beams: int = 90, max_range: float = 8.0) -> None:
        if size < 1 or max_beams < 1 or not max_range > 0:
            raise ConfigError(
                f"ScanEvidence needs size, max_beams >= 1 and max_range > 0, got {size}, {max_beams}, {max_range}"
            )
        self.size = int(size)
        self.max_beams = int(max_beams)
        self.max_range = float(max_range)
        self._items: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.size)

    def clear(self) -> None:
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def add(self, odom, scan: LaserScan) -> None:
        """Keep ``scan`` taken at odometry pose ``odom`` ``(3,)`` (``T_odom_base``)."""
        pts = scan_points_base(scan, self.max_beams, self.max_range)
        self._items.append((np.asarray(odom, dtype=np.float64).copy(), pts))

    def last_odom(self) -> np.ndarray:
        """Odometry pose ``(3,)`` of the latest scan kept (the frame of :meth:`cloud`)."""
        if not self._items:
            raise ConfigError("ScanEvidence holds no scan")
        return self._items[-1][0].copy()

    def cloud(self) -> np.ndarray:
        """``(M, 2)`` points [m] of every kept scan, in the ``base_link`` frame of the latest one."""
        if not self._items:
            return np.zeros((0, 2))
        last = self._items[-1][0]
        inv_last = inverse(last)
        parts = [transform_points(compose(inv_last, o), p) for o, p in self._items]
        return np.concatenate(parts, axis=0)
