"""Heading from wall directions: the scan's straight runs against the plan's wall directions.

Buildings are drawn, and built, with walls in a few directions, mostly two
at right angles; furniture, cubicle partitions and shelving follow them.
Between the nodes of a topometric map the ``topometric`` method carries its
pose on odometry, whose heading error grows with every turn, and in open
space (an open-plan office, a hall) the plan's walls are out of the
matcher's reach, so a node does not correct it either. A heading error of
0.2 rad moves the estimate 4 m sideways over 20 m.

:func:`plan_wall_direction` finds the plan's wall direction modulo 90 deg
(the gradient directions of the wall faces, averaged on the quadrupled
angle) and how strongly the plan keeps to it; :func:`scan_heading_offset`
measures the same on a scan, in the map frame through the estimated
heading: short chords between neighbouring beam end points on one surface,
their directions averaged on the quadrupled angle, length-weighted. The
difference is the heading error, defined modulo 90 deg; only small ones
(well inside 45 deg) are trusted, from a scan whose runs agree
(concentration) and that holds enough of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import LaserScan
from toponav.maps.grid import OccupancyGrid


@dataclass(frozen=True)
class WallHeadingConfig:
    """Parameters of the wall-direction heading correction.

    Parameters
    ----------
    chord_step
        Beams between the two ends of a chord.
    max_chord
        Longest chord [m]; longer ones span a gap between two surfaces.
    max_range
        Beams beyond this range [m] are not used (their points are sparse).
    min_chords
        Fewest chords for a measurement.
    min_concentration
        Least resultant length (0..1) of the chords' quadrupled angles.
    max_offset
        Largest heading error [rad] trusted (the measurement is modulo 90 deg).
    gain
        Share of the measured error corrected per update.
    min_plan_concentration
        The plan must keep to its wall direction at least this strongly
        (0..1), or the correction is off.
    """

    chord_step: int = 2
    max_chord: float = 0.3
    max_range: float = 8.0
    min_chords: int = 40
    min_concentration: float = 0.6
    max_offset: float = 0.3
    gain: float = 0.3
    min_plan_concentration: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.chord_step, int) and self.chord_step >= 1):
            raise ConfigError(f"chord_step must be an integer >= 1, got {self.chord_step!r}")
        if not (isinstance(self.min_chords, int) and self.min_chords >= 1):
            raise ConfigError(f"min_chords must be an integer >= 1, got {self.min_chords!r}")
        for name in ("max_chord", "max_range", "max_offset"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        if not 0 < self.max_offset < math.pi / 4:
            raise ConfigError(f"max_offset must be in (0, pi/4), got {self.max_offset!r}")
        for name in ("min_concentration", "gain", "min_plan_concentration"):
            v = getattr(self, name)
            if not 0 <= v <= 1:
                raise ConfigError(f"{name} must be in [0, 1], got {v!r}")


def plan_wall_direction(grid: OccupancyGrid) -> tuple[float, float]:
    """The plan's wall direction [rad] modulo 90 deg, in ``[-pi/4, pi/4)``, and its concentration (0..1).

    The wall faces' gradient directions (Sobel on the occupied mask), weighted
    by the gradient's magnitude, averaged on the quadrupled angle.
    """
    occ = np.asarray(grid.occupied, dtype=np.float64)
    gy = ndimage.sobel(occ, axis=0)  # rows grow with y
    gx = ndimage.sobel(occ, axis=1)
    mag = np.hypot(gx, gy)
    sel = mag > 1e-9
    if not sel.any():
        return 0.0, 0.0
    z = np.sum(mag[sel] * np.exp(4j * np.arctan2(gy[sel], gx[sel]))) / np.sum(mag[sel])
    phi = float(np.angle(z) / 4.0)
    return float(wrap_angle(4.0 * phi) / 4.0), float(abs(z))


def scan_chord_angles(scan: LaserScan, config: WallHeadingConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Directions [rad] in ``base_link`` and lengths [m] of the chords between neighbouring end points."""
    cfg = config or WallHeadingConfig()
    order = np.argsort(scan.angles, kind="stable")
    r = np.asarray(scan.ranges, dtype=np.float64)[order]
    pts = scan.points_base(only_valid=False)[order]
    ok = np.isfinite(r) & (r >= scan.range_min) & (r < min(cfg.max_range, 0.99 * scan.range_max))
    k = cfg.chord_step
    if len(r) <= k:
        return np.zeros(0), np.zeros(0)
    a, b = pts[:-k], pts[k:]
    both = ok[:-k] & ok[k:]
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    # Every beam between the ends must have a return too (one surface, no gap).
    run = np.convolve(ok.astype(np.int64), np.ones(k + 1, dtype=np.int64), mode="valid") == k + 1
    sel = both & run & (length > 1e-6) & (length <= cfg.max_chord)
    return np.arctan2(d[sel, 1], d[sel, 0]), length[sel]


def scan_heading_offset(
    scan: LaserScan, heading: float, plan_direction: float, config: WallHeadingConfig | None = None
) -> float | None:
    """The estimated heading's error [rad] by the scan's wall directions, or None when the scan does not tell.

    ``heading`` is the estimated map-frame heading; ``plan_direction`` the
    plan's wall direction (:func:`plan_wall_direction`). The correct heading
    is ``heading - offset``.
    """
    cfg = config or WallHeadingConfig()
    ang, length = scan_chord_angles(scan, cfg)
    if len(ang) < cfg.min_chords:
        return None
    z = np.sum(length * np.exp(4j * (ang + heading - plan_direction))) / np.sum(length)
    if abs(z) < cfg.min_concentration:
        return None
    off = float(np.angle(z) / 4.0)
    if abs(off) > cfg.max_offset:
        return None
    return off


__all__ = ["WallHeadingConfig", "plan_wall_direction", "scan_chord_angles", "scan_heading_offset"]
