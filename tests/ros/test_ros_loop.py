"""toponav over ROS 2: node and simulator as two processes on loopback DDS, no mocks.

Each test uses its own ROS domain id (discovery kept on this host), so they
run side by side under pytest-xdist and beside other ROS users of the machine.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from toponav.eval.runner import run_trial
from toponav.eval.scenario import load_scenario
from toponav.ros.compare import ros_env, ros_trial, write_scenarios
from toponav.sim.worlds import world_path

pytestmark = pytest.mark.ros
LOOP = world_path("office-loop")


def _successes(records) -> int:
    return sum(bool(r["success"]) for r in records)


def _same_run(local, ros) -> None:
    """Within one task of the in-process runner; a task both runs reach takes about the same time."""
    assert abs(_successes(local) - _successes(ros)) <= 1, (local, ros)
    for a, b in zip(local, ros):
        assert a["goal"] == b["goal"]
        if a["success"] and b["success"]:
            assert abs(a["time_s"] - b["time_s"]) < 5.0, (a, b)


def _clean_input(run) -> None:
    """No input error, but for the copies of scans (and images) the simulator resent in lockstep after
    2 s without an answer (a loaded machine), which the node drops as stale."""
    resends = run["results"]["resends"]
    errs = run["node"]["input_errors"]
    stale = {
        "scan": {"stamp not after the previous scan": resends},
        "image": {"stamp not after the previous one": resends},
    }
    for topic, reasons in errs.items():
        allowed = stale.get(topic, {})
        assert set(reasons) <= set(allowed) and all(n <= allowed[k] for k, n in reasons.items()), errs


def test_metric_closed_loop_by_name_and_by_pose_is_the_in_process_run_and_records_a_bag(tmp_path):
    path = write_scenarios(tmp_path / "sc", ["metric"])["metric"]
    local = run_trial(load_scenario(path), 0).records
    env = ros_env(201)
    bag = tmp_path / "run"
    rec = subprocess.Popen(
        [sys.executable, "-m", "toponav", "ros", "record", str(bag), "--wait-topics", "60"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        by_name = ros_trial(
            path, 0, domain_id=201, goals="name", timeout_s=400, workdir=tmp_path / "name",
            node_args=("--ros-args", "-p", "use_sim_time:=true"),
        )  # fmt: skip
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    assert rec.returncode == 0, out
    _same_run(local, by_name["records"])
    assert all(r["success"] for r in by_name["records"]), by_name["records"]
    node = by_name["node"]
    assert node["steps"] > 100
    _clean_input(by_name)
    # The referee ends a task on the truth (as the runner does), maybe before the node says "reached".
    assert node["status"]["state"] in ("driving", "reached") and node["status"]["goal"] == "storage-1"
    # The same seed with goals as poses (and the node on its wall clock): message time only, so the
    # very same run, record for record.
    by_pose = ros_trial(path, 0, domain_id=201, goals="pose", timeout_s=400, workdir=tmp_path / "pose")
    assert by_pose["results"]["goals_by"] == "pose"
    assert by_pose["records"] == by_name["records"]

    # The recorded bag reads back as a robot log, and `toponav log localize` runs on it.
    from toponav.io.rosbag import bag_topics, read_bag

    topics = {t: n for t, _, n in bag_topics(bag)}
    assert topics["/scan"] > 100 and topics["/odom"] > 100 and topics["/cmd_vel"] > 100
    log = read_bag(bag, reference_topic="/ground_truth")
    assert log.params["odom_topic"] == "/odom" and len(log.t) > 100
    start = log.reference[0]
    assert np.all(np.isfinite(start))
    out_json = tmp_path / "loc.json"
    cmd = [sys.executable, "-m", "toponav", "log", "localize", str(bag), "--map", str(LOOP / "world.yaml"),
           "--reference-topic", "/ground_truth", "--init-pose", ",".join(f"{v:.4f}" for v in start),
           "--json", str(out_json)]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    doc = json.loads(out_json.read_text())
    assert doc["summary"]["scans"] == len(log.t)
    assert doc["summary"]["median_error_m"] < 0.3, doc["summary"]


@pytest.mark.slow
@pytest.mark.parametrize(("method", "domain"), [("topometric", 202), ("sketch", 203)])
def test_plan_and_sketch_methods_close_the_loop_over_ros(tmp_path, method, domain):
    path = write_scenarios(tmp_path / "sc", [method])[method]
    local = run_trial(load_scenario(path), 0).records
    ros = ros_trial(path, 0, domain_id=domain, timeout_s=400, workdir=tmp_path / "run")
    _same_run(local, ros["records"])
    assert _successes(ros["records"]) >= 1, ros["records"]


class _Probe:
    """A plain rclpy node in the test process: publishes to the toponav node, reads its status."""

    def __init__(self, domain: int, monkeypatch):
        import rclpy
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import String

        from toponav.ros.node import RELIABLE

        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("probe", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.status: dict | None = None
        self.cmds: list = []
        self.node.create_subscription(String, "/toponav/status", self._on_status, RELIABLE)
        self.node.create_subscription(Twist, "/cmd_vel", self.cmds.append, RELIABLE)
        self.goal = self.node.create_publisher(String, "/toponav/goal", RELIABLE)
        self.goal_pose = self.node.create_publisher(PoseStamped, "/goal_pose", RELIABLE)
        self.scan = self.node.create_publisher(LaserScan, "/scan", RELIABLE)
        self.odom = self.node.create_publisher(Odometry, "/odom", RELIABLE)
        from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped

        self.poses: list = []
        self.map_odom: list = []
        self.node.create_subscription(PoseWithCovarianceStamped, "/toponav/pose", self.poses.append, RELIABLE)
        self.node.create_subscription(TransformStamped, "/toponav/map_to_odom", self.map_odom.append, RELIABLE)

    def _on_status(self, msg):
        self.status = json.loads(msg.data)

    def wait(self, cond, timeout=60.0, what=""):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)
            if self.status is not None and cond(self.status):
                return self.status
        raise AssertionError(f"timed out waiting for {what}; last status {self.status}")

    def close(self):
        self.ex.remove_node(self.node)
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


def test_goals_and_bad_input_never_crash_the_node(tmp_path, monkeypatch):
    from std_msgs.msg import String

    from toponav.core.types import LaserScan
    from toponav.ros import messages as M

    stats = tmp_path / "stats.json"
    node = subprocess.Popen(
        [sys.executable, "-m", "toponav", "ros", "node", "--method", "metric", "--prior-kind", "grid",
         "--map", str(LOOP / "world.yaml"), "--places", str(LOOP / "places.yaml"), "--start-place", "lobby",
         "--reliable-scans", "--stats", str(stats), "--ros-args", "-p", "params.particles:=500"],
        env=ros_env(204), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    probe = _Probe(204, monkeypatch)
    try:
        probe.wait(lambda s: s["state"] == "idle", 90, "the node's first status")
        end = time.monotonic() + 30
        while probe.goal.get_subscription_count() == 0 or probe.scan.get_subscription_count() == 0:
            assert time.monotonic() < end, "the node does not subscribe /toponav/goal and /scan"
            probe.ex.spin_once(timeout_sec=0.05)

        probe.goal.publish(String(data="nowhere"))
        s = probe.wait(lambda s: "nowhere" in s["note"], 20, "the unknown-place status")
        assert "unknown place 'nowhere'; known:" in s["note"] and "lobby" in s["note"] and "office-101" in s["note"]
        assert s["state"] == "idle"

        good = LaserScan(np.full(360, 4.0), np.linspace(-2.356, 2.356, 360), 0.05, 10.0)
        short = LaserScan(np.full(10, 4.0), np.linspace(-2.356, 2.356, 10), 0.05, 10.0)
        # No --robot: the first scan describes the lidar (360 beams over 270 deg) ...
        probe.scan.publish(M.scan_msg(0.2, good))
        # ... and a later one of another beam count is refused.
        probe.scan.publish(M.scan_msg(0.5, short))
        bad_odom = M.odom_msg(0.5, np.array([np.nan, 0.0, 0.0]))
        probe.odom.publish(bad_odom)
        pose = M.PoseStamped()
        pose.header.frame_id = "odom"
        pose.pose = M.pose_msg(np.array([29.95, 3.0, 0.0]))
        probe.goal_pose.publish(pose)
        probe.goal.publish(String(data="  "))
        s = probe.wait(lambda s: s["input_errors"] >= 5, 20, "the bad input counted")
        errs = s["input_errors_by_topic"]
        assert errs["scan"] == {"10 beams, expected 360": 1}
        assert errs["odom"] == {"position is not finite": 1}
        assert errs["goal_pose"] == {"frame 'odom', expected 'map'": 1}
        assert errs["goal"] == {"empty place name": 1, "unknown place": 1}
        assert node.poll() is None

        # Still running: a goal by pose, then by name, and well-formed input give commands.
        pose.header.frame_id = "map"
        probe.goal_pose.publish(pose)
        probe.wait(lambda s: s["goal_seq"] == 1 and s["goal"] == "(29.95, 3.00)", 20, "the pose goal")
        probe.goal.publish(String(data="office-101"))
        probe.wait(lambda s: s["goal_seq"] == 2 and s["goal"] == "office-101", 20, "the named goal")
        # The scan of 0.2 s waited for odometry: it goes with the first pose that comes.
        probe.odom.publish(M.odom_msg(1.0, np.zeros(3)))
        probe.wait(lambda s: s["steps"] == 1 and s["t"] == pytest.approx(0.2), 60, "the waiting scan's step")
        for k in range(3):
            t = 1.0 + 0.1 * k
            if k:
                probe.odom.publish(M.odom_msg(t, np.zeros(3)))
            probe.scan.publish(M.scan_msg(t, good))
        s = probe.wait(lambda s: s["t"] is not None and s["t"] >= 1.2 - 1e-9, 60, "the control cycles")
        # One step per scan (a scan that overtakes its odometry goes with the latest pose).
        assert s["steps"] == 4 and s["state"] in ("driving", "lost")
        end = time.monotonic() + 10
        while len(probe.cmds) < 3 and time.monotonic() < end:
            probe.ex.spin_once(timeout_sec=0.05)
        assert len(probe.cmds) >= 3
        # The estimate near the start (lobby), and the map -> odom transform of the same stamp.
        assert probe.poses and probe.map_odom
        p = probe.poses[-1].pose.pose.position
        assert abs(p.x - 23.5) < 1.0 and abs(p.y - 3.0) < 1.0
        assert probe.map_odom[-1].header.frame_id == "map" and probe.map_odom[-1].child_frame_id == "odom"
        assert node.poll() is None

        # `toponav ros goal`: refused with the known places (exit 1), or taken (exit 0).
        env = ros_env(204)
        run = [sys.executable, "-m", "toponav", "ros", "goal"]
        bad = subprocess.run([*run, "kitchn"], env=env, capture_output=True, text=True, timeout=60)
        assert bad.returncode == 1, bad.stdout + bad.stderr
        assert "unknown place 'kitchn'; known:" in json.loads(bad.stdout)["note"]
        ok = subprocess.run([*run, "--pose", "29.95,3.0"], env=env, capture_output=True, text=True, timeout=60)
        assert ok.returncode == 0, ok.stdout + ok.stderr
        assert json.loads(ok.stdout)["goal"] == "(29.95, 3.00)"
        assert node.poll() is None
    finally:
        probe.close()
        node.send_signal(signal.SIGINT)
        out, _ = node.communicate(timeout=30)
    assert node.returncode == 0, out
    doc = json.loads(stats.read_text())
    assert doc["params"] == {"particles": 500} and doc["steps"] == 4
    assert doc["lidar"] == {"beams": 360, "fov_deg": pytest.approx(np.rad2deg(2 * 2.356), abs=0.01)}
    assert doc["input_errors"]["scan"] == {"10 beams, expected 360": 1}


def test_a_free_running_robot_stops_on_a_signal_without_a_traceback(tmp_path):
    path = write_scenarios(tmp_path / "sc", ["metric"])["metric"]
    sim = subprocess.Popen(
        [sys.executable, "-m", "toponav", "ros", "sim", str(path), "--real-time-factor", "5"],
        env=ros_env(205), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    first = sim.stdout.readline()
    assert "robot up (real-time factor 5)" in first, first
    time.sleep(1.0)
    sim.send_signal(signal.SIGTERM)
    out, _ = sim.communicate(timeout=30)
    assert sim.returncode == 0, first + out
    assert "Traceback" not in out and "stopped at t = " in out, out
    # No node answered: the robot stood still (its commands timed out to a stop).
    assert "after 0.0 m, 0 collisions" in out, out


def test_camera_images_reach_the_node_with_their_scans(tmp_path):
    """A robot with a camera: the node holds each scan for the image of its time (require_image)."""
    import yaml

    path = write_scenarios(tmp_path / "sc", ["metric"], tasks=["office-101"])["metric"]
    doc = yaml.safe_load(path.read_text())
    doc["robot"]["camera"] = {"width": 64, "height": 16}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    run = ros_trial(path, 0, domain_id=206, timeout_s=400, workdir=tmp_path / "run")
    assert run["records"][0]["success"], run["records"]
    node = run["node"]
    assert node["steps"] > 50
    _clean_input(run)
    assert node["received"]["with_image"] == node["steps"] <= node["received"]["scan"], node["received"]
