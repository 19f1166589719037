"""Region exit points from a laser scan, and the best exit toward a guide point.

Algorithms 3 and 4 of cognitive navigation using a floor plan:

- :func:`detect_exits` (Algorithm 3): Euclidean clustering of the scan
  points in beam order; a *frontier* is the gap between two consecutive
  clusters (an opening, or a sector of beams with no return); for each
  frontier, the *exit line* is the narrowest passage toward it: from the
  frontier's nearer end point to the nearest scan point on the frontier's
  other side whose line the frontier lies beyond (within ``facing_angle``
  of the line's normal). The exit point is the line's midpoint, its direction the
  line's normal pointing away from the robot. Frontiers that share a
  passage share one exit.
- :func:`exit_costs` / :func:`best_exit` (Algorithm 4): the cost of an exit
  is ``|bearing_map - phi_in| + |direction_map - phi_next|``, where
  ``bearing_map`` is the map-frame direction from the robot to the exit,
  ``direction_map`` the map-frame direction the exit leads to, ``phi_in``
  the direction in which the nominal path arrives at the next guide point
  and ``phi_next`` the direction in which it leaves it. Only the robot's
  heading enters the cost, not its position, which is why the choice
  tolerates coarse localization.

All points are in ``base_link`` [m]; angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import LaserScan


@dataclass(frozen=True)
class ExitConfig:
    """Parameters of :func:`detect_exits` (metres).

    Parameters
    ----------
    cluster_gap
        Consecutive scan points farther apart than this start a new cluster
        (Euclidean clustering in beam order); a beam with no return always does.
    grazing_angle
        Far from the robot, consecutive points on a wall seen at a grazing
        angle lie farther apart than ``cluster_gap``: the gap also has to
        exceed ``r dtheta / sin(grazing_angle)`` [rad] (the adaptive
        breakpoint of Borges and Aldon), so that a wall is not cut into
        pieces with fake exits between them.
    facing_angle
        The frontier must lie within this angle [rad] of an exit line's
        normal, seen from the line's midpoint: the line is crossed on the way
        through the frontier (a line across the corridor does not lead into
        a side branch).
    min_width
        Narrowest exit line the robot can pass (its diameter plus a margin).
    merge_distance
        Exits whose midpoints are closer than this are one exit (several
        frontiers behind one passage).
    no_return_fraction
        A beam reading at least this fraction of ``range_max`` has no return.
    """

    cluster_gap: float = 0.6
    grazing_angle: float = 0.07
    facing_angle: float = 0.8
    min_width: float = 0.7
    merge_distance: float = 0.5
    no_return_fraction: float = 0.99

    def __post_init__(self) -> None:
        for name in ("cluster_gap", "grazing_angle", "facing_angle", "min_width", "merge_distance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"exits.{name} must be positive, got {v!r}")
        if not 0.0 < self.no_return_fraction <= 1.0:
            raise ConfigError(f"exits.no_return_fraction must be in (0, 1], got {self.no_return_fraction!r}")


@dataclass(frozen=True)
class ExitPoint:
    """One region exit, in ``base_link``.

    Attributes
    ----------
    point
        ``(2,)`` midpoint of the exit line [m].
    direction
        Normal of the exit line pointing away from the robot [rad]: where the exit leads.
    width
        Length of the exit line [m].
    line
        ``(2, 2)`` the exit line's end points [m].
    frontiers
        Number of frontiers this exit serves.
    """

    point: np.ndarray
    direction: float
    width: float
    line: np.ndarray
    frontiers: int = 1

    @property
    def bearing(self) -> float:
        """Direction [rad] from the robot to the exit point."""
        return float(math.atan2(self.point[1], self.point[0]))

    @property
    def distance(self) -> float:
        """Distance [m] from the robot to the exit point."""
        return float(math.hypot(self.point[0], self.point[1]))


def cluster_points(points, hit, gap: float, grazing_angle: float | None = None) -> list[tuple[int, int]]:
    """Euclidean clustering of scan points in beam order.

    Parameters
    ----------
    points
        ``(N, 2)`` beam end points [m] in beam (angle) order.
    hit
        ``(N,)`` bool: the beam has a return.
    gap
        Largest distance [m] between consecutive points of one cluster.
    grazing_angle
        When given [rad], the largest distance is also at least
        ``r dtheta / sin(grazing_angle)``, with ``r`` the range of the nearer
        point and ``dtheta`` the angle between the two beams.

    Returns
    -------
    list of (int, int)
        ``(first, last)`` beam indices (inclusive) of each cluster, in beam order.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    hit = np.asarray(hit, dtype=bool).reshape(-1)
    if len(hit) != len(pts):
        raise ConfigError(f"points ({len(pts)}) and hit ({len(hit)}) differ in length")
    out: list[tuple[int, int]] = []
    start = last = -1
    k = 1.0 / math.sin(grazing_angle) if grazing_angle else 0.0
    for i in np.flatnonzero(hit):
        i = int(i)
        if start >= 0 and i == last + 1:
            a, b = pts[last], pts[i]
            limit = gap
            if k:
                ra, rb = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
                dth = abs(math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1]))
                limit = max(gap, k * min(ra, rb) * dth)
            if float(np.hypot(*(b - a))) <= limit:
                last = i
                continue
        if start >= 0:
            out.append((start, last))
        start = last = i
    if start >= 0:
        out.append((start, last))
    return out


