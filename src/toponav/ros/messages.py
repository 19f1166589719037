"""Conversions between ROS 2 messages and toponav's types.

Frames and axes follow REP 103 / REP 105 (``map``, ``odom``, ``base_link``,
``laser``); poses are planar ``(x, y, theta)``, a message's quaternion is a
rotation about z. A scan's "no return" is ``+inf`` on the wire (REP 117) and
``range_max`` inside toponav; NaN stays an invalid beam.

Every ``*_from_msg`` function validates what it reads and raises
:class:`BadMessage` with a short reason, which the node counts and reports.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    Pose,
    PoseArray,
    PoseStamped,
    PoseWithCovarianceStamped,
    Quaternion,
    TransformStamped,
    Twist,
)
from nav_msgs.msg import MapMetaData, Odometry, Path
from nav_msgs.msg import OccupancyGrid as GridMsg
from sensor_msgs.msg import Image
from sensor_msgs.msg import LaserScan as ScanMsg
from visualization_msgs.msg import Marker, MarkerArray

from toponav.core.types import Command, LaserScan, LidarSpec
from toponav.maps.grid import OccupancyGrid
from toponav.ros.assembler import seconds_to_stamp, stamp_to_seconds


class BadMessage(ValueError):
    """A message that cannot be used: the reason is short and names what is wrong."""


def stamp(t: float) -> Time:
    sec, nsec = seconds_to_stamp(t)
    return Time(sec=sec, nanosec=nsec)


def seconds(msg_stamp) -> float:
    return stamp_to_seconds(msg_stamp.sec, msg_stamp.nanosec)


def yaw_quaternion(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta))


def quaternion_yaw(q) -> float:
    n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w
    if not (math.isfinite(n) and n > 1e-12):
        raise BadMessage("orientation is not a unit quaternion")
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_msg(p: np.ndarray) -> Pose:
    out = Pose()
    out.position.x, out.position.y = float(p[0]), float(p[1])
    out.orientation = yaw_quaternion(float(p[2]))
    return out


def pose_from_msg(pose) -> np.ndarray:
    x, y = pose.position.x, pose.position.y
    if not (math.isfinite(x) and math.isfinite(y)):
        raise BadMessage("position is not finite")
    return np.array([x, y, quaternion_yaw(pose.orientation)], dtype=np.float64)


# -- sensors -------------------------------------------------------------------------------
def scan_msg(t: float, scan: LaserScan, frame: str = "laser") -> ScanMsg:
    """A ``sensor_msgs/LaserScan`` from a simulated scan with evenly spaced beams."""
    msg = ScanMsg()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    a = scan.angles
    n = len(a)
    msg.angle_min = float(a[0])
    msg.angle_max = float(a[-1])
    msg.angle_increment = float((a[-1] - a[0]) / (n - 1)) if n > 1 else 0.0
    msg.range_min = float(scan.range_min)
    msg.range_max = float(scan.range_max)
    r = np.asarray(scan.ranges, dtype=np.float32).copy()
    r[r >= np.float32(scan.range_max)] = np.inf
    msg.ranges = r
    return msg


def scan_from_msg(msg, T_base_laser, beams: int | None) -> tuple[float, LaserScan]:
    """``(t [s], LaserScan)``; :class:`BadMessage` on a wrong beam count, bad limits or angles."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    n = r.size
    if n == 0:
        raise BadMessage("no ranges")
    if beams is not None and n != beams:
        raise BadMessage(f"{n} beams, expected {beams}")
    inc, amin = float(msg.angle_increment), float(msg.angle_min)
    if n > 1 and not (math.isfinite(inc) and inc != 0.0):
        raise BadMessage(f"angle_increment {inc}")
    if not math.isfinite(amin):
        raise BadMessage("angle_min is not finite")
    rmin, rmax = float(msg.range_min), float(msg.range_max)
    if not (math.isfinite(rmax) and rmax > 0.0 and math.isfinite(rmin) and 0.0 <= rmin < rmax):
        raise BadMessage(f"range limits [{rmin}, {rmax}]")
    r = r.copy()
    r[r > rmax] = rmax  # no return (+inf) and readings beyond the limit: range_max
    r[r < 0.0] = np.nan
    angles = amin + inc * np.arange(n)
    return seconds(msg.header.stamp), LaserScan(r, angles, rmin, rmax, np.asarray(T_base_laser, dtype=np.float64))


