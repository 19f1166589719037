"""Mapping a log without reference poses: odometry corrected by scan-to-map matching.

A raw log (or a bag without a ground-truth topic) has only wheel odometry,
and a map built at odometry poses smears every wall that the robot passes
twice. :func:`scan_matched_poses` corrects the odometry incrementally, in
the manner of scan-to-map SLAM front ends (Hector SLAM, Cartographer's local
matcher): each scan, once the robot has moved ``min_d`` or turned
``min_a`` since the last matched one, is predicted from the last corrected
pose by the odometry increment, matched against the map built so far with
the project's correlative :class:`~toponav.localization.scan_match.ScanMatcher`
(a Gaussian prior on the correction keeps featureless corridors from
sliding), and added to the map at the matched pose when the match is
accepted (at the prediction otherwise). The map's likelihood field is
rebuilt every ``refresh`` added scans.

There is no loop closure: where the drift since the last visit exceeds the
search window, the map is drawn twice. Revisits within the window, the
common case indoors, are matched against the walls already mapped, which
keeps the map consistent.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative
from toponav.core.types import LaserScan
from toponav.localization.scan_match import ScanMatcher, ScanMatcherConfig, scan_points_base
from toponav.maps.grid import OccupancyGrid
from toponav.maps.log_mapping import LogMapper, LogMappingConfig, map_geometry

# Matching a scan against a map built from earlier scans of the same laser: walls are sharp (a few
# centimetres), the odometry is trusted to about 0.3 m and 0.1 rad per step.
MAPPING_MATCHER = ScanMatcherConfig(
    sigma=0.05,
    z_hit=0.9,
    z_rand=0.1,
    max_dist=0.5,
    search_xy=0.3,
    search_theta=0.15,
    step_xy=0.05,
    step_theta=0.02,
    prior_std_xy=0.3,
    prior_std_theta=0.1,
    inlier_dist=0.1,
    min_inlier_fraction=0.3,
    max_correction_xy=0.5,
    max_correction_theta=0.3,
    min_gain=0.0,
)


@dataclass(frozen=True)
class ScanMatchMappingConfig:
    """Parameters of :func:`scan_matched_poses`.

    Parameters
    ----------
    mapping
        The map being built (resolution, ranges, log-odds).
    matcher
        The correlative matcher (see :data:`MAPPING_MATCHER`).
    min_d, min_a
        Motion [m], [rad] since the last matched scan before the next is matched.
    refresh
        The likelihood field is rebuilt after this many added scans.
    max_beams, max_range
        Beams per matched scan (evenly subsampled) and the farthest return
        [m] used for matching.
    margin
        Extra room [m] around the odometry's extent for corrections to move the map into.
    """

    mapping: LogMappingConfig = field(default_factory=LogMappingConfig)
    matcher: ScanMatcherConfig = MAPPING_MATCHER
    min_d: float = 0.1
    min_a: float = 0.05
    refresh: int = 3
    max_beams: int = 180
    max_range: float = 25.0
    margin: float = 15.0

    def __post_init__(self) -> None:
        for name in ("min_d", "min_a", "margin"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        for name in ("refresh", "max_beams"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
        if not (self.max_range > 0.0 and math.isfinite(self.max_range)):
            raise ConfigError(f"max_range must be a positive number, got {self.max_range!r}")


@dataclass
class ScanMatchedPoses:
    """The outcome of :func:`scan_matched_poses`.

    Attributes
    ----------
    poses
        ``(S, 3)`` corrected ``T_map_base`` at every scan (the map frame is the
        odometry frame at the first scan).
    matched
        ``(S,)`` True where a scan was matched and the match accepted.
    added
        ``(S,)`` True where a scan went into the map.
    grid
        The map built from the added scans at their corrected poses.
    """

    poses: np.ndarray
    matched: np.ndarray
    added: np.ndarray
    grid: OccupancyGrid

    @property
    def stats(self) -> dict:
        return {
            "scans": int(self.poses.shape[0]),
            "added": int(self.added.sum()),
            "matched": int(self.matched.sum()),
            "acceptance": float(self.matched.sum() / max(1, self.added.sum() - 1)),
        }


def scan_matched_poses(
    scans: Sequence[LaserScan],
    odom,
    config: ScanMatchMappingConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ScanMatchedPoses:
    """Correct ``odom`` ``(S, 3)`` by matching each scan against the map of the scans before it.

    Parameters
    ----------
    scans
        The log's scans, in order.
    odom
        ``(S, 3)`` odometry pose ``T_odom_base`` at each scan.
    config
        Parameters.
    progress
        Called as ``progress(scans_done, scans_total)``.
    """
    cfg = config or ScanMatchMappingConfig()
    odom = np.asarray(odom, dtype=np.float64).reshape(-1, 3)
    n = len(scans)
    if n == 0 or odom.shape[0] != n:
        raise ConfigError(f"need one odometry pose per scan, got {odom.shape[0]} for {n} scans")
    if not np.all(np.isfinite(odom)):
        raise ConfigError("the odometry holds non-finite poses")
    # The map frame is the odometry frame; corrections move poses by metres at most: a margin for them.
    geometry = map_geometry(scans, odom, replace(cfg.mapping, margin=cfg.mapping.margin + cfg.margin))
    mapper = LogMapper(geometry, cfg.mapping)
    poses = np.empty((n, 3))
    matched = np.zeros(n, dtype=bool)
    added = np.zeros(n, dtype=bool)
    poses[0] = odom[0]
    mapper.add([scans[0]], poses[:1])
    added[0] = True
    last = 0
    since_refresh = cfg.refresh  # build the matcher at the first match
    matcher: ScanMatcher | None = None
    for i in range(1, n):
        inc = relative(odom[last], odom[i])
        pred = compose(poses[last], inc)
        poses[i] = pred
        if math.hypot(inc[0], inc[1]) < cfg.min_d and abs(inc[2]) < cfg.min_a:
            if progress is not None:
                progress(i + 1, n)
            continue
        if since_refresh >= cfg.refresh or matcher is None:
            # The map around the robot, as far as the matched beams reach (plus the search window).
            half = cfg.max_range + cfg.matcher.search_xy + 1.0
            matcher = ScanMatcher(mapper.grid(window=(pred[0], pred[1], half)), cfg.matcher)
            since_refresh = 0
        pts = scan_points_base(scans[i], cfg.max_beams, cfg.max_range)
        res = matcher.match(pred, pts)
        if res.accepted:
            poses[i] = res.pose
            matched[i] = True
        mapper.add([scans[i]], poses[i : i + 1])
        added[i] = True
        since_refresh += 1
        last = i
        if progress is not None:
            progress(i + 1, n)
    grid = mapper.grid().cropped(int(round(cfg.mapping.margin / cfg.mapping.resolution)))
    grid.meta["poses"] = "scan-matched odometry"
    return ScanMatchedPoses(poses, matched, added, grid)
