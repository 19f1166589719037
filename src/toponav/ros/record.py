"""Record topics into a ROS 2 bag (rosbag2 format, sqlite3 or MCAP) with the ``rosbags`` writer.

The messages are stored as they came off the wire (serialized CDR), stamped
with the recorder's clock at arrival (simulated time under
``use_sim_time``), so ``ros2 bag`` and :func:`toponav.io.rosbag.read_bag`
(``toponav log localize``) read the result. The bag is written into a
temporary folder beside the destination and moved there when recording
ends, so a bag at the destination is always complete.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from toponav.core.errors import OutputError, ToponavError

#: Recorded when no topic is named: what ``toponav log localize`` and a look at the run need.
DEFAULT_TOPICS = ("/scan", "/odom", "/ground_truth", "/toponav/pose", "/toponav/status", "/cmd_vel")


def get_message(msgtype: str):
    """The Python class of a ROS 2 message type ``pkg/msg/Name``."""
    import importlib

    pkg, kind, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError):
        raise ToponavError(
            f"message type {msgtype}: its package is not installed (pip install ros-{pkg.replace('_', '-')})"
        ) from None


class BagRecorder(Node):
    """Subscribes the given topics (their types from the ROS graph) and writes each message to a bag."""

    def __init__(self, out: Path, topics: list[str], *, storage: str = "sqlite3", node_name: str = "toponav_record"):
        super().__init__(node_name)
        out = Path(out)
        if out.exists():
            raise OutputError(f"{out}: already exists; a bag is a new folder")
        if not out.absolute().parent.is_dir():
            raise OutputError(f"{out}: folder {out.absolute().parent} does not exist")
        if storage not in ("sqlite3", "mcap"):
            raise ToponavError(f"--storage: expected sqlite3 or mcap, got {storage!r}")
        self.out = out
        self.topics = list(dict.fromkeys(topics))
        self._tmp = out.absolute().parent / f".{out.name}.partial-{os.getpid()}"
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = Writer(self._tmp, version=8, storage_plugin=plugin)
        self.writer.open()
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.counts: dict[str, int] = {}
        self._conns: dict[str, object] = {}
        self._subs = []

    def subscribe_when_seen(self, wait_s: float) -> list[str]:
        """Subscribe each topic once the graph shows its type; returns those never seen within ``wait_s``."""
        end = time.monotonic() + wait_s
        missing = set(self.topics)
        while missing and time.monotonic() < end:
            types = dict(self.get_topic_names_and_types())
            for topic in sorted(missing):
                if topic in types and types[topic]:
                    try:
                        self._subscribe(topic, types[topic][0])
                    except ToponavError as err:
                        self.get_logger().warning(f"{topic}: not recorded: {err}")
                    missing.discard(topic)
            if missing:
                rclpy.spin_once(self, timeout_sec=0.1)
        return sorted(missing)

    def _subscribe(self, topic: str, msgtype: str) -> None:
        cls = get_message(msgtype)
        infos = self.get_publishers_info_by_topic(topic)
        reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        qos = QoSProfile(
            depth=100, reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
        )
        self._conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.typestore)
        self.counts[topic] = 0
        self._subs.append(
            self.create_subscription(cls, topic, lambda data, t=topic: self._write(t, data), qos, raw=True)
        )

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self._conns[topic], self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def close(self) -> Path:
        """Finish the bag and move it to its destination."""
        self.writer.close()
        if self.out.exists():
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise OutputError(f"{self.out}: appeared while recording; the bag is left out")
        # rosbag2 names the storage file after the folder: keep that true at the destination.
        for f in self._tmp.iterdir():
            if f.name.startswith(self._tmp.name):
                f.rename(self._tmp / f.name.replace(self._tmp.name, self.out.name, 1))
        meta = self._tmp / "metadata.yaml"
        meta.write_text(meta.read_text().replace(self._tmp.name, self.out.name))
        os.replace(self._tmp, self.out)
        return self.out


def record_until(rec: BagRecorder, duration_s: float | None) -> None:
    """Spin the recorder for ``duration_s`` wall seconds, or until Ctrl-C / a shutdown."""
    from rclpy.executors import ExternalShutdownException

    end = None if duration_s is None else time.monotonic() + duration_s
    try:
        while rclpy.ok() and (end is None or time.monotonic() < end):
            rclpy.spin_once(rec, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
