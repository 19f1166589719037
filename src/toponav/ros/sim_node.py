"""The simulator as a ROS 2 robot, and a referee that runs a scenario's tasks through a node.

:class:`SimRobotNode` publishes what a robot's drivers would: ``/clock``
(rosgraph_msgs/Clock), ``/odom`` (nav_msgs/Odometry, ``odom`` ->
``base_link``), ``/scan`` (sensor_msgs/LaserScan, frame ``laser``),
``/camera/image`` (sensor_msgs/Image, ``rgb8``) when the scenario's robot has
a camera, and the truth on ``/ground_truth`` (nav_msgs/Odometry in the
``world`` frame); it drives the robot with ``/cmd_vel`` (geometry_msgs/Twist).

Two ways to keep time:

- **free running** at a real-time factor: a step every ``dt / factor`` wall
  seconds with the latest command (a command older than 0.5 s of simulated
  time counts as a stop, as a robot base's command timeout does);
- **lockstep**: after each observation the simulator waits for the node's
  answer (the command and the status of that observation's stamp) before it
  steps, so a run depends on message time only: the same scenario and seed
  give the same run, as fast as the node answers.

With tasks (:func:`run_tasks`), the simulator is also the referee of the
in-process runner (:func:`toponav.eval.runner.run_trial`): it sends each goal
(by name on ``/toponav/goal`` or as a pose on ``/goal_pose``), waits for the
node to acknowledge it, and scores each task with the truth: success within
``success_radius`` before the time limit and without collision; otherwise
``collision``, ``timeout``, ``stopped_short`` or the node's failure reason.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from sensor_msgs.msg import LaserScan as ScanMsg
from std_msgs.msg import String

from toponav.core.errors import ToponavError
from toponav.core.rng import spawn_rngs
from toponav.core.se2 import distance
from toponav.core.types import Command, Observation
from toponav.eval.metrics import summarize
from toponav.eval.runner import task_record
from toponav.eval.scenario import Scenario
from toponav.navigation.base import Goal
from toponav.ros import messages as M
from toponav.ros.assembler import LatencyStats, seconds_to_stamp, stamp_to_seconds
from toponav.sim.simulator import Simulator
from toponav.sim.world import World

RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: A command older than this [s of simulated time] stops the robot (free running).
CMD_TIMEOUT_S = 0.5
#: Lockstep: resend the scan after this long [s wall] without an answer (best-effort subscribers may drop it).
RESEND_AFTER_S = 2.0


def wire_time(t: float) -> float:
    """``t`` [s] as it reads after a trip through a ROS stamp."""
    return stamp_to_seconds(*seconds_to_stamp(t))


class SimRobotNode(Node):
    """A :class:`~toponav.sim.simulator.Simulator` behind a robot's topics (see the module docstring)."""

    def __init__(self, scenario: Scenario, seed: int = 0, *, node_name: str = "toponav_sim") -> None:
        super().__init__(node_name)
        self.scenario = scenario
        sim_rng, _ = spawn_rngs(int(seed), 2)
        self.sim = Simulator(
            World(scenario.world), scenario.robot, scenario.start_world, sim_rng, dt=scenario.dt,
            people=scenario.people,
        )  # fmt: skip
        self.pub_clock = self.create_publisher(Clock, "/clock", SENSOR)
        self.pub_odom = self.create_publisher(Odometry, "/odom", RELIABLE)
        self.pub_scan = self.create_publisher(ScanMsg, "/scan", SENSOR)
        self.pub_image = self.create_publisher(Image, "/camera/image", SENSOR)
        self.pub_truth = self.create_publisher(Odometry, "/ground_truth", RELIABLE)
        self.pub_goal = self.create_publisher(String, "/toponav/goal", RELIABLE)
        self.pub_goal_pose = self.create_publisher(PoseStamped, "/goal_pose", RELIABLE)
        self.create_subscription(Twist, "/cmd_vel", self._on_cmd, RELIABLE)
        self.create_subscription(String, "/toponav/status", self._on_status, RELIABLE)
        self.cmds: deque[tuple[float, Command]] = deque()
        self.status: dict[str, Any] | None = None
        self.bad_cmds = 0
        self._last_cmd: tuple[float, Command] | None = None
        self._last_scan = None
        self._last_image = None
        self._cmd = Command(0.0, 0.0)

    def _on_cmd(self, msg) -> None:
        try:
            cmd = M.command_from_twist(msg)
        except M.BadMessage:
            self.bad_cmds += 1
            return
        self.cmds.append((self.sim.t, cmd))
        self._last_cmd = (self.sim.t, cmd)

    def _on_status(self, msg) -> None:
        try:
            doc = json.loads(msg.data)
        except ValueError:
            return
        if isinstance(doc, dict):
            self.status = doc

    def publish_observation(self, obs: Observation) -> None:
        """``/clock``, ``/odom``, ``/ground_truth``, then the image and the scan, all stamped ``obs.t``."""
        t = obs.t
        self.pub_clock.publish(Clock(clock=M.stamp(t)))
        self.pub_odom.publish(M.odom_msg(t, obs.odom, self._cmd))
        truth = M.odom_msg(t, self.sim.truth)
        truth.header.frame_id = "world"
        self.pub_truth.publish(truth)
        self._last_image = None
        if obs.image is not None:
            self._last_image = M.image_msg(t, obs.image)
            self.pub_image.publish(self._last_image)
        if obs.scan is not None:
            self._last_scan = M.scan_msg(t, obs.scan)
            self.pub_scan.publish(self._last_scan)

    def resend_scan(self) -> None:
        """Publish the last image and scan again (a node that had them drops the copies)."""
        if self._last_image is not None:
            self.pub_image.publish(self._last_image)
        if self._last_scan is not None:
            self.pub_scan.publish(self._last_scan)

    def free_command(self) -> Command:
        """Free running: the latest command, or a stop when it is older than :data:`CMD_TIMEOUT_S`."""
        if self._last_cmd is None or self.sim.t - self._last_cmd[0] > CMD_TIMEOUT_S:
            return Command(0.0, 0.0)
        return self._last_cmd[1]

    def step(self, cmd: Command) -> None:
        self._cmd = cmd
        self.sim.step(cmd)

    def send_goal(self, goal: Goal, by: str) -> None:
        if by == "name":
            self.pub_goal.publish(String(data=str(goal.name)))
        else:
            msg = PoseStamped()
            msg.header.frame_id = "map"
            msg.header.stamp = M.stamp(self.sim.t)
            msg.pose = M.pose_msg(np.array([goal.position[0], goal.position[1], 0.0]))
            self.pub_goal_pose.publish(msg)


