"""ROS 1 and ROS 2 bags into the robot-log model.

A bag is read with the ``rosbags`` library (no ROS install): ROS 1
``.bag`` files, ROS 2 bags (a folder with ``metadata.yaml`` and its
``.db3`` / ``.mcap`` files, or one such file). What becomes a
:class:`~toponav.io.logs.RobotLog`:

- **Scans**: the ``sensor_msgs/LaserScan`` topic (the only one, or the one
  named). Beam ``i`` points at ``angle_min + i angle_increment`` in the
  scan's frame; ``+inf`` and readings above ``range_max`` are "no return"
  (REP 117), ``NaN``, ``-inf`` and negative readings are invalid.
  Time is the header stamp.
- **Odometry**: the ``nav_msgs/Odometry`` topic (the only one, ``/odom``
  among several, or the one named), interpolated at each scan's stamp
  (linear in position, along the shorter arc in heading). Scans before the
  first or after the last odometry message are left out and counted.
- **Sensor offset** ``T_base_laser``: the chain of ``/tf_static`` (and
  static-looking ``/tf``) transforms from the odometry's child frame
  (``base_link`` by default) to the scan's frame, projected onto the plane.
  A laser mounted upside down (its z axis pointing down) has its beam
  angles mirrored. When the bag holds no such chain the offset is zero and
  the report says so; ``T_base_laser`` overrides the offset (whether the
  laser hangs upside down is still read from tf).
- **Reference poses** (optional): a ``nav_msgs/Odometry``,
  ``geometry_msgs/PoseStamped`` or ``PoseWithCovarianceStamped`` topic
  (ground truth, a SLAM or AMCL pose), interpolated at the scans, NaN where
  it does not cover them. The log's own odometry stays what localization
  runs on (:attr:`~toponav.io.logs.RobotLog.raw_odometry`).

Messages that do not deserialize are counted per topic and skipped; a file
that is not a bag, or a bag without a usable scan, raises
:class:`~toponav.core.errors.MapFormatError` naming the file; an ambiguous
or missing topic choice raises :class:`~toponav.core.errors.ConfigError`
naming the option.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import wrap_angle
from toponav.io.logs import ParseReport, RobotLog, count_nonmonotonic, make_scans

SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPES = (ODOM_TYPE, "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/PoseWithCovarianceStamped")
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
BAG_SUFFIXES = (".bag", ".db3", ".mcap")
# Interpolation does not bridge odometry gaps longer than this [s].
MAX_ODOM_GAP = 1.0


def is_bag(path: str | Path) -> bool:
    """True for a ``.bag`` / ``.db3`` / ``.mcap`` file or a ROS 2 bag folder."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").exists()
    return p.suffix.lower() in BAG_SUFFIXES


