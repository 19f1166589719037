"""Send one goal to a running node and wait for its answer on ``/toponav/status``."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String

from toponav.core.errors import ToponavError
from toponav.ros import messages as M
from toponav.ros.node import RELIABLE


def send_goal(place: str | None, xy: Sequence[float] | None, wait_s: float) -> dict[str, Any]:
    """Publish ``place`` on ``/toponav/goal`` (or the pose ``xy`` on ``/goal_pose``) once a node listens,
    and return the node's next status that answers it (taken, or refused with a note)."""
    node = rclpy.create_node("toponav_goal")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    last: dict[str, Any] = {}

    def on_status(msg) -> None:
        try:
            doc = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(doc, dict):
            last.clear()
            last.update(doc)

    node.create_subscription(String, "/toponav/status", on_status, RELIABLE)
    if place is not None:
        pub = node.create_publisher(String, "/toponav/goal", RELIABLE)
        msg = String(data=place)
    else:
        pub = node.create_publisher(PoseStamped, "/goal_pose", RELIABLE)
        msg = PoseStamped()
        msg.header.frame_id = "map"
        theta = float(xy[2]) if len(xy) > 2 else 0.0
        msg.pose = M.pose_msg(np.array([float(xy[0]), float(xy[1]), theta]))
    end = time.monotonic() + wait_s
    try:
        while pub.get_subscription_count() == 0 or not last:
            if time.monotonic() > end:
                raise ToponavError(f"no `toponav ros node` listened within {wait_s:g} s (same ROS_DOMAIN_ID?)")
            ex.spin_once(timeout_sec=0.05)
        seq0, rejected0 = int(last.get("goal_seq", 0)), int(last.get("goals_rejected", 0))
        pub.publish(msg)
        while True:
            if time.monotonic() > end:
                raise ToponavError(f"the node did not answer the goal within {wait_s:g} s")
            ex.spin_once(timeout_sec=0.05)
            if int(last.get("goal_seq", 0)) > seq0 or int(last.get("goals_rejected", 0)) > rejected0:
                return dict(last)
    finally:
        ex.remove_node(node)
        node.destroy_node()