class Driver:
    """Spins a :class:`SimRobotNode` and steps it, free running or in lockstep."""

    def __init__(self, node: SimRobotNode, *, lockstep: bool, real_time_factor: float = 1.0,
                 answer_timeout_s: float = 60.0) -> None:  # fmt: skip
        if not lockstep and not real_time_factor > 0:
            raise ToponavError(f"--real-time-factor: expected > 0, got {real_time_factor}")
        self.node = node
        self.lockstep = bool(lockstep)
        self.period = node.sim.dt / float(real_time_factor) if not lockstep else 0.0
        self.answer_timeout_s = float(answer_timeout_s)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(node)
        self._next = time.monotonic()
        self.resends = 0
        self.round_trip = LatencyStats()
        """Lockstep: wall time from publishing an observation to holding the node's command."""

    def spin_once(self, timeout_s: float) -> None:
        """Handle what has arrived; a shutdown of the context (Ctrl-C, SIGTERM) is a KeyboardInterrupt."""
        try:
            self.ex.spin_once(timeout_sec=timeout_s)
        except ExternalShutdownException:
            raise KeyboardInterrupt from None

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.spin_once(min(left, 0.05))

    def wait_for(self, cond: Callable[[], bool], timeout_s: float, what: str, on_idle: Callable | None = None) -> None:
        start = time.monotonic()
        last = start
        while not cond():
            if not rclpy.ok():
                raise KeyboardInterrupt
            now = time.monotonic()
            if now - start > timeout_s:
                raise ToponavError(f"{what} within {timeout_s:.0f} s")
            if on_idle is not None and now - last > RESEND_AFTER_S:
                on_idle()
                last = now
            self.spin_once(0.02)

    def wait_for_node(self, timeout_s: float, goals: str | None) -> None:
        """Until a node subscribes to the robot's topics and publishes ``/cmd_vel`` and its status."""
        n = self.node

        def ready() -> bool:
            subs = n.pub_scan.get_subscription_count() > 0 and n.pub_odom.get_subscription_count() > 0
            pubs = n.count_publishers("/cmd_vel") > 0 and n.count_publishers("/toponav/status") > 0
            goal_pub = {"name": n.pub_goal, "pose": n.pub_goal_pose}.get(goals or "")
            return subs and pubs and (goal_pub is None or goal_pub.get_subscription_count() > 0)

        self.wait_for(ready, timeout_s, "no `toponav ros node` answered on this ROS_DOMAIN_ID (topics /scan, /odom, "
                      "/cmd_vel, /toponav/status)")  # fmt: skip
        self.wait_for(lambda: n.status is not None, timeout_s, "no status from the node")
        self.spin_for(0.3)

    def advance(self) -> Observation:
        """Publish the observation, get the command (per the timing mode), step the simulator."""
        n = self.node
        obs = n.sim.observe()
        t_pub = time.perf_counter()
        n.publish_observation(obs)
        if self.lockstep:
            want = wire_time(obs.t)

            def answered() -> bool:
                s = n.status
                return bool(n.cmds) and s is not None and s.get("t") is not None and s["t"] >= want

            def resend() -> None:
                self.resends += 1
                n.resend_scan()

            self.wait_for(answered, self.answer_timeout_s, f"no answer from the node to the scan at t={obs.t:.2f} s",
                          on_idle=resend)  # fmt: skip
            self.round_trip.add(time.perf_counter() - t_pub)
            _, cmd = n.cmds.popleft()
        else:
            self._next += self.period
            left = self._next - time.monotonic()
            if left < -1.0:  # far behind (a pause): do not rush to catch up
                self._next = time.monotonic()
            self.spin_for(max(left, 0.0))
            n.cmds.clear()
            cmd = n.free_command()
        n.step(cmd)
        return obs

    def close(self) -> None:
        self.ex.remove_node(self.node)