def bag_topics(path: str | Path) -> list[tuple[str, str, int]]:
    """``(topic, message type, message count)`` of every topic in a bag, sorted by topic.

    Raises
    ------
    MapFormatError
        When the file is not a readable bag.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise MapFormatError(f"{p}: no such bag")
    try:
        with AnyReader(_bag_paths(p), default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            counts: Counter = Counter()
            types: dict[str, str] = {}
            for c in reader.connections:
                counts[c.topic] += int(c.msgcount)
                types[c.topic] = c.msgtype
    except Exception as exc:  # rosbags raises several unrelated types for a damaged or foreign file
        raise MapFormatError(f"{p}: not a readable ROS bag ({exc})") from None
    return [(t, types[t], counts[t]) for t in sorted(types)]


def _bag_paths(p: Path) -> list[Path]:
    # A lone ROS 2 storage file is read through its folder when that folder is the bag.
    if p.is_file() and p.suffix.lower() in (".db3", ".mcap") and (p.parent / "metadata.yaml").exists():
        return [p.parent]
    return [p]


def _stamp(header) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _matrix(translation, q) -> np.ndarray:
    """4x4 homogeneous transform from a translation and a unit quaternion."""
    x, y, z, w = q.x, q.y, q.z, q.w
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = [translation.x, translation.y, translation.z]
    return T


def _pose_of(msg, msgtype: str) -> tuple[float, np.ndarray]:
    if msgtype == "geometry_msgs/msg/PoseStamped":
        pose = msg.pose
    else:  # Odometry, PoseWithCovarianceStamped
        pose = msg.pose.pose
    return _stamp(msg.header), np.array([pose.position.x, pose.position.y, _yaw(pose.orientation)])


def interpolate_poses(t_query, t, poses, max_gap: float = MAX_ODOM_GAP) -> np.ndarray:
    """Poses ``(Q, 3)`` at ``t_query`` from a stream ``(t (M,), poses (M, 3))`` sorted by time.

    Linear in position, along the shorter arc in heading; NaN outside the
    stream or across a gap longer than ``max_gap`` [s].
    """
    tq = np.asarray(t_query, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    P = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    out = np.full((tq.size, 3), np.nan)
    if t.size == 0:
        return out
    if t.size == 1:
        out[np.abs(tq - t[0]) <= 1e-9] = P[0]
        return out
    j = np.clip(np.searchsorted(t, tq, side="right"), 1, t.size - 1)
    t0, t1 = t[j - 1], t[j]
    # A query on a sample is that sample, whatever the gap after it.
    inside = (tq >= t[0]) & (tq <= t[-1]) & ((t1 - t0 <= max_gap) | (tq == t0) | (tq == t1))
    dt = np.where(t1 > t0, t1 - t0, 1.0)
    a = np.clip((tq - t0) / dt, 0.0, 1.0)[:, None]
    p0, p1 = P[j - 1], P[j]
    xy = p0[:, :2] + a * (p1[:, :2] - p0[:, :2])
    th = wrap_angle(p0[:, 2] + a[:, 0] * wrap_angle(p1[:, 2] - p0[:, 2]))
    out[inside] = np.column_stack([xy, th])[inside]
    return out


def _choose(topics: dict, wanted: str | None, types: tuple[str, ...], option: str, path: Path, prefer: str | None):
    """The topic named by ``option`` (checked), else the only topic of ``types``, else ``prefer``."""
    listing = ", ".join(f"{k} ({v})" for k, v in sorted(topics.items())) or "none"
    if wanted is not None:
        if wanted not in topics:
            raise ConfigError(f"{option}: {path} has no topic {wanted!r}; topics: {listing}")
        if topics[wanted] not in types:
            raise ConfigError(f"{option}: {wanted} is a {topics[wanted]}, expected one of {', '.join(types)}")
        return wanted
    cands = sorted(k for k, v in topics.items() if v in types)
    if len(cands) == 1:
        return cands[0]
    if not cands:
        return None
    if prefer in cands:
        return prefer
    raise ConfigError(f"{option}: {path} has several {' / '.join(types)} topics ({', '.join(cands)}); pick one")


def read_bag(
    path: str | Path,
    *,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    reference_topic: str | None = None,
    T_base_laser=None,
    base_frame: str | None = None,
    max_scans: int | None = None,
    poses: str = "auto",
) -> RobotLog:
    """Read a ROS 1 or ROS 2 bag into a :class:`~toponav.io.logs.RobotLog`.

    Parameters
    ----------
    path
        A ``.bag`` file, a ROS 2 bag folder, or its ``.db3`` / ``.mcap`` file.
    scan_topic, odom_topic
        The ``LaserScan`` and ``Odometry`` topics; needed only when the bag
        has several.
    reference_topic
        Optional topic of reference poses ``T_map_base`` (ground truth, SLAM
        or AMCL output) to score localization against and to map with.
    T_base_laser
        ``(3,)`` sensor pose in ``base_link`` [m, rad], overriding the bag's tf.
    base_frame
        The robot's frame (default: the odometry's ``child_frame_id``, else
        ``base_link``).
    max_scans
        Read at most this many scans.
    poses
        ``"auto"`` or ``"raw"``; a bag's reference comes from ``reference_topic``.
    """
    p = Path(path)
    if poses not in ("auto", "raw"):
        raise ConfigError(f"--poses: a bag's reference poses come from --reference-topic; got {poses!r}")
    if not p.exists():
        raise MapFormatError(f"{p}: no such bag")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    report = ParseReport(str(p), "rosbag")
    try:
        reader = AnyReader(_bag_paths(p), default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:  # rosbags raises several unrelated types for a damaged or foreign file
        raise MapFormatError(f"{p}: not a readable ROS bag ({exc})") from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        s_topic = _choose(topics, scan_topic, (SCAN_TYPE,), "--scan-topic", p, "/scan")
        if s_topic is None:
            listing = ", ".join(sorted(topics)) or "none"
            raise MapFormatError(f"{p}: no sensor_msgs/LaserScan topic (topics: {listing})")
        r_topic = None
        if reference_topic is not None:
            r_topic = _choose(topics, reference_topic, POSE_TYPES, "--reference-topic", p, None)
        # A ground-truth topic is often an Odometry too: it is not a candidate for the robot's odometry.
        odom_topics = {k: v for k, v in topics.items() if k != r_topic}
        if odom_topic is not None and odom_topic == r_topic:
            raise ConfigError(f"--odom-topic and --reference-topic: both are {r_topic}; the reference must be another")
        o_topic = _choose(odom_topics, odom_topic, (ODOM_TYPE,), "--odom-topic", p, "/odom")
        if o_topic is None:
            raise ConfigError(f"--odom-topic: {p} has no nav_msgs/Odometry topic; the scans need odometry")
        tf_topics = {k for k, v in topics.items() if v in TF_TYPES}
        wanted = {s_topic, o_topic, *tf_topics} | ({r_topic} if r_topic else set())
        conns = [c for c in reader.connections if c.topic in wanted]

        ranges, angles, t_scan, hints, frames = [], [], [], [], set()
        range_min = None
        odom_t, odom_p, ref_t, ref_p = [], [], [], []
        child_frames: Counter = Counter()
        odom_frames: Counter = Counter()
        edges: dict[str, tuple[str, np.ndarray]] = {}
        dynamic: set[str] = set()
        report.expected_messages = int(sum(int(getattr(c, "msgcount", 0) or 0) for c in conns))
        messages = reader.messages(connections=conns)
        while True:
            try:
                conn, _, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # noqa: BLE001 - a damaged chunk or index: keep what came before it
                report.corrupt = True
                report.notes.append(f"bag data corrupt after {report.lines} messages ({exc}); read up to the damage")
                break
            if conn.topic == s_topic and max_scans is not None and len(ranges) >= max_scans:
                continue
            report.lines += 1
            try:
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == s_topic:
                    n = len(msg.ranges)
                    if n == 0 or not (msg.angle_increment != 0.0 and math.isfinite(msg.angle_increment)):
                        raise ValueError(f"{n} ranges, angle_increment {msg.angle_increment}")
                    ranges.append(np.asarray(msg.ranges, dtype=np.float64))
                    angles.append(msg.angle_min + msg.angle_increment * np.arange(n))
                    t_scan.append(_stamp(msg.header))
                    rmax = float(msg.range_max)
                    hints.append(rmax if math.isfinite(rmax) and rmax > 0.0 else 0.0)  # 0: no hint
                    frames.add(msg.header.frame_id.lstrip("/"))
                    range_min = float(msg.range_min) if range_min is None else min(range_min, float(msg.range_min))
                elif conn.topic == o_topic:
                    ts, pose = _pose_of(msg, conn.msgtype)
                    odom_t.append(ts)
                    odom_p.append(pose)
                    child_frames[msg.child_frame_id] += 1
                    odom_frames[msg.header.frame_id] += 1
                elif conn.topic == r_topic:
                    ts, pose = _pose_of(msg, conn.msgtype)
                    ref_t.append(ts)
                    ref_p.append(pose)
                else:  # tf
                    for tr in msg.transforms:
                        child = tr.child_frame_id.lstrip("/")
                        T = _matrix(tr.transform.translation, tr.transform.rotation)
                        prev = edges.get(child)
                        if conn.topic.endswith("tf_static") or prev is None:
                            edges[child] = (tr.header.frame_id.lstrip("/"), T)
                        elif not np.allclose(prev[1], T, atol=1e-6):
                            dynamic.add(child)
            except Exception as exc:  # a message that does not deserialize or lacks its fields
                report.bad_line(report.lines, conn.topic, f"{conn.topic}: {exc}")
                continue
            report.counts[conn.topic] += 1
    finally:
        reader.close()

    if not ranges:
        raise MapFormatError(f"{p}: no usable scan on {s_topic} ({report.n_malformed} malformed messages)")
    if not odom_t:
        raise MapFormatError(f"{p}: no usable odometry message on {o_topic}")
    base = base_frame or (child_frames.most_common(1)[0][0] if child_frames else "") or "base_link"
    base = base.lstrip("/")
    odom_frame = (odom_frames.most_common(1)[0][0] if odom_frames else "odom").lstrip("/")
    for child in dynamic | {base}:
        if child in edges and edges[child][0] == odom_frame:
            edges.pop(child)  # the odometry itself
    laser_frame = sorted(frames)[0].lstrip("/") if len(frames) == 1 else None
    if len(frames) > 1:
        raise MapFormatError(f"{p}: the scans on {s_topic} come from several frames: {', '.join(sorted(frames))}")
    flip = False
    found = _chain(edges, base, laser_frame)
    if T_base_laser is not None:
        T = np.asarray(T_base_laser, dtype=np.float64).reshape(3)
        # The given offset replaces the tf's; whether the laser hangs upside down still comes from tf.
        flip = found is not None and bool(found[0][2, 2] < 0.0)
        report.notes.append(f"T_base_laser {T.round(4).tolist()} (given" + (", upside down by tf)" if flip else ")"))
    else:
        if found is None:
            T = np.zeros(3)
            report.notes.append(f"no transform {base} -> {laser_frame} in the bag: T_base_laser = 0")
        else:
            M, used = found
            moving = sorted(set(used) & dynamic)
            if moving:
                report.notes.append(f"tf {', '.join(moving)} moves during the bag: its first transform is used")
            # Upside down, the laser's y axis points to the robot's right: its beams sweep clockwise.
            flip = bool(M[2, 2] < 0.0)
            yaw = math.atan2(M[1, 0], M[0, 0])
            T = np.array([M[0, 3], M[1, 3], yaw])
            report.notes.append(
                f"T_base_laser {T.round(4).tolist()} ({base} -> {laser_frame} from tf"
                + (", laser upside down: beam angles mirrored)" if flip else ")")
            )
    if flip:
        angles = [-a for a in angles]

    t_scan_arr = np.asarray(t_scan, dtype=np.float64)
    order = np.argsort(np.asarray(odom_t), kind="stable")
    ot = np.asarray(odom_t, dtype=np.float64)[order]
    op = np.asarray(odom_p, dtype=np.float64).reshape(-1, 3)[order]
    odom = interpolate_poses(t_scan_arr, ot, op)
    keep = np.all(np.isfinite(odom), axis=1)
    dropped = int(np.count_nonzero(~keep))
    if dropped:
        report.notes.append(f"{dropped} scans outside the odometry (or across a gap > {MAX_ODOM_GAP} s) left out")
        report.ignored[s_topic] += dropped
    if not keep.any():
        raise MapFormatError(f"{p}: no scan on {s_topic} falls within the odometry on {o_topic}")
    idx = np.flatnonzero(keep)
    scans = make_scans(
        [ranges[i] for i in idx],
        [angles[i] for i in idx],
        T,
        None,
        max(0.0, range_min or 0.0),
        [hints[i] for i in idx],
    )
    reference = None
    if r_topic is not None:
        if not ref_t:
            raise MapFormatError(f"{p}: no usable pose message on {r_topic}")
        ro = np.argsort(np.asarray(ref_t), kind="stable")
        reference = interpolate_poses(
            t_scan_arr[idx], np.asarray(ref_t)[ro], np.asarray(ref_p).reshape(-1, 3)[ro], max_gap=math.inf
        )
        covered = int(np.count_nonzero(np.all(np.isfinite(reference), axis=1)))
        report.notes.append(f"reference poses of {covered} of {idx.size} scans from {r_topic}")
        if covered == 0:
            raise MapFormatError(f"{p}: the poses on {r_topic} do not cover the time of any scan")
    t = t_scan_arr[idx]
    report.nonmonotonic_times = count_nonmonotonic(t)
    report.notes.insert(0, f"scans {s_topic} ({laser_frame}), odometry {o_topic} ({odom_frame} -> {base})")
    params = {"scan_topic": s_topic, "odom_topic": o_topic, "base_frame": base, "laser_frame": str(laser_frame)}
    if r_topic is not None:
        params["reference_topic"] = r_topic
    return RobotLog(
        scans=scans,
        t=t,
        odom=odom[idx],
        reference=reference,
        odom_t=ot,
        odom_stream=op,
        params=params,
        report=report,
        raw_odometry=True,
    )


def _chain(
    edges: dict[str, tuple[str, np.ndarray]], base: str, frame: str | None
) -> tuple[np.ndarray, list[str]] | None:
    """``T_base_frame`` (4x4) from child -> (parent, T_parent_child) edges and the child frames of the
    edges used, or None when the two frames are not connected."""
    if frame is None:
        return None
    if frame == base:
        return np.eye(4), []

    # T_root_f for every ancestor of each frame, then meet at a common ancestor.
    def ancestors(f: str) -> dict[str, np.ndarray]:
        out = {f: np.eye(4)}
        T_acc = np.eye(4)
        cur = f
        while cur in edges:
            parent, T = edges[cur]
            parent = parent.lstrip("/")
            if parent in out:
                break
            T_acc = T @ T_acc  # T_parent_f
            out[parent] = T_acc
            cur = parent
        return out

    a_laser = ancestors(frame)
    a_base = ancestors(base)
    common = [f for f in a_laser if f in a_base]
    if not common:
        return None
    c = common[0]
    used = [f for side in (a_laser, a_base) for f in list(side)[: list(side).index(c)]]
    # T_base_laser = inv(T_c_base) @ T_c_laser
    return np.linalg.inv(a_base[c]) @ a_laser[c], used