def odom_msg(t: float, pose: np.ndarray, twist: Command | None = None, child: str = "base_link") -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = "odom"
    msg.child_frame_id = child
    msg.pose.pose = pose_msg(pose)
    if twist is not None:
        msg.twist.twist.linear.x = float(twist.v)
        msg.twist.twist.angular.z = float(twist.w)
    return msg


def odom_from_msg(msg) -> tuple[float, np.ndarray]:
    return seconds(msg.header.stamp), pose_from_msg(msg.pose.pose)


def image_msg(t: float, image: np.ndarray, frame: str = "camera") -> Image:
    msg = Image()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    h, w = image.shape[:2]
    msg.height, msg.width = int(h), int(w)
    msg.encoding = "rgb8"
    msg.step = int(3 * w)
    msg.data = np.ascontiguousarray(image, dtype=np.uint8).tobytes()
    return msg


def image_from_msg(msg) -> tuple[float, np.ndarray]:
    """``(t, (H, W, 3) uint8)`` from an ``rgb8`` or ``bgr8`` image."""
    if msg.encoding not in ("rgb8", "bgr8"):
        raise BadMessage(f"encoding {msg.encoding!r}, expected rgb8 or bgr8")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if h < 1 or w < 1 or step < 3 * w or data.size < h * step:
        raise BadMessage(f"{data.size} bytes for {h} x {w} at step {step}")
    img = data[: h * step].reshape(h, step)[:, : 3 * w].reshape(h, w, 3)
    if msg.encoding == "bgr8":
        img = img[:, :, ::-1]
    return seconds(msg.header.stamp), np.ascontiguousarray(img)


def twist_msg(cmd: Command) -> Twist:
    msg = Twist()
    msg.linear.x = float(cmd.v)
    msg.angular.z = float(cmd.w)
    return msg


def command_from_twist(msg) -> Command:
    v, w = float(msg.linear.x), float(msg.angular.z)
    if not (math.isfinite(v) and math.isfinite(w)):
        raise BadMessage("velocity is not finite")
    return Command(v, w)


def lidar_from_msg(msg, T_base_laser=(0.0, 0.0, 0.0)) -> LidarSpec:
    """A :class:`LidarSpec` describing the scans of ``msg`` (beam count, field of view, limits);
    :class:`BadMessage` (or :class:`~toponav.core.errors.ConfigError`) when they make no lidar."""
    n = len(msg.ranges)
    fov = abs(float(msg.angle_increment)) * max(n - 1, 1)
    if not (math.isfinite(fov) and fov > 0.0):
        raise BadMessage(f"angle_increment {msg.angle_increment}")
    return LidarSpec(
        beams=n,
        fov_deg=float(min(np.rad2deg(fov), 360.0)),
        max_range=float(msg.range_max),
        min_range=float(msg.range_min),
        T_base_laser=tuple(float(v) for v in T_base_laser),
    )


# -- outputs -------------------------------------------------------------------------------
def pose_cov_msg(t: float, pose: np.ndarray, particles: np.ndarray | None, frame: str = "map"):
    """``PoseWithCovarianceStamped``: the covariance of ``particles`` ``(N, >=3)`` when given (x, y, yaw)."""
    msg = PoseWithCovarianceStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    msg.pose.pose = pose_msg(pose)
    cov = np.zeros((6, 6))
    if particles is not None and len(particles) > 1:
        p = np.asarray(particles, dtype=np.float64)[:, :3]
        d = p - pose[None, :3]
        d[:, 2] = np.arctan2(np.sin(d[:, 2]), np.cos(d[:, 2]))
        c = d.T @ d / len(p)
        idx = [0, 1, 5]
        for i in range(3):
            for j in range(3):
                cov[idx[i], idx[j]] = c[i, j]
    msg.pose.covariance = cov.ravel().tolist()
    return msg


def transform_msg(t: float, T_parent_child: np.ndarray, parent: str, child: str) -> TransformStamped:
    """``TransformStamped`` of the planar pose ``T_parent_child`` ``(3,)``."""
    msg = TransformStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = parent
    msg.child_frame_id = child
    msg.transform.translation.x = float(T_parent_child[0])
    msg.transform.translation.y = float(T_parent_child[1])
    msg.transform.rotation = yaw_quaternion(float(T_parent_child[2]))
    return msg


