"""CARMEN log files (``.log``, ``.clf``, plain or gzip) into a :class:`~toponav.io.logs.RobotLog`.

Message types read (field order as CARMEN's ``readlog.c`` writes them):

``FLASER`` / ``RLASER`` (old front / rear laser)::

    FLASER n r_1 .. r_n x y theta odom_x odom_y odom_theta ipc_timestamp [host logger_timestamp]

  ``x y theta`` is the laser's pose, ``odom_*`` the robot's. The line holds
  no beam angles; they follow from the beam count as CARMEN guesses them
  (``carmen_laser_guess_angle_increment``), first beam on the right at
  ``-pi/2``:

  ============  ============  ==================================
  beams         increment     angles
  ============  ============  ==================================
  180, 181      1 deg         -90 .. +89 deg, -90 .. +90 deg
  360, 361      0.5 deg       -90 .. +89.5 deg, -90 .. +90 deg
  400, 401      0.25 deg      centred: -50 .. +49.75 / +50 deg
  other n       180/(n-1) deg -90 .. +90 deg
  ============  ============  ==================================

  (CARMEN starts 400/401-beam scans at -90 deg too, which puts a 100 deg
  field of view off-centre; they are centred here.)

``ROBOTLASER1`` / ``ROBOTLASER2`` (new front / rear laser)::

    ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode
                n r_1 .. r_n m e_1 .. e_m x y theta odom_x odom_y odom_theta
                tv rv forward_safety side_safety turn_axis ipc_timestamp [host logger_timestamp]

  beam ``i`` at ``start_angle + i * resolution``.

``ODOM x y theta tv rv accel ipc_timestamp [host logger_timestamp]``, ``PARAM
name value [host timestamp]`` and ``#`` comments. ``NEFF``, ``SYNC``,
``TRUEPOS``, ``RAWLASER1..4`` and a few other known types are counted and
skipped; anything else counts as an unknown type.

Sensor offset and poses: ``T_base_laser = relative(odom_pose, laser_pose)``
when that is the same for every scan (a fixed mount; 0 in the Radish logs,
whose two poses are identical). When it varies, the two fields do not hold
the same kind of pose: the laser-pose field is then taken for a corrected
pose and the odometry field for raw odometry, with ``T_base_laser`` from
``PARAM robot_frontlaser_offset`` (or ``robot_rearlaser_offset``).

Reference poses (``poses=``): ``"corrected"`` uses the log's pose as
``T_map_base`` (the odometry then equals it, since such logs hold no other);
``"raw"`` gives no reference; ``"auto"`` (default) means corrected when the
file name contains ``corrected`` or the two pose fields disagree.

No-return readings (``81.83``, ``81.91``, ``50``, ``51.16`` m, ...): see
:func:`toponav.io.logs.detect_no_return`; they read exactly ``range_max``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import compose, inverse, relative
from toponav.io.logs import (
    ParseReport,
    RobotLog,
    count_nonmonotonic,
    detect_no_return,
    iter_text_lines,
    make_scans,
    parse_floats,
)

KNOWN_IGNORED = frozenset(
    {
        "NEFF", "SYNC", "TRUEPOS", "RAWLASER1", "RAWLASER2", "RAWLASER3", "RAWLASER4",
        "LASER3", "LASER4", "LASER", "REMISSIONFLASER", "REMISSIONRLASER", "SONAR", "BUMPER",
        "VELOCITY", "ROBOTVELOCITY", "VECTORMOVE", "BASEVELOCITY", "NMEAGGA", "NMEARMC", "IMU", "ARM",
        "ROBOTLASER3", "ROBOTLASER4",
    }
)  # fmt: skip
LASER_TYPES = {"front": ("FLASER", "ROBOTLASER1"), "rear": ("RLASER", "ROBOTLASER2")}
POSE_MODES = ("auto", "corrected", "raw")
# A mount offset that varies more than this between scans [m], [rad] means the
# two pose fields are not the same kind of pose.
_OFFSET_TOL = (0.01, 0.01)


def flaser_angles(n: int) -> np.ndarray:
    """Beam angles ``(n,)`` [rad] of an old-style ``FLASER``/``RLASER`` scan of ``n`` beams.

    See the module docstring for the table.
    """
    if n < 1:
        raise ConfigError(f"a scan needs at least one beam, got {n}")
    if n in (180, 181):
        inc, start = math.pi / 180.0, -math.pi / 2.0
    elif n in (360, 361):
        inc, start = math.pi / 360.0, -math.pi / 2.0
    elif n in (400, 401):
        inc = math.pi / 720.0
        start = -200.0 * inc
    elif n == 1:
        return np.zeros(1)
    else:
        inc, start = math.pi / (n - 1), -math.pi / 2.0
    return start + inc * np.arange(n, dtype=np.float64)


class _Scans:
    """Scans of one kind (old or new format) as parsed, before the log is assembled."""

    def __init__(self) -> None:
        self.ranges: list[np.ndarray] = []
        self.angles: list[np.ndarray] = []
        self.laser_pose: list[np.ndarray] = []
        self.robot_pose: list[np.ndarray] = []
        self.t: list[float] = []
        self.max_range: list[float] = []

    def __len__(self) -> int:
        return len(self.t)


def _int_token(tok: str) -> int | None:
    try:
        v = int(tok)
    except ValueError:
        return None
    return v


def _parse_old_laser(p: list[str], line_no: int, report: ParseReport, out: _Scans) -> None:
    kind = p[0]
    if len(p) < 2:
        report.bad_line(line_no, kind, "no beam count")
        return
    n = _int_token(p[1])
    if n is None or n < 1:
        report.bad_line(line_no, kind, f"beam count {p[1]!r} is not a positive integer")
        return
    need = 2 + n + 7
    if not need <= len(p) <= need + 2:
        report.bad_line(line_no, kind, f"{len(p)} fields, expected {need} to {need + 2} for {n} beams")
        return
    vals = parse_floats(p[2:need])
    if vals is None:
        report.bad_line(line_no, kind, "non-numeric field")
        return
    out.ranges.append(vals[:n])
    out.angles.append(flaser_angles(n))
    out.laser_pose.append(vals[n : n + 3])
    out.robot_pose.append(vals[n + 3 : n + 6])
    out.t.append(float(vals[n + 6]))
    out.max_range.append(0.0)
    report.counts[kind] += 1


def _parse_robotlaser(p: list[str], line_no: int, report: ParseReport, out: _Scans) -> None:
    kind = p[0]
    if len(p) < 9:
        report.bad_line(line_no, kind, f"{len(p)} fields, too short for a header")
        return
    n = _int_token(p[8])
    if n is None or n < 1:
        report.bad_line(line_no, kind, f"beam count {p[8]!r} is not a positive integer")
        return
    if len(p) < 10 + n:
        report.bad_line(line_no, kind, f"{len(p)} fields, too short for {n} beams")
        return
    m = _int_token(p[9 + n])
    if m is None or m < 0:
        report.bad_line(line_no, kind, f"remission count {p[9 + n]!r} is not an integer >= 0")
        return
    k = 10 + n + m
    need = k + 12
    if not need <= len(p) <= need + 2:
        report.bad_line(line_no, kind, f"{len(p)} fields, expected {need} to {need + 2} for {n} beams")
        return
    head = parse_floats(p[2:7])
    ranges = parse_floats(p[9 : 9 + n])
    tail = parse_floats(p[k:need])
    if head is None or ranges is None or tail is None:
        report.bad_line(line_no, kind, "non-numeric field")
        return
    start, _fov, res, max_range, _acc = head
    if not (math.isfinite(start) and math.isfinite(res)):
        report.bad_line(line_no, kind, "non-finite start angle or resolution")
        return
    out.ranges.append(ranges)
    out.angles.append(start + res * np.arange(n, dtype=np.float64))
    out.laser_pose.append(tail[0:3])
    out.robot_pose.append(tail[3:6])
    out.t.append(float(tail[11]))
    out.max_range.append(float(max_range) if math.isfinite(max_range) else 0.0)
    report.counts[kind] += 1


def read_carmen(
    path: str | Path,
    *,
    laser: str = "front",
    poses: str = "auto",
    no_return: float | None = None,
    range_min: float = 0.01,
    max_scans: int | None = None,
) -> RobotLog:
    """Read a CARMEN log.

    Parameters
    ----------
    path
        ``.log`` / ``.clf`` file, plain or gzip (detected from the content).
    laser
        ``"front"`` (``FLASER``, ``ROBOTLASER1``) or ``"rear"`` (``RLASER``,
        ``ROBOTLASER2``). When a log holds both the old and the new front-laser
        message, the new one (it carries its beam angles) is used.
    poses
        ``"auto"``, ``"corrected"`` or ``"raw"``: whether the log's pose is a
        reference pose (see the module docstring).
    no_return
        Readings at or above this [m] mean "no return"; detected when None.
    range_min
        Readings below this [m] are invalid.
    max_scans
        Stop after this many scans (an excerpt); None reads the whole file.

    Returns
    -------
    RobotLog

    Raises
    ------
    MapFormatError
        The file cannot be opened or holds no usable scan.
    """
    path = Path(path)
    if laser not in LASER_TYPES:
        raise ConfigError(f"laser must be one of {', '.join(LASER_TYPES)}, got {laser!r}")
    if poses not in POSE_MODES:
        raise ConfigError(f"poses must be one of {', '.join(POSE_MODES)}, got {poses!r}")
    if max_scans is not None and max_scans < 1:
        raise ConfigError(f"max_scans must be >= 1, got {max_scans!r}")
    old_type, new_type = LASER_TYPES[laser]
    report = ParseReport(str(path), "carmen")
    old, new = _Scans(), _Scans()
    params: dict[str, str] = {}
    odom_t: list[float] = []
    odom_xy: list[np.ndarray] = []
    lines = iter_text_lines(path, report)
    try:
        for line_no, line in enumerate(lines, start=1):
            report.lines += 1
            p = line.split()
            if not p:
                report.counts[""] += 1
                continue
            kind = p[0]
            if kind.startswith("#"):
                report.counts["#"] += 1
            elif kind == old_type:
                _parse_old_laser(p, line_no, report, old)
            elif kind == new_type:
                _parse_robotlaser(p, line_no, report, new)
            elif kind == "ODOM":
                vals = parse_floats(p[1:8]) if len(p) >= 8 else None
                if len(p) < 8:
                    report.bad_line(line_no, kind, f"{len(p)} fields, expected at least 8")
                elif vals is None:
                    report.bad_line(line_no, kind, "non-numeric field")
                else:
                    odom_xy.append(vals[0:3])
                    odom_t.append(float(vals[6]))
                    report.counts[kind] += 1
            elif kind == "PARAM":
                if len(p) < 3:
                    report.bad_line(line_no, kind, "expected a name and a value")
                else:
                    params[p[1]] = p[2]
                    report.counts[kind] += 1
            elif kind in KNOWN_IGNORED or kind in ("FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2"):
                report.ignored[kind] += 1
            else:
                report.unknown[kind] += 1
            if max_scans is not None and max(len(old), len(new)) >= max_scans:
                report.notes.append(f"stopped after {max_scans} scans (excerpt)")
                break
    finally:
        lines.close()

    scans = new if len(new) else old
    if len(new) and len(old):
        report.notes.append(f"{len(old)} {old_type} lines skipped: the log also has {new_type}, which carries angles")
    if len(scans) == 0:
        raise MapFormatError(
            f"{path}: no usable {old_type}/{new_type} scan ({report.lines} lines, "
            f"{report.n_malformed} malformed{', ' + report.damage() if report.damage() else ''})"
        )
    return _assemble(path, scans, params, odom_t, odom_xy, report, laser, poses, no_return, range_min)


def _assemble(path, scans, params, odom_t, odom_xy, report, laser, poses, no_return, range_min) -> RobotLog:
    L = np.array(scans.laser_pose)
    R = np.array(scans.robot_pose)
    rel = relative(R, L)
    med = np.median(rel, axis=0)
    dev = np.abs(rel - med)
    dev[:, 2] = np.abs(np.remainder(dev[:, 2] + np.pi, 2 * np.pi) - np.pi)
    consistent = bool(np.all(dev[:, :2] <= _OFFSET_TOL[0]) and np.all(dev[:, 2] <= _OFFSET_TOL[1]))
    if consistent:
        T_base_laser = np.where(np.abs(med) < 1e-9, 0.0, med)
        report.notes.append(f"T_base_laser {np.round(T_base_laser, 4).tolist()} from the two pose fields")
        odom = R
        laser_in_map = None
    else:
        key = "robot_frontlaser_offset" if laser == "front" else "robot_rearlaser_offset"
        try:
            off = float(params.get(key, "0"))
        except ValueError:
            off = 0.0
        T_base_laser = np.array([off, 0.0, 0.0])
        report.notes.append(
            "laser-pose and odometry fields disagree: laser-pose field taken as the corrected pose, "
            f"odometry field as raw odometry, T_base_laser from PARAM {key} = {off}"
        )
        odom = R
        laser_in_map = L
    if poses == "auto":
        corrected = "corrected" in path.name.lower() or not consistent
    else:
        corrected = poses == "corrected"
    reference = None
    if corrected:
        if laser_in_map is None:
            reference = R.copy()
            report.notes.append("reference poses: the log's (corrected) pose; the odometry equals it")
        else:
            reference = compose(laser_in_map, inverse(T_base_laser))
            report.notes.append("reference poses: the laser-pose field moved to base_link")
    nr = detect_no_return(scans.ranges, no_return)
    report.no_return_range = nr
    hints = scans.max_range if any(v > 0 for v in scans.max_range) else None
    if nr is None and hints is not None:
        # ROBOTLASER lines state their maximum range; readings at or above it are no returns.
        nr = float(min(v for v in hints if v > 0))
        report.no_return_range = nr
    scan_objs = make_scans(scans.ranges, scans.angles, T_base_laser, nr, range_min, hints)
    t = np.array(scans.t, dtype=np.float64)
    report.nonmonotonic_times = count_nonmonotonic(t)
    n_beams = sorted({r.size for r in scans.ranges})
    report.notes.append(f"beams per scan: {n_beams}")
    return RobotLog(
        scans=scan_objs,
        t=t,
        odom=odom,
        reference=reference,
        odom_t=np.array(odom_t, dtype=np.float64),
        odom_stream=np.array(odom_xy, dtype=np.float64).reshape(-1, 3),
        params=params,
        report=report,
    )