def exits_from_points(points, hit, config: ExitConfig | None = None) -> list[ExitPoint]:
    """Region exits (Algorithm 3) of a scan given as end points in beam order.

    Parameters
    ----------
    points
        ``(N, 2)`` beam end points [m] in ``base_link``, in increasing beam angle.
    hit
        ``(N,)`` bool: the beam has a return (end points of the others are ignored).
    config
        Parameters.

    Returns
    -------
    list of ExitPoint
        One per distinct passage the robot fits through, in beam order of
        their frontiers.
    """
    cfg = config or ExitConfig()
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    clusters = cluster_points(pts, hit, cfg.cluster_gap, cfg.grazing_angle)
    if len(clusters) < 2:
        return []
    label = np.full(len(pts), -1, dtype=np.int64)
    for n, (a, b) in enumerate(clusters):
        label[a : b + 1] = n
    member = np.flatnonzero(label >= 0)
    rng = np.hypot(pts[:, 0], pts[:, 1])
    found: list[ExitPoint] = []
    for n in range(len(clusters) - 1):
        pe, ps = clusters[n][1], clusters[n + 1][0]
        # The narrowest line toward the frontier: from its nearer end to a point
        # on its other side, such that the frontier lies through the line (its
        # midpoint within facing_angle of the line's outward normal).
        if rng[pe] <= rng[ps]:
            tmp, side = pe, member[label[member] > n]
        else:
            tmp, side = ps, member[label[member] <= n]
        a = pts[tmp]
        q = pts[side]
        d = np.hypot(q[:, 0] - a[0], q[:, 1] - a[1])
        mid = 0.5 * (a + q)
        nrm = np.stack([-(q[:, 1] - a[1]), q[:, 0] - a[0]], axis=1) / np.maximum(d, 1e-12)[:, None]
        flip = np.einsum("ij,ij->i", nrm, mid) < 0.0
        nrm[flip] *= -1.0
        to_f = 0.5 * (pts[pe] + pts[ps]) - mid
        lf = np.hypot(to_f[:, 0], to_f[:, 1])
        # A frontier on the line itself (the two ends of a no-return sector) lies through it.
        facing = (np.einsum("ij,ij->i", nrm, to_f) >= math.cos(cfg.facing_angle) * lf) | (lf < 0.05)
        if not facing.any():
            continue
        j = int(np.flatnonzero(facing)[int(np.argmin(d[facing]))])
        if d[j] < cfg.min_width:
            continue  # the passage toward this frontier is too narrow for the robot
        b, width, normal, mid = q[j], float(d[j]), nrm[j], mid[j]
        direction = float(math.atan2(normal[1], normal[0]))
        merged = False
        for j, e in enumerate(found):
            if float(np.hypot(*(e.point - mid))) < cfg.merge_distance:
                found[j] = ExitPoint(e.point, e.direction, e.width, e.line, e.frontiers + 1)
                merged = True
                break
        if not merged:
            found.append(ExitPoint(mid, direction, width, np.stack([a, b])))
    return found


def detect_exits(scan: LaserScan, config: ExitConfig | None = None) -> list[ExitPoint]:
    """Region exits (Algorithm 3) of ``scan``, in ``base_link`` (see :func:`exits_from_points`)."""
    cfg = config or ExitConfig()
    order = np.argsort(scan.angles, kind="stable")
    r = np.asarray(scan.ranges, dtype=np.float64)[order]
    hit = np.isfinite(r) & (r >= scan.range_min) & (r < cfg.no_return_fraction * scan.range_max)
    pts = scan.points_base(only_valid=False)[order]
    pts = np.where(np.isfinite(pts), pts, 0.0)
    return exits_from_points(pts, hit, cfg)


def exit_costs(exits: list[ExitPoint], heading: float, guide_point) -> np.ndarray:
    """Algorithm 4's direction cost of each exit.

    Parameters
    ----------
    exits
        Exits in ``base_link``.
    heading
        The robot's estimated map-frame heading [rad].
    guide_point
        ``(4,)`` next guide point ``x, y, phi_next, phi_prev`` (map frame, see
        :func:`toponav.topology.build_floorplan.guide_points`).

    Returns
    -------
    numpy.ndarray
        ``(len(exits),)`` cost [rad] in ``[0, 2 pi]``.
    """
    g = np.asarray(guide_point, dtype=np.float64).reshape(-1)
    if len(g) != 4:
        raise ConfigError(f"a guide point has 4 values (x, y, phi_next, phi_prev), got {len(g)}")
    phi_next = float(g[2])
    phi_in = float(wrap_angle(g[3] + np.pi))
    if not exits:
        return np.zeros(0)
    bearing = np.array([e.bearing for e in exits]) + heading
    direction = np.array([e.direction for e in exits]) + heading
    return np.abs(wrap_angle(bearing - phi_in)) + np.abs(wrap_angle(direction - phi_next))


def best_exit(exits: list[ExitPoint], heading: float, guide_point) -> int:
    """Index of the exit of least :func:`exit_costs`; raises :class:`ConfigError` when there is none."""
    if not exits:
        raise ConfigError("best_exit needs at least one exit")
    return int(np.argmin(exit_costs(exits, heading, guide_point)))