def pose_array_msg(t: float, poses: np.ndarray, frame: str = "map") -> PoseArray:
    msg = PoseArray()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    msg.poses = [pose_msg(p) for p in np.asarray(poses, dtype=np.float64)]
    return msg


def path_msg(t: float, xy: np.ndarray, frame: str = "map") -> Path:
    msg = Path()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, np.asarray(xy).shape[-1])
    out = []
    for k, p in enumerate(pts):
        ps = PoseStamped()
        ps.header = msg.header
        nxt = pts[min(k + 1, len(pts) - 1)] if len(pts) > 1 else p
        prv = pts[max(k - 1, 0)]
        d = nxt[:2] - prv[:2]
        th = float(p[2]) if p.size > 2 else (math.atan2(d[1], d[0]) if np.any(d) else 0.0)
        ps.pose = pose_msg(np.array([p[0], p[1], th]))
        out.append(ps)
    msg.poses = out
    return msg


def grid_msg(t: float, grid: OccupancyGrid, frame: str = "map") -> GridMsg:
    """``nav_msgs/OccupancyGrid`` (row 0 at the origin, as in toponav and ROS)."""
    geo = grid.geometry
    msg = GridMsg()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    info = MapMetaData()
    info.resolution = float(geo.resolution)
    info.height, info.width = int(geo.shape[0]), int(geo.shape[1])
    ox, oy, oth = (float(v) for v in geo.origin)
    info.origin = pose_msg(np.array([ox, oy, oth]))
    msg.info = info
    msg.data = np.asarray(grid.data, dtype=np.int8).ravel().tolist()
    return msg


def place_markers(t: float, places: dict[str, np.ndarray], frame: str = "map") -> list[Marker]:
    """A sphere and a text label per named place."""
    out = []
    for k, (name, xy) in enumerate(sorted(places.items())):
        for kind, ns in ((Marker.SPHERE, "places"), (Marker.TEXT_VIEW_FACING, "place_names")):
            m = Marker()
            m.header.stamp = stamp(t)
            m.header.frame_id = frame
            m.ns, m.id, m.type, m.action = ns, k, kind, Marker.ADD
            m.pose.position.x, m.pose.position.y = float(xy[0]), float(xy[1])
            m.pose.position.z = 0.0 if kind == Marker.SPHERE else 0.6
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = m.scale.z = 0.4
            m.color.r, m.color.g, m.color.b, m.color.a = (0.1, 0.5, 0.9, 0.9)
            if kind == Marker.TEXT_VIEW_FACING:
                m.text = name
                m.color.r, m.color.g, m.color.b = 1.0, 1.0, 1.0
            out.append(m)
    return out


def graph_markers(t: float, nodes_xy: np.ndarray, edges: list[tuple[int, int]], frame: str = "map") -> list[Marker]:
    """The topological graph: nodes as spheres, edges as one line list."""
    from geometry_msgs.msg import Point

    nodes = Marker()
    nodes.header.stamp = stamp(t)
    nodes.header.frame_id = frame
    nodes.ns, nodes.id, nodes.type, nodes.action = "graph_nodes", 0, Marker.SPHERE_LIST, Marker.ADD
    nodes.pose.orientation.w = 1.0
    nodes.scale.x = nodes.scale.y = nodes.scale.z = 0.3
    nodes.color.r, nodes.color.g, nodes.color.b, nodes.color.a = (0.9, 0.5, 0.1, 0.9)
    nodes.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in nodes_xy]
    lines = Marker()
    lines.header = nodes.header
    lines.ns, lines.id, lines.type, lines.action = "graph_edges", 0, Marker.LINE_LIST, Marker.ADD
    lines.pose.orientation.w = 1.0
    lines.scale.x = 0.05
    lines.color.r, lines.color.g, lines.color.b, lines.color.a = (0.9, 0.5, 0.1, 0.6)
    pts = []
    for a, b in edges:
        pts.append(Point(x=float(nodes_xy[a][0]), y=float(nodes_xy[a][1]), z=0.0))
        pts.append(Point(x=float(nodes_xy[b][0]), y=float(nodes_xy[b][1]), z=0.0))
    lines.points = pts
    return [nodes, lines]


def marker_array(markers: list[Marker]) -> MarkerArray:
    msg = MarkerArray()
    msg.markers = markers
    return msg
