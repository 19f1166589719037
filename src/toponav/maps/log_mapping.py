"""Occupancy-grid mapping with known poses: log-odds, ray-traced free space.

Every beam of every scan is traced from the laser through the grid (the
numba kernel in :mod:`toponav.maps._log_mapping_kernels`): the cells it
crosses get ``l_miss``, the cell it ends in ``l_hit`` (Thrun et al.,
*Probabilistic Robotics*, ch. 9, inverse sensor model with two values).
Beams that read "no return" (``range_max``) clear free space up to
``free_cap`` and add no hit; returns beyond ``max_range`` clear free space up
to ``max_range`` and add no hit either (far returns are sparse and blurred
by the beam width). Log-odds are clamped to ``[l_min, l_max]`` so that a
moved object can be unlearnt.

The result is an :class:`~toponav.maps.grid.OccupancyGrid` whose cells hold
the occupancy probability in percent (ROS ``scale`` semantics), ``-1``
where no beam passed; its thresholds (``occupied_thresh``, ``free_thresh``)
decide what counts as occupied and free.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose
from toponav.core.types import LaserScan
from toponav.maps._log_mapping_kernels import integrate_beams
from toponav.maps.grid import GridGeometry, OccupancyGrid

# Scans per kernel call (and per progress report).
_CHUNK_SCANS = 256


@dataclass(frozen=True)
class LogMappingConfig:
    """Parameters of :func:`build_map`.

    Parameters
    ----------
    resolution
        Cell side [m].
    l_hit, l_miss
        Log-odds added to the end cell of a hit and to every crossed cell
        (defaults: ``logit(0.7)``, ``logit(0.4)``).
    l_min, l_max
        Clamps of the log-odds.
    max_range
        Returns beyond this [m] clear free space up to it and add no hit.
    free_cap
        No-return beams clear free space up to this range [m].
    margin
        Unknown border [m] around everything the beams touched.
    beam_step
        Use every ``beam_step``-th beam.
    occupied_thresh, free_thresh
        Thresholds of the resulting grid (probabilities).
    max_cells
        Refuse grids larger than this (a wrong pose or unit blows the extent up).
    """

    resolution: float = 0.05
    l_hit: float = 0.85
    l_miss: float = -0.4
    l_min: float = -4.0
    l_max: float = 4.0
    max_range: float = 40.0
    free_cap: float = 10.0
    margin: float = 1.0
    beam_step: int = 1
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    max_cells: int = 100_000_000

    def __post_init__(self) -> None:
        for name in ("resolution", "max_range", "free_cap"):
            v = getattr(self, name)
            if not (v > 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        if not (self.l_hit > 0.0 and np.isfinite(self.l_hit)):
            raise ConfigError(f"l_hit must be positive, got {self.l_hit!r}")
        if not (self.l_miss < 0.0 and np.isfinite(self.l_miss)):
            raise ConfigError(f"l_miss must be negative, got {self.l_miss!r}")
        if not (self.l_min < 0.0 < self.l_max):
            raise ConfigError(f"need l_min < 0 < l_max, got {self.l_min!r}, {self.l_max!r}")
        if not (self.margin >= 0.0 and np.isfinite(self.margin)):
            raise ConfigError(f"margin must be >= 0, got {self.margin!r}")
        if int(self.beam_step) != self.beam_step or self.beam_step < 1:
            raise ConfigError(f"beam_step must be an integer >= 1, got {self.beam_step!r}")
        if not 0.0 <= self.free_thresh < self.occupied_thresh <= 1.0:
            raise ConfigError("need 0 <= free_thresh < occupied_thresh <= 1")
        if int(self.max_cells) != self.max_cells or self.max_cells < 1:
            raise ConfigError(f"max_cells must be a positive integer, got {self.max_cells!r}")


def _beams_map(pose_map_base: np.ndarray, scan: LaserScan, config: LogMappingConfig):
    """Laser origin ``(2,)`` and beam ends ``(B, 2)`` [m] in the map frame, with their hit flags."""
    T_map_laser = compose(pose_map_base, np.asarray(scan.T_base_laser, dtype=np.float64))
    r = np.asarray(scan.ranges, dtype=np.float64)[:: config.beam_step]
    a = np.asarray(scan.angles, dtype=np.float64)[:: config.beam_step]
    ok = np.isfinite(r) & (r >= scan.range_min)
    r, a = r[ok], a[ok]
    no_return = r >= scan.range_max
    far = ~no_return & (r > config.max_range)
    hit = ~(no_return | far)
    length = np.where(no_return, min(config.free_cap, config.max_range), np.where(far, config.max_range, r))
    ang = T_map_laser[2] + a
    ends = np.column_stack([T_map_laser[0] + length * np.cos(ang), T_map_laser[1] + length * np.sin(ang)])
    return T_map_laser[:2], ends, hit


def _check_inputs(scans: Sequence[LaserScan], poses) -> np.ndarray:
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] != len(scans):
        raise ConfigError(f"need one pose (3,) per scan: {len(scans)} scans, poses of shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ConfigError("poses must be finite")
    if len(scans) == 0:
        raise ConfigError("no scans to map")
    return P


def map_geometry(scans: Sequence[LaserScan], poses, config: LogMappingConfig | None = None) -> GridGeometry:
    """The smallest axis-aligned grid holding every laser origin and traced beam, plus the margin.

    The origin is a multiple of the resolution.

    Raises
    ------
    ConfigError
        The grid would exceed ``config.max_cells``.
    """
    config = config or LogMappingConfig()
    P = _check_inputs(scans, poses)
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    for pose, scan in zip(P, scans):
        o, ends, _ = _beams_map(pose, scan, config)
        lo = np.minimum(lo, o)
        hi = np.maximum(hi, o)
        if ends.size:
            lo = np.minimum(lo, ends.min(axis=0))
            hi = np.maximum(hi, ends.max(axis=0))
    res = config.resolution
    lo = np.floor((lo - config.margin) / res) * res
    hi = hi + config.margin
    cols = int(math.ceil((hi[0] - lo[0]) / res)) + 1
    rows = int(math.ceil((hi[1] - lo[1]) / res)) + 1
    if rows * cols > config.max_cells:
        raise ConfigError(
            f"the map would be {cols} x {rows} cells ({(hi - lo).round(1).tolist()} m), above max_cells = "
            f"{config.max_cells}; check the poses' units or raise max_cells / the resolution"
        )
    return GridGeometry(res, (float(lo[0]), float(lo[1]), 0.0), (rows, cols))


class LogMapper:
    """Accumulates scans into a log-odds grid of fixed geometry.

    Parameters
    ----------
    geometry
        The grid (yaw 0); see :func:`map_geometry`.
    config
        Mapping parameters (its ``resolution`` is ignored in favour of the geometry's).
    """

    def __init__(self, geometry: GridGeometry, config: LogMappingConfig | None = None) -> None:
        if geometry.rotated:
            raise ConfigError("log mapping needs an axis-aligned grid (origin yaw 0)")
        self.geometry = geometry
        self.config = config or LogMappingConfig()
        self.logodds = np.zeros(geometry.shape, dtype=np.float32)
        self.seen = np.zeros(geometry.shape, dtype=bool)
        self.n_scans = 0
        self.n_beams = 0
        self.n_hits = 0
        self.n_cell_updates = 0

    def add(self, scans: Sequence[LaserScan], poses) -> None:
        """Integrate ``scans`` taken at ``poses`` ``(S, 3)`` ``T_map_base``."""
        P = _check_inputs(scans, poses)
        g = self.geometry
        ox, oy, _ = g.origin
        inv = 1.0 / g.resolution
        cfg = self.config
        xs0, ys0, xs1, ys1, hits = [], [], [], [], []
        for pose, scan in zip(P, scans):
            o, ends, hit = _beams_map(pose, scan, cfg)
            n = ends.shape[0]
            xs0.append(np.full(n, (o[0] - ox) * inv))
            ys0.append(np.full(n, (o[1] - oy) * inv))
            xs1.append((ends[:, 0] - ox) * inv)
            ys1.append((ends[:, 1] - oy) * inv)
            hits.append(hit)
        x0, y0, x1, y1 = (np.concatenate(v) for v in (xs0, ys0, xs1, ys1))
        hit = np.concatenate(hits)
        self.n_cell_updates += int(
            integrate_beams(
                self.logodds, self.seen, x0, y0, x1, y1, hit,
                np.float32(cfg.l_hit), np.float32(cfg.l_miss), np.float32(cfg.l_min), np.float32(cfg.l_max),
            )
        )  # fmt: skip
        self.n_scans += len(scans)
        self.n_beams += int(hit.size)
        self.n_hits += int(hit.sum())

    def probability(self) -> np.ndarray:
        """``(rows, cols)`` occupancy probability; NaN where no beam passed."""
        p = 1.0 / (1.0 + np.exp(-self.logodds.astype(np.float64)))
        p[~self.seen] = np.nan
        return p

    def grid(self, window: tuple[float, float, float] | None = None) -> OccupancyGrid:
        """The map so far: percent occupancy, -1 where unseen.

        ``window=(x, y, half)``: only the square of half-side ``half`` [m] around
        ``(x, y)``, clipped to the grid (a matcher near the robot needs no more).
        """
        g = self.geometry
        rows, cols = slice(None), slice(None)
        geometry = g
        if window is not None:
            x, y, half = (float(v) for v in window)
            c0, r0 = (int(np.floor((v - o - half) / g.resolution)) for v, o in ((x, g.origin[0]), (y, g.origin[1])))
            n = int(np.ceil(2.0 * half / g.resolution))
            r0, c0 = min(max(r0, 0), g.rows - 1), min(max(c0, 0), g.cols - 1)
            r1, c1 = min(r0 + n, g.rows), min(c0 + n, g.cols)
            rows, cols = slice(r0, r1), slice(c0, c1)
            geometry = g.subgrid(r0, c0, (r1 - r0, c1 - c0))
        lo = self.logodds[rows, cols].astype(np.float64)
        seen = self.seen[rows, cols]
        data = np.full(lo.shape, -1, dtype=np.int8)
        data[seen] = np.rint(100.0 / (1.0 + np.exp(-lo[seen]))).astype(np.int8)
        meta = {"scans": self.n_scans, "beams": self.n_beams, "hits": self.n_hits}
        return OccupancyGrid(data, geometry, self.config.occupied_thresh, self.config.free_thresh, meta)


def build_map(
    scans: Sequence[LaserScan],
    poses,
    config: LogMappingConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> OccupancyGrid:
    """Map ``scans`` taken at known ``poses``.

    Parameters
    ----------
    scans
        ``S`` laser scans (ranges [m], angles [rad], ``T_base_laser``).
    poses
        ``(S, 3)`` robot poses ``T_map_base`` at the scans.
    config
        Mapping parameters.
    progress
        Called as ``progress(scans_done, scans_total)`` after each chunk.

    Returns
    -------
    OccupancyGrid
        Percent occupancy, -1 unseen, axis-aligned, holding every traced beam.
    """
    config = config or LogMappingConfig()
    P = _check_inputs(scans, poses)
    mapper = LogMapper(map_geometry(scans, P, config), config)
    total = len(scans)
    for start in range(0, total, _CHUNK_SCANS):
        stop = min(total, start + _CHUNK_SCANS)
        mapper.add(scans[start:stop], P[start:stop])
        if progress is not None:
            progress(stop, total)
    return mapper.grid()


def map_from_log(
    log,
    config: LogMappingConfig | None = None,
    poses: str = "auto",
    progress: Callable[[int, int], None] | None = None,
) -> OccupancyGrid:
    """Map a :class:`~toponav.io.logs.RobotLog` with its own poses.

    Parameters
    ----------
    log
        The log (anything with ``scans``, ``odom`` and ``reference``).
    config
        Mapping parameters.
    poses
        ``"reference"`` (the corrected poses; an error when the log has none),
        ``"odometry"`` (raw odometry: the map is only as good as it), or
        ``"auto"``: reference when present, else odometry.
    progress
        See :func:`build_map`.
    """
    if poses not in ("auto", "reference", "odometry"):
        raise ConfigError(f"poses must be 'auto', 'reference' or 'odometry', got {poses!r}")
    ref = getattr(log, "reference", None)
    if poses == "reference" and ref is None:
        raise ConfigError("the log has no reference (corrected) poses; map it with poses='odometry'")
    use_ref = ref is not None and poses != "odometry"
    P = np.asarray(ref if use_ref else log.odom, dtype=np.float64)
    scans = log.scans
    ok = np.all(np.isfinite(P), axis=1)
    if not ok.all():  # a reference that covers only part of the log (a bag's pose topic)
        if not ok.any():
            raise ConfigError("no scan of the log has a finite pose to map with")
        scans = [s for s, k in zip(scans, ok) if k]
        P = P[ok]
    grid = build_map(scans, P, config, progress)
    grid.meta["poses"] = "reference" if use_ref else "odometry"
    grid.meta["scans_mapped"] = len(scans)
    return grid