def run_free(driver: Driver, duration_s: float | None = None) -> None:
    """Step until Ctrl-C (or ``duration_s`` of simulated time)."""
    sim = driver.node.sim
    while rclpy.ok() and (duration_s is None or sim.t < duration_s):
        driver.advance()


def run_tasks(
    driver: Driver,
    *,
    goals_by: str = "name",
    seed: int = 0,
    on_task: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Send the scenario's tasks to the node in order and score them with the truth; the records of
    :func:`toponav.eval.runner.run_trial` (plus ``"transport": "ros"``)."""
    n = driver.node
    sc, sim = n.scenario, n.sim
    records: list[dict[str, Any]] = []
    from_place = sc.start_hint.place or "start"
    kidnapped = False
    for ti, task in enumerate(sc.tasks):
        goal = sc.goal(task)
        if goals_by == "pose":
            goal = Goal(position=goal.position)
        goal_world = sc.places[task].world
        seq0 = int((n.status or {}).get("goal_seq", 0))
        label = goal.label()
        n.send_goal(goal, goals_by)

        def acked(seq0=seq0, label=label) -> bool:
            s = n.status or {}
            return int(s.get("goal_seq", 0)) > seq0 and s.get("goal") == label

        driver.wait_for(acked, driver.answer_timeout_s, f"the node did not take the goal {label}",
                        on_idle=lambda goal=goal: n.send_goal(goal, goals_by))  # fmt: skip
        seq = int(n.status["goal_seq"])
        max_steps = int(np.ceil(sc.time_limit(ti) / sc.dt))
        t0, start_xy = sim.t, sim.truth[:2].copy()
        travelled0, coll0 = sim.distance_travelled, sim.collision_count
        success, reason = False, "timeout"
        for _ in range(max_steps):
            if sc.kidnap is not None and not kidnapped and sim.t >= sc.kidnap[0]:
                sim.kidnap(sc.kidnap[1])
                kidnapped = True
            driver.advance()
            if sim.collision_count > coll0:
                reason = "collision"
                break
            if distance(sim.truth, goal_world) <= sc.success_radius:
                success, reason = True, ""
                break
            s = n.status or {}
            if int(s.get("goal_seq", -1)) == seq and s.get("state") == "failed":
                reason = str(s.get("reason", "")).split(":", 1)[0] or "failed"
                break
            if int(s.get("goal_seq", -1)) == seq and s.get("state") == "reached":
                reason = "stopped_short"
                break
        rec: dict[str, Any] = task_record(
            seed, ti, from_place, task, success, reason, sim, t0, travelled0, coll0, start_xy, goal_world
        )
        rec["transport"] = "ros"
        records.append(rec)
        if on_task is not None:
            on_task(rec)
        from_place = task
    # Leave the robot standing: the node gets one more scan and the referee's run is over.
    return records


def results_document(scenario: Scenario, seed: int, records: list[dict[str, Any]], extra: dict[str, Any]) -> dict:
    """The results JSON of :meth:`toponav.eval.runner.RunResult.to_json`, for one seed run over ROS."""
    return {
        "format": "toponav.results",
        "version": 1,
        "scenario": scenario.name,
        "scenario_file": str(scenario.path.name),
        "method": scenario.method,
        "params": scenario.params,
        "seeds": [int(seed)],
        "tasks": list(scenario.tasks),
        "success_radius_m": scenario.success_radius,
        "transport": "ros",
        **extra,
        "summary": summarize(records),
        "records": records,
    }
