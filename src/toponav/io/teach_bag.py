"""Teach runs from ROS bags (and into them), so a real robot's teach drive works like a simulated one.

A teach bag holds (read with the ``rosbags`` library, no ROS install):

- an image topic: ``sensor_msgs/Image`` (``rgb8``, ``bgr8``, ``rgba8``,
  ``bgra8`` or ``mono8``) or ``sensor_msgs/CompressedImage`` (PNG / JPEG);
  every image is a frame, at its header stamp;
- an odometry topic (``nav_msgs/Odometry``), interpolated at each frame
  (frames outside the odometry are left out);
- a names topic (``std_msgs/String``): each message is a place name typed at
  the message's bag time; it belongs to the last frame taken at or before
  that time;
- optionally a reference pose topic (``nav_msgs/Odometry`` or
  ``geometry_msgs/PoseStamped``) kept as the frames' true poses.

Topics are found by type when there is one of each, else named. The camera
model is not in the bag: pass a :class:`~toponav.core.types.CameraSpec` (the
default is a 360 deg panorama of the images' size). Anything wrong raises
:class:`~toponav.core.errors.TeachRunError` naming the bag and the topic.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from toponav.core.errors import ConfigError, MapFormatError, TeachRunError
from toponav.core.teach import PLACE, TeachEvent, TeachRun
from toponav.core.types import CameraSpec
from toponav.io.rosbag import _bag_paths, _pose_of, _stamp, interpolate_poses

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
ODOM_TYPE = "nav_msgs/msg/Odometry"
NAME_TYPE = "std_msgs/msg/String"
REF_TYPES = (ODOM_TYPE, "geometry_msgs/msg/PoseStamped")


def _decode(msg, msgtype: str, where: str) -> np.ndarray:
    if msgtype.endswith("CompressedImage"):
        img = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise TeachRunError(f"{where}: a compressed image does not decode")
        return np.ascontiguousarray(img[:, :, ::-1])
    h, w, enc = int(msg.height), int(msg.width), str(msg.encoding).lower()
    ch = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}.get(enc)
    if ch is None:
        raise TeachRunError(f"{where}: image encoding {msg.encoding!r} is not one of rgb8, bgr8, rgba8, bgra8, mono8")
    data = np.frombuffer(bytes(msg.data), np.uint8)
    step = int(msg.step) or w * ch
    if data.size < h * step:
        raise TeachRunError(f"{where}: image data holds {data.size} bytes, expected {h * step}")
    a = data[: h * step].reshape(h, step)[:, : w * ch].reshape(h, w, ch)
    if enc == "mono8":
        return np.ascontiguousarray(np.repeat(a, 3, axis=2))
    if enc.startswith("bgr"):
        a = a[:, :, [2, 1, 0]]
    return np.ascontiguousarray(a[:, :, :3])


def _pick(topics: dict[str, str], wanted: str | None, types: tuple[str, ...], what: str, path: Path) -> str | None:
    if wanted is not None:
        if wanted not in topics:
            raise TeachRunError(f"{path}: no {what} topic {wanted!r}; topics: {', '.join(sorted(topics)) or 'none'}")
        if topics[wanted] not in types:
            raise TeachRunError(f"{path}: topic {wanted!r} is a {topics[wanted]}, expected {' or '.join(types)}")
        return wanted
    found = sorted(t for t, ty in topics.items() if ty in types)
    if len(found) > 1:
        raise ConfigError(f"{path}: several {what} topics ({', '.join(found)}); name one")
    return found[0] if found else None


def read_teach_bag(
    path: str | Path,
    *,
    image_topic: str | None = None,
    odom_topic: str | None = None,
    names_topic: str | None = None,
    reference_topic: str | None = None,
    camera: CameraSpec | None = None,
) -> TeachRun:
    """A teach run from a ROS 1 or ROS 2 bag (see the module docstring).

    Raises
    ------
    TeachRunError
        Not a bag, no image or odometry topic, undecodable images, no frame
        inside the odometry.
    ConfigError
        Several candidate topics of one kind and none named.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if not p.exists():
        raise TeachRunError(f"{p}: no such bag")
    try:
        reader = AnyReader(_bag_paths(p), default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as err:  # rosbags raises its own error types per format
        raise TeachRunError(f"{p}: not a readable bag ({type(err).__name__}: {err})") from None
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        img_t = _pick(topics, image_topic, IMAGE_TYPES, "image", p)
        odom_t = _pick(topics, odom_topic, (ODOM_TYPE,), "odometry", p)
        ref_types = REF_TYPES if reference_topic else ()
        if img_t is None:
            raise TeachRunError(f"{p}: no image topic (sensor_msgs/Image or CompressedImage)")
        if odom_t is None:
            raise TeachRunError(f"{p}: no odometry topic (nav_msgs/Odometry)")
        names_t = _pick(topics, names_topic, (NAME_TYPE,), "names", p)
        ref_t = _pick(topics, reference_topic, ref_types, "reference", p) if reference_topic else None
        t_img, images, t_od, od, t_ref, ref, names = [], [], [], [], [], [], []
        conns = [c for c in reader.connections if c.topic in {img_t, odom_t, names_t, ref_t}]
        for conn, stamp, raw in reader.messages(connections=conns):
            where = f"{p}: {conn.topic}"
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:
                raise TeachRunError(f"{where}: a message does not deserialize ({err})") from None
            if conn.topic == img_t:
                t_img.append(_stamp(msg.header))
                images.append(_decode(msg, conn.msgtype, where))
            elif conn.topic == odom_t:
                tt, pose = _pose_of(msg, conn.msgtype)
                t_od.append(tt)
                od.append(pose)
            elif conn.topic == names_t:
                names.append((stamp * 1e-9, str(msg.data).strip()))
            elif conn.topic == ref_t:
                tt, pose = _pose_of(msg, conn.msgtype)
                t_ref.append(tt)
                ref.append(pose)
    finally:
        reader.close()
    if not images:
        raise TeachRunError(f"{p}: {img_t}: no images")
    order = np.argsort(np.asarray(t_img), kind="stable")
    t_img = np.asarray(t_img)[order]
    images = [images[i] for i in order]
    if any(im.shape != images[0].shape for im in images):
        raise TeachRunError(f"{p}: {img_t}: the images are not all of one size")
    keep = np.r_[True, np.diff(t_img) > 0]
    o = np.argsort(np.asarray(t_od), kind="stable")
    odom = interpolate_poses(t_img, np.asarray(t_od)[o], np.asarray(od).reshape(-1, 3)[o])
    keep &= np.all(np.isfinite(odom), axis=1)
    if not keep.any():
        raise TeachRunError(f"{p}: no image lies within the odometry ({odom_t})")
    idx = np.flatnonzero(keep)
    t_img, odom, images = t_img[idx], odom[idx], [images[i] for i in idx]
    truth = None
    if ref_t is not None:
        o = np.argsort(np.asarray(t_ref), kind="stable")
        truth = interpolate_poses(t_img, np.asarray(t_ref)[o], np.asarray(ref).reshape(-1, 3)[o])
    events = []
    for tn, name in sorted(names):
        if not name:
            continue
        f = max(int(np.searchsorted(t_img, tn, side="right")) - 1, 0)
        events.append(TeachEvent(f, float(t_img[f]), PLACE, name))
    h, w = images[0].shape[:2]
    cam = camera or CameraSpec(width=w, height=h)
    if (cam.width, cam.height) != (w, h):
        raise TeachRunError(f"{p}: the camera model is {cam.width} x {cam.height} px but the images are {w} x {h}")
    meta = {"source": "bag", "bag": str(p), "image_topic": img_t, "odom_topic": odom_t, "names_topic": names_t}
    return TeachRun(t=t_img, odom=odom, images=images, truth=truth, events=tuple(events), camera=cam, meta=meta)


def write_teach_bag(
    run: TeachRun,
    path: str | Path,
    *,
    image_topic: str = "/camera/image_raw",
    odom_topic: str = "/odom",
    names_topic: str = "/teach/place",
    reference_topic: str | None = "/ground_truth",
) -> Path:
    """Write ``run`` as a ROS 2 bag folder (images ``rgb8``, odometry, names, and the true poses when it has them).

    Raises
    ------
    MapFormatError
        When ``path`` exists already or the run has no images.
    """
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    if p.exists():
        raise MapFormatError(f"{p}: exists; a bag is written to a new path")
    if run.images is None:
        raise MapFormatError("a teach run without images cannot be written as a bag")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]

    def header(stamp: float, frame: str):
        sec = int(math.floor(stamp))
        return Header(stamp=Time(sec=sec, nanosec=min(int(round((stamp - sec) * 1e9)), 999_999_999)), frame_id=frame)

    def pose(q3):
        return T["geometry_msgs/msg/Pose"](
            position=Point(x=float(q3[0]), y=float(q3[1]), z=0.0),
            orientation=Quat(x=0.0, y=0.0, z=math.sin(q3[2] / 2), w=math.cos(q3[2] / 2)),
        )

    zero = Vec(x=0.0, y=0.0, z=0.0)
    with Writer(p, version=9) as writer:
        c_img = writer.add_connection(image_topic, "sensor_msgs/msg/Image", typestore=ts)
        c_od = writer.add_connection(odom_topic, ODOM_TYPE, typestore=ts)
        c_nm = writer.add_connection(names_topic, NAME_TYPE, typestore=ts)
        c_ref = None
        if reference_topic and run.truth is not None:
            c_ref = writer.add_connection(reference_topic, "geometry_msgs/msg/PoseStamped", typestore=ts)
        by_frame: dict[int, list[str]] = {}
        for e in run.places():
            by_frame.setdefault(e.frame, []).append(e.value)
        for i in range(len(run)):
            t = float(run.t[i])
            ns = int(round(t * 1e9))
            im = np.ascontiguousarray(run.images[i])
            h, w = im.shape[:2]
            msg = T["sensor_msgs/msg/Image"](
                header=header(t, "camera"),
                height=h,
                width=w,
                encoding="rgb8",
                is_bigendian=0,
                step=w * 3,
                data=im.reshape(-1),
            )
            writer.write(c_img, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
            od = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(run.odom[i]), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
                ),
            )
            writer.write(c_od, ns, ts.serialize_cdr(od, ODOM_TYPE))
            if c_ref is not None:
                ps = T["geometry_msgs/msg/PoseStamped"](header=header(t, "world"), pose=pose(run.truth[i]))
                writer.write(c_ref, ns, ts.serialize_cdr(ps, "geometry_msgs/msg/PoseStamped"))
            for name in by_frame.get(i, []):
                # Typed just after the frame was taken (1 ms), as a person's key press follows what they see.
                writer.write(c_nm, ns + 1_000_000, ts.serialize_cdr(T[NAME_TYPE](data=name), NAME_TYPE))
    return p


__all__ = ["read_teach_bag", "write_teach_bag"]
