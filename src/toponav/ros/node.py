"""A navigation method as a ROS 2 node.

Subscribes ``/scan`` (sensor_msgs/LaserScan, sensor-data QoS unless
``scan_reliable``), ``/odom`` (nav_msgs/Odometry), ``/camera/image``
(sensor_msgs/Image), goals on ``/toponav/goal`` (std_msgs/String, a place
name) and ``/goal_pose`` (geometry_msgs/PoseStamped, RViz's goal tool, in the
``map`` frame), and a start on ``/initialpose``
(PoseWithCovarianceStamped, RViz's pose tool). Publishes ``/cmd_vel``
(Twist), ``/toponav/pose`` (PoseWithCovarianceStamped), ``/toponav/particles``
(PoseArray), ``/toponav/path`` (nav_msgs/Path), ``/toponav/graph``
(MarkerArray), ``/toponav/map`` (OccupancyGrid, transient local) and
``/toponav/status`` (std_msgs/String holding a JSON object).

The control cycle is the scan: each scan, paired by stamp with the odometry
(:class:`~toponav.ros.assembler.ObservationAssembler`), is one
:meth:`Navigator.step`, and its command is published at once; the
observation's time is the scan's stamp, so the node's behaviour depends on
message time only (``use_sim_time`` and ``/clock`` set the node's own clock,
used only for logging). Input that cannot be used is counted per topic and
reason in the status, never raised.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import replace
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovarianceStamped, TransformStamped, Twist
from nav_msgs.msg import OccupancyGrid as GridMsg
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Image
from sensor_msgs.msg import LaserScan as ScanMsg
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from toponav.core.errors import ToponavError
from toponav.core.rng import spawn_rngs
from toponav.core.se2 import compose, inverse
from toponav.core.types import Command, Observation
from toponav.navigation import make_navigator
from toponav.navigation.base import Goal, Navigator, StartHint
from toponav.ros import messages as M
from toponav.ros.assembler import InputCounters, LatencyStats, ObservationAssembler, status_state
from toponav.ros.setup import NodeSetup, nest_dotted

RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


class NavigatorNode(Node):
    """One navigation method behind the standard topics (see the module docstring)."""

    def __init__(self, setup: NodeSetup, *, node_name: str = "toponav", scan_reliable: bool | None = None) -> None:
        super().__init__(
            node_name,
            allow_undeclared_parameters=True,
            automatically_declare_parameters_from_overrides=True,
        )
        self._param_default("scan_reliable", bool(scan_reliable) if scan_reliable is not None else False)
        self._param_default("laser_offset", [float(v) for v in setup.robot.lidar.T_base_laser])
        self._param_default("particles_hz", 2.0)
        self._param_default("particles_max", 300)
        self._param_default("require_image", setup.robot.camera is not None)
        overrides = {k: p.value for k, p in self.get_parameters_by_prefix("params").items()}
        if overrides:
            setup = setup.with_params(nest_dotted(overrides))
        self.setup = setup
        self.prior = setup.prior
        self.beams = int(setup.robot.lidar.beams)
        self.T_base_laser = np.asarray(self.get_parameter("laser_offset").value, dtype=np.float64).reshape(3)
        self.nav: Navigator = self._make_navigator()
        self._lidar_pending = setup.lidar_from_scan
        self.counters = InputCounters()
        self.received: Counter = Counter()
        """Messages that arrived per topic (``scan``, ``odom``, ``image``, ...) and ``with_image`` steps."""
        self.assembler = ObservationAssembler(
            self.counters, require_image=bool(self.get_parameter("require_image").value)
        )
        self.latency = LatencyStats()
        self._recv: dict[float, float] = {}
        self._start: StartHint = setup.start
        self._start_odom: np.ndarray | None = None
        self._started = False
        self._goal: Goal | None = None
        self._goal_active = False
        self._goal_seq = 0
        self._rejected = 0
        self._last_t: float | None = None
        self._reason = ""
        self._note = ""
        self._steps = 0
        self._last_particles_t = -np.inf
        self._last_path_id: int | None = None
        self._last_path_t = -np.inf
        self._latency_summary: dict[str, Any] = self.latency.summary()

        scan_qos = RELIABLE if self.get_parameter("scan_reliable").value else qos_profile_sensor_data
        self.pub_cmd = self.create_publisher(Twist, "/cmd_vel", RELIABLE)
        self.pub_status = self.create_publisher(String, "/toponav/status", RELIABLE)
        self.pub_pose = self.create_publisher(PoseWithCovarianceStamped, "/toponav/pose", RELIABLE)
        self.pub_map_odom = self.create_publisher(TransformStamped, "/toponav/map_to_odom", RELIABLE)
        self.pub_particles = self.create_publisher(PoseArray, "/toponav/particles", RELIABLE)
        self.pub_path = self.create_publisher(Path, "/toponav/path", RELIABLE)
        self.pub_graph = self.create_publisher(MarkerArray, "/toponav/graph", LATCHED)
        self.pub_map = self.create_publisher(GridMsg, "/toponav/map", LATCHED)
        self.create_subscription(ScanMsg, "/scan", self._on_scan, scan_qos)
        self.create_subscription(Odometry, "/odom", self._on_odom, RELIABLE)
        self.create_subscription(Image, "/camera/image", self._on_image, qos_profile_sensor_data)
        self.create_subscription(String, "/toponav/goal", self._on_goal, RELIABLE)
        self.create_subscription(PoseStamped, "/goal_pose", self._on_goal_pose, RELIABLE)
        self.create_subscription(PoseWithCovarianceStamped, "/initialpose", self._on_initialpose, RELIABLE)
        self._publish_prior()
        self._publish_status()
        # A heartbeat on the wall clock: the status reaches late subscribers even while no scan comes.
        self.create_timer(1.0, self._publish_status, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _make_navigator(self) -> Navigator:
        _, nav_rng = spawn_rngs(self.setup.seed, 2)
        return make_navigator(self.setup.method, self.setup.robot, self.setup.params, nav_rng)

    def _adopt_lidar(self, msg) -> None:
        """Without a robot description: the lidar of the first usable scan becomes the robot's."""
        self._lidar_pending = False
        try:
            lidar = M.lidar_from_msg(msg, self.T_base_laser)
        except (ToponavError, M.BadMessage) as err:
            self._bad("scan", f"cannot describe the lidar: {err}")
            return
        self.setup = replace(self.setup, robot=replace(self.setup.robot, lidar=lidar))
        self.beams = lidar.beams
        self.nav = self._make_navigator()
        self.get_logger().info(
            f"lidar from the first scan: {lidar.beams} beams over {lidar.fov_deg:.1f} deg, "
            f"range [{lidar.min_range:g}, {lidar.max_range:g}] m"
        )

    def _param_default(self, name: str, value) -> None:
        if not self.has_parameter(name):
            self.declare_parameter(name, value)

    # -- inputs ----------------------------------------------------------------------------
    def _bad(self, topic: str, reason: str) -> None:
        self.counters.add(topic, reason)
        n = self.counters.total(topic)
        if n <= 3 or n % 100 == 0:
            self.get_logger().warning(f"{topic}: dropped a message ({reason}); {n} so far")

    def _on_scan(self, msg) -> None:
        t_recv = time.perf_counter()
        self.received["scan"] += 1
        if self._lidar_pending and not self._started and len(msg.ranges) > 0:
            self._adopt_lidar(msg)
        try:
            t, scan = M.scan_from_msg(msg, self.T_base_laser, self.beams)
        except M.BadMessage as err:
            self._bad("scan", str(err))
            self._publish_status()
            return
        self._recv[t] = t_recv
        for obs in self.assembler.on_scan(t, scan):
            self._step(obs)

    def _on_odom(self, msg) -> None:
        self.received["odom"] += 1
        try:
            t, pose = M.odom_from_msg(msg)
        except M.BadMessage as err:
            self._bad("odom", str(err))
            return
        if self._start_odom is None:
            self._start_odom = pose
        for obs in self.assembler.on_odom(t, pose):
            self._step(obs)

    def _on_image(self, msg) -> None:
        self.received["image"] += 1
        try:
            t, img = M.image_from_msg(msg)
        except M.BadMessage as err:
            self._bad("image", str(err))
            return
        for obs in self.assembler.on_image(t, img):
            self._step(obs)

    def _accept_goal(self, goal: Goal) -> None:
        self._goal = goal
        self._goal_seq += 1
        self._note = f"goal {goal.label()} accepted"
        self.get_logger().info(f"goal {goal.label()}")
        self._apply_goal(goal)
        self._publish_status()

    def _on_goal(self, msg) -> None:
        name = str(msg.data).strip()
        if not name:
            self._bad("goal", "empty place name")
            self._rejected += 1
            self._note = "goal rejected: empty place name"
            self._publish_status()
            return
        if name not in self.prior.places:
            known = ", ".join(sorted(self.prior.places)) or "none"
            self.counters.add("goal", "unknown place")
            self._rejected += 1
            self._note = f"goal rejected: unknown place {name!r}; known: {known}"
            self.get_logger().warning(self._note)
            self._publish_status()
            return
        self._accept_goal(Goal(position=self.prior.place(name).copy(), name=name))

    def _on_goal_pose(self, msg) -> None:
        frame = msg.header.frame_id.lstrip("/")
        try:
            if frame not in ("map", ""):
                raise M.BadMessage(f"frame {frame!r}, expected 'map'")
            p = M.pose_from_msg(msg.pose)
        except M.BadMessage as err:
            self._bad("goal_pose", str(err))
            self._rejected += 1
            self._note = f"goal rejected: {err}"
            self._publish_status()
            return
        self._accept_goal(Goal(position=p[:2].copy()))

    def _on_initialpose(self, msg) -> None:
        try:
            if msg.header.frame_id.lstrip("/") not in ("map", ""):
                raise M.BadMessage(f"frame {msg.header.frame_id!r}, expected 'map'")
            p = M.pose_from_msg(msg.pose.pose)
        except M.BadMessage as err:
            self._bad("initialpose", str(err))
            return
        cov = np.asarray(msg.pose.covariance, dtype=np.float64).reshape(6, 6)
        std = tuple(float(np.sqrt(max(cov[i, i], 0.0))) or d for i, d in zip((0, 1, 5), (0.2, 0.2, 0.1)))
        latest = self.assembler.latest_odom
        self._start = StartHint(pose=p, std=std)
        self._start_odom = None if latest is None else latest[1]
        self._note = f"initial pose ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})"
        if self._started:
            # Start afresh from the given pose: toward the current goal, or at the next goal.
            self._started = False
            if self._goal is not None and self._goal_active:
                self._apply_goal(self._goal)
        self._publish_status()

    # -- the control cycle ---------------------------------------------------------------
    def _start_hint(self, odom: np.ndarray) -> StartHint:
        """The start, carried by odometry from when it was given to now."""
        h = self._start
        if h.pose is None or self._start_odom is None or np.array_equal(self._start_odom, odom):
            return h
        delta = compose(inverse(self._start_odom), odom)
        return StartHint(pose=compose(h.pose, delta), std=h.std, place=h.place)

    def _apply_goal(self, goal: Goal) -> None:
        """Start the method toward ``goal`` (the first time: from the start, carried by odometry to the
        latest pose) or hand it the new goal; a method that cannot start reports it as ``failed``."""
        self._goal_active, self._reason = True, ""
        try:
            if not self._started:
                latest = self.assembler.latest_odom
                hint = self._start if latest is None else self._start_hint(latest[1])
                self.nav.reset(self.prior, hint, goal)
                self._started = True
            else:
                self.nav.set_goal(goal)
        except ToponavError as err:
            self._goal_active = False
            self._reason = str(err)
            self._note = f"goal {goal.label()} not started: {err}"
            self.get_logger().error(self._note)

    def _step(self, obs: Observation) -> None:
        t_recv = self._recv.pop(obs.t, time.perf_counter())
        if obs.image is not None:
            self.received["with_image"] += 1
        if len(self._recv) > 100:
            self._recv.clear()
        cmd = Command(0.0, 0.0)
        if self._started and self._goal_active:
            try:
                cmd = self.nav.step(obs)
            except Exception as err:  # a navigator bug must not take the robot's node down
                self.get_logger().error(f"navigator step failed at t={obs.t:.3f}: {type(err).__name__}: {err}")
                self._goal_active = False
                self._reason = f"navigator error: {type(err).__name__}: {err}"
                cmd = Command(0.0, 0.0)
            if self.nav.status.done:
                self._goal_active = False
                self._reason = self.nav.status.reason
        self.pub_cmd.publish(M.twist_msg(cmd))
        self.latency.add(time.perf_counter() - t_recv)
        self._steps += 1
        self._last_t = obs.t
        if self._steps % 20 == 0:
            self._latency_summary = self.latency.summary()
        self._publish_status()
        self._publish_outputs(obs.t, obs.odom)

    # -- outputs ---------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """The status object published on ``/toponav/status``."""
        nav_state = self.nav.status.state if self._started else None
        localizer = self.nav.localizer_state() if self._started else None
        state = status_state(self._started, self._goal_active, nav_state, localizer)
        if self._goal is not None and not self._goal_active and not self._started and self._reason:
            state = "failed"
        reason = self._reason
        if state in ("driving", "lost") and self._started:
            reason = self.nav.status.reason
        return {
            "state": state,
            "goal": None if self._goal is None else self._goal.label(),
            "reason": reason,
            "note": self._note,
            "goal_seq": self._goal_seq,
            "goals_rejected": self._rejected,
            "t": self._last_t,
            "steps": self._steps,
            "method": self.setup.method,
            "localizer": localizer,
            "places": len(self.prior.places),
            "input_errors": self.counters.total(),
            "input_errors_by_topic": self.counters.as_dict(),
            "latency": self._latency_summary,
        }

    def _publish_status(self) -> None:
        self.pub_status.publish(String(data=json.dumps(self.status())))

    def _publish_prior(self) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.prior.grid is not None:
            self.pub_map.publish(M.grid_msg(now, self.prior.grid))
        markers = M.place_markers(now, self.prior.places)
        graph = self._topomap()
        if graph is not None:
            ids = graph.node_ids
            index = {n: i for i, n in enumerate(ids)}
            xy = graph.positions()[:, :2]
            edges = [(index[e.source], index[e.target]) for e in graph.edges]
            markers += M.graph_markers(now, xy, edges)
        self.pub_graph.publish(M.marker_array(markers))

    def _topomap(self):
        if self.setup.method != "topometric":
            return None
        from toponav.navigation.topometric import load_or_build_topomap

        try:
            return load_or_build_topomap(self.prior, self.setup.robot, self.nav.config)
        except ToponavError as err:
            self.get_logger().warning(f"no graph to show: {err}")
            return None

    def _publish_outputs(self, t: float, odom: np.ndarray) -> None:
        if not self._started:
            return
        est = self.nav.estimate()
        tele = self.nav.telemetry()
        parts = tele.get("particles")
        if est is not None:
            est = np.asarray(est, dtype=np.float64)
            self.pub_pose.publish(M.pose_cov_msg(t, est, parts))
            # The transform a tf publisher would send: T_map_odom = T_map_base * inverse(T_odom_base).
            self.pub_map_odom.publish(M.transform_msg(t, compose(est, inverse(odom)), "map", "odom"))
        hz = float(self.get_parameter("particles_hz").value)
        if parts is not None and hz > 0 and t - self._last_particles_t >= 1.0 / hz:
            self._last_particles_t = t
            p = np.asarray(parts)
            k = int(self.get_parameter("particles_max").value)
            if len(p) > k:
                p = p[np.linspace(0, len(p) - 1, k).astype(int)]
            self.pub_particles.publish(M.pose_array_msg(t, p[:, :3]))
        path = tele.get("path")
        since = t - self._last_path_t
        if path is not None and len(path) and ((id(path) != self._last_path_id and since >= 0.5) or since >= 2.0):
            self._last_path_id, self._last_path_t = id(path), t
            self.pub_path.publish(M.path_msg(t, np.asarray(path)[:, :2]))

    def stats(self) -> dict[str, Any]:
        """Latency, input errors and steps, for ``--stats``."""
        return {
            "method": self.setup.method,
            "params": self.setup.params,
            "seed": self.setup.seed,
            "steps": self._steps,
            "latency": self.latency.summary(),
            "latency_s": [round(v, 7) for v in self.latency.samples],
            "input_errors": self.counters.as_dict(),
            "received": dict(sorted(self.received.items())),
            "lidar": {"beams": self.beams, "fov_deg": round(float(self.setup.robot.lidar.fov_deg), 3)},
            "status": self.status(),
        }


def spin_node(node: Node) -> None:
    """Spin until Ctrl-C or a shutdown of the context, without a traceback either way."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ex.remove_node(node)


def ok() -> bool:
    return rclpy.ok()
