"""The CMU Wean Hall data (CMU 16-831): robot logs and the ``wean.dat`` map.

Logs (``robotdata*.log``, plain or gzip), units cm and rad::

    O x y theta ts
    L x y theta xl yl thetal r_1 .. r_180 ts

``O`` is an odometry pose; ``L`` a laser scan with the robot's odometry pose
and the laser's pose (both interpolated to the scan time) and 180 ranges
"starting from the right and going left" over 180 degrees: beam ``i`` at
``-pi/2 + i * pi/180`` (the CARMEN convention for 180 beams). The laser sits
25 cm ahead of the robot centre: ``T_base_laser = relative(robot, laser)``,
the same for every scan (to 1e-6 m). Readings of 8183 .. 8191 cm are the
SICK no-return codes. The logs hold raw odometry only: no reference pose,
and the odometry frame is not the map frame.

Map (``wean.dat``, plain or gzip): a header of
``robot_specifications->KEY VALUE`` lines (``global_mapsize_x/y`` [cm],
``resolution`` [cm], ``autoshifted_x/y`` [cm]), a ``global_map[0]: SX SY``
line, then ``SX`` lines of ``SY`` values: line ``i`` is ``x = i``, value
``j`` is ``y = j`` (``map->prob[x][y]`` in the course's ``bee-map.c``).
``-1`` is unknown. The values are the probability that a cell is **free**
(corridors read 1, walls 0), although ``instruct.txt`` calls them occupancy
probabilities; ``bee-map.c`` reads them as ``1 - value`` as well. Cell
``[row, col]`` of the grid is ``(y, x)``, origin at ``autoshifted`` (0, 0).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import relative
from toponav.io.logs import (
    ParseReport,
    RobotLog,
    count_nonmonotonic,
    detect_no_return,
    iter_text_lines,
    make_scans,
    open_maybe_gzip,
    parse_floats,
)
from toponav.maps.grid import GridGeometry, OccupancyGrid

CM = 0.01
WEAN_BEAMS = 180
_L_FIELDS = 1 + 6 + WEAN_BEAMS + 1


def wean_angles(n: int = WEAN_BEAMS) -> np.ndarray:
    """Beam angles ``(n,)`` [rad]: right to left, ``-pi/2 + i * pi/n``."""
    return -math.pi / 2.0 + (math.pi / n) * np.arange(n, dtype=np.float64)


def read_cmu_log(
    path: str | Path,
    *,
    no_return: float | None = None,
    range_min: float = 0.01,
    max_scans: int | None = None,
    poses: str = "raw",
) -> RobotLog:
    """Read a CMU Wean Hall log (``O`` / ``L`` lines).

    Parameters
    ----------
    path
        The log, plain or gzip.
    no_return
        Readings at or above this [m] mean "no return"; detected when None
        (80 m: the SICK codes).
    range_min
        Readings below this [m] are invalid.
    max_scans
        Stop after this many ``L`` lines.
    poses
        Only ``"raw"`` (or ``"auto"``): these logs have no reference pose.

    Raises
    ------
    MapFormatError
        The file cannot be opened or holds no usable ``L`` line.
    """
    path = Path(path)
    if poses not in ("raw", "auto"):
        raise ConfigError(f"the CMU logs hold raw odometry only; poses must be 'raw', got {poses!r}")
    if max_scans is not None and max_scans < 1:
        raise ConfigError(f"max_scans must be >= 1, got {max_scans!r}")
    report = ParseReport(str(path), "cmu")
    ranges: list[np.ndarray] = []
    robot: list[np.ndarray] = []
    laser: list[np.ndarray] = []
    t: list[float] = []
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
            elif kind == "L":
                if len(p) != _L_FIELDS:
                    report.bad_line(line_no, kind, f"{len(p)} fields, expected {_L_FIELDS}")
                    continue
                v = parse_floats(p[1:])
                if v is None:
                    report.bad_line(line_no, kind, "non-numeric field")
                    continue
                robot.append(v[0:3] * (CM, CM, 1.0))
                laser.append(v[3:6] * (CM, CM, 1.0))
                ranges.append(v[6 : 6 + WEAN_BEAMS] * CM)
                t.append(float(v[-1]))
                report.counts[kind] += 1
                if max_scans is not None and len(t) >= max_scans:
                    report.notes.append(f"stopped after {max_scans} scans (excerpt)")
                    break
            elif kind == "O":
                if len(p) != 5:
                    report.bad_line(line_no, kind, f"{len(p)} fields, expected 5")
                    continue
                v = parse_floats(p[1:])
                if v is None:
                    report.bad_line(line_no, kind, "non-numeric field")
                    continue
                odom_xy.append(v[0:3] * (CM, CM, 1.0))
                odom_t.append(float(v[3]))
                report.counts[kind] += 1
            else:
                report.unknown[kind] += 1
    finally:
        lines.close()
    if not t:
        raise MapFormatError(
            f"{path}: no usable L (laser) line ({report.lines} lines, {report.n_malformed} malformed"
            f"{', ' + report.damage() if report.damage() else ''})"
        )
    R = np.array(robot)
    rel = relative(R, np.array(laser))
    T_base_laser = np.median(rel, axis=0)
    spread = float(np.max(np.hypot(*(rel[:, :2] - T_base_laser[:2]).T)))
    T_base_laser = np.round(T_base_laser, 6) + 0.0  # no -0.0
    report.notes.append(
        f"T_base_laser {T_base_laser.tolist()} (median of the L lines; largest deviation {spread:.2g} m)"
    )
    nr = detect_no_return(ranges, no_return)
    report.no_return_range = nr
    angles = wean_angles()
    angles.setflags(write=False)
    scans = make_scans(ranges, [angles] * len(ranges), T_base_laser, nr, range_min)
    tt = np.array(t, dtype=np.float64)
    report.nonmonotonic_times = count_nonmonotonic(tt)
    return RobotLog(
        scans=scans,
        t=tt,
        odom=R,
        reference=None,
        odom_t=np.array(odom_t, dtype=np.float64),
        odom_stream=np.array(odom_xy, dtype=np.float64).reshape(-1, 3),
        params={},
        report=report,
    )


def read_wean_map(path: str | Path) -> OccupancyGrid:
    """Read ``wean.dat`` (plain or gzip) as an occupancy grid.

    Cells hold ``round(100 * (1 - value))`` (the file stores the probability
    of free space), unknown -1; the grid's usual thresholds (occupied from
    0.65, free up to 0.196) apply. ``meta`` keeps the header.

    Raises
    ------
    MapFormatError
        A missing or malformed header, or a value count that does not match it.
    """
    path = Path(path)
    try:
        fh = open_maybe_gzip(path)
    except OSError as err:
        raise MapFormatError(f"{path}: cannot open map: {err.strerror or err}") from err
    header: dict[str, float] = {}
    size: tuple[int, int] | None = None
    body: list[str] = []
    try:
        with fh:
            for line in fh:
                s = line.strip()
                if not s:
                    continue
                if size is None:
                    if s.startswith("robot_specifications->"):
                        parts = s[len("robot_specifications->") :].split()
                        if len(parts) >= 2:
                            try:
                                header[parts[0]] = float(parts[1])
                            except ValueError as err:
                                raise MapFormatError(f"{path}: header {s!r}: value is not a number") from err
                        continue
                    if s.startswith("global_map[0]:"):
                        dims = s.split(":", 1)[1].split()
                        try:
                            size = (int(dims[0]), int(dims[1]))
                        except (IndexError, ValueError) as err:
                            raise MapFormatError(
                                f"{path}: bad size line {s!r}, expected 'global_map[0]: SX SY'"
                            ) from err
                        continue
                    raise MapFormatError(f"{path}: unexpected line before 'global_map[0]:': {s[:60]!r}")
                body.append(s)
    except (OSError, EOFError) as err:
        raise MapFormatError(f"{path}: cannot read map ({err})") from err
    if size is None:
        raise MapFormatError(f"{path}: no 'global_map[0]: SX SY' line; not a wean.dat map")
    sx, sy = size
    if sx < 1 or sy < 1:
        raise MapFormatError(f"{path}: map size {sx} x {sy} must be positive")
    try:
        vals = np.array(" ".join(body).split(), dtype=np.float64)
    except ValueError as err:
        raise MapFormatError(f"{path}: non-numeric map value ({err})") from err
    if vals.size != sx * sy:
        raise MapFormatError(f"{path}: {vals.size} values, expected {sx} x {sy} = {sx * sy}")
    res_cm = header.get("resolution", 10.0)
    if not res_cm > 0:
        raise MapFormatError(f"{path}: resolution {res_cm} cm must be positive")
    p_free = vals.reshape(sx, sy).T  # [y, x] = [row, col]
    unknown = p_free < 0.0
    occ = np.clip(np.rint(100.0 * (1.0 - np.clip(p_free, 0.0, 1.0))), 0, 100).astype(np.int8)
    occ[unknown] = -1
    origin = (header.get("autoshifted_x", 0.0) * CM, header.get("autoshifted_y", 0.0) * CM, 0.0)
    geom = GridGeometry(res_cm * CM, origin, (sy, sx))
    return OccupancyGrid(occ, geom, meta={"source": str(path), "header": header})
