"""ROS bags into RobotLog: bags written here with rosbags' writers from a simulated drive."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from toponav.cli.log_cmd import log_app
from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.se2 import compose, inverse, wrap_angle
from toponav.io.logs import read_log
from toponav.io.ros_map import save_ros_map
from toponav.io.rosbag import interpolate_poses, is_bag, read_bag
from toponav.localization.log_localize import LogLocalizeConfig, localize_log
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.raycast import Raycaster

rosbags = pytest.importorskip("rosbags")
from rosbags.typesys import Stores, get_typestore  # noqa: E402

runner = CliRunner()
LASER = np.array([0.2, 0.05, 0.0])  # T_base_laser
N_BEAMS = 181
ANGLE_MIN, ANGLE_INC = -math.pi / 2, math.pi / 180
RANGE_MAX = 8.0


def _world() -> OccupancyGrid:
    """A 10 m x 6 m room at 0.05 m with a wall stub and a pillar (so that it has no symmetry)."""
    occ = np.zeros((120, 200), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:70, 120] = True
    occ[80:90, 40:50] = True
    data = np.where(occ, 100, 0).astype(np.int16)
    return OccupancyGrid(data, GridGeometry(0.05, (0.0, 0.0, 0.0), occ.shape))


def _drive(n=120):
    """Truth poses along a loop, odometry in its own frame with a drift, times at 10 Hz."""
    s = np.linspace(0.0, 1.0, n)
    x = 2.0 + 3.5 * s
    y = 3.0 + 1.2 * np.sin(2 * math.pi * s)
    th = np.arctan2(np.gradient(y), np.gradient(x))
    truth = np.column_stack([x, y, th])
    rng = np.random.default_rng(0)
    odom = [np.array([5.0, -2.0, 1.0])]
    for a, b in zip(truth[:-1], truth[1:]):
        inc = compose(inverse(a), b)
        odom.append(compose(odom[-1], inc * (1.0 + 0.03 * rng.standard_normal(3))))
    t = 100.0 + 0.1 * np.arange(n)
    return t, truth, np.array(odom)


def _scans(grid, truth, flip=False):
    rc = Raycaster(grid)
    angles = ANGLE_MIN + ANGLE_INC * np.arange(N_BEAMS)
    cast = -angles if flip else angles  # an upside-down laser sweeps clockwise
    r = rc.cast_poses(truth, cast, RANGE_MAX, LASER)
    return np.where(r >= RANGE_MAX, np.inf, r).astype(np.float32)  # REP 117: no return is +inf


def _write(path, ros1=False, flip=False, two_scans=False, odom=True, ref=True, tf=True, ref_from=0,
           ref_as_odometry=False, odom_delay=0.0, scan_frame="laser", range_max=RANGE_MAX):
    grid = _world()
    t, truth, od = _drive()
    # Scans come 0.05 s after each odometry message, from where the robot is then.
    mid = interpolate_poses(t + 0.05, t, truth)
    mid[-1] = truth[-1]
    ranges = _scans(grid, mid, flip)
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:  # tf2_msgs is not among rosbags' bundled ROS 1 types; bags carry their definitions
        from rosbags.typesys import get_types_from_msg

        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]

    def header(stamp, frame):
        sec = int(math.floor(stamp))
        kw = {"seq": 0} if ros1 else {}
        return Header(stamp=Time(sec=sec, nanosec=int(round((stamp - sec) * 1e9))), frame_id=frame, **kw)

    def pose(p, roll=0.0):
        cy, sy = math.cos(p[2] / 2), math.sin(p[2] / 2)
        cr, sr = math.cos(roll / 2), math.sin(roll / 2)
        q = Quat(x=sr * cy, y=-sr * sy, z=cr * sy, w=cr * cy)
        return T["geometry_msgs/msg/Pose"](position=Point(x=float(p[0]), y=float(p[1]), z=0.0), orientation=q)

    def odom_msg(stamp, p, frame):
        return T["nav_msgs/msg/Odometry"](
            header=header(stamp, frame), child_frame_id="base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(p), covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=Vec(x=0.0, y=0.0, z=0.0), angular=Vec(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)),
        )  # fmt: skip

    def scan_msg(stamp, r, frame=scan_frame):
        return T["sensor_msgs/msg/LaserScan"](
            header=header(stamp, frame), angle_min=ANGLE_MIN, angle_max=ANGLE_MIN + ANGLE_INC * (N_BEAMS - 1),
            angle_increment=ANGLE_INC, time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=range_max,
            ranges=r, intensities=np.zeros(0, dtype=np.float32),
        )  # fmt: skip

    msgs = []  # (topic, msgtype, stamp, message)
    if tf:
        tr = T["geometry_msgs/msg/TransformStamped"](
            header=header(t[0], "base_link"), child_frame_id="laser_mount",
            transform=T["geometry_msgs/msg/Transform"](translation=Vec(x=float(LASER[0]), y=0.0, z=0.3),
                                                       rotation=pose([0, 0, 0]).orientation),
        )  # fmt: skip
        p2 = pose([0.0, 0.0, float(LASER[2])], roll=math.pi if flip else 0.0)
        tr2 = T["geometry_msgs/msg/TransformStamped"](
            header=header(t[0], "laser_mount"), child_frame_id="laser",
            transform=T["geometry_msgs/msg/Transform"](translation=Vec(x=0.0, y=float(LASER[1]), z=0.0),
                                                       rotation=p2.orientation),
        )  # fmt: skip
        msgs.append(("/tf_static", "tf2_msgs/msg/TFMessage", t[0], T["tf2_msgs/msg/TFMessage"](transforms=[tr, tr2])))
    for i in range(len(t)):
        main = "/base_scan" if two_scans else "/scan"
        msgs.append((main, "sensor_msgs/msg/LaserScan", t[i] + 0.05, scan_msg(t[i] + 0.05, ranges[i])))
        if two_scans:
            msgs.append(("/scan_rear", "sensor_msgs/msg/LaserScan", t[i] + 0.05, scan_msg(t[i] + 0.05, ranges[i])))
        if odom:
            ts_o = t[i] + odom_delay
            msgs.append(("/odom", "nav_msgs/msg/Odometry", ts_o, odom_msg(ts_o, od[i], "odom")))
        if ref and i >= ref_from and ref_as_odometry:
            msgs.append(("/ground_truth", "nav_msgs/msg/Odometry", t[i], odom_msg(t[i], truth[i], "map")))
        elif ref and i >= ref_from:
            ps = T["geometry_msgs/msg/PoseStamped"](header=header(t[i], "map"), pose=pose(truth[i]))
            msgs.append(("/ground_truth", "geometry_msgs/msg/PoseStamped", t[i], ps))
    msgs.sort(key=lambda m: m[2])
    if ros1:
        from rosbags.rosbag1 import Writer

        writer, ser = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import Writer

        writer, ser = Writer(path, version=9), ts.serialize_cdr
    with writer:
        conns = {}
        for topic, mt, stamp, msg in msgs:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, mt, typestore=ts)
            writer.write(conns[topic], int(stamp * 1e9), ser(msg, mt))
    return grid, mid


@pytest.mark.parametrize("ros1", [False, True])
def test_bag_reads_scans_odometry_tf_and_reference(tmp_path, ros1):
    path = tmp_path / ("drive.bag" if ros1 else "drive")
    grid, truth = _write(path, ros1=ros1)
    assert is_bag(path) and not is_bag(tmp_path / "x.log")
    log = read_log(path, reference_topic="/ground_truth")
    # The last scan comes after the last odometry message: left out and counted.
    assert len(log) == 119 and log.raw_odometry and log.report.ignored["/scan"] == 1
    assert log.report.format == "rosbag" and log.report.n_malformed == 0
    assert np.allclose(log.scans[0].T_base_laser, LASER, atol=1e-9)
    s = log.scans[0]
    assert s.ranges.size == N_BEAMS and np.isclose(s.angles[0], ANGLE_MIN)
    assert np.isclose(s.angles[1] - s.angles[0], ANGLE_INC)
    assert s.range_max == RANGE_MAX and not np.any(np.isinf(s.ranges))
    assert np.allclose(log.reference, truth[:119], atol=1e-6)
    assert log.params["base_frame"] == "base_link" and log.params["laser_frame"] == "laser"
    # Odometry, seen from the first scan, moves like the truth does (to the added 3 % noise).
    d_odom = compose(inverse(log.odom[0]), log.odom[-1])
    d_true = compose(inverse(truth[0]), truth[118])
    assert np.hypot(*(d_odom[:2] - d_true[:2])) < 0.3
    # The scans fit the world at the reference poses: end points on walls.
    from toponav.localization.log_localize import ScanFit

    fit = ScanFit(grid, 2.0)
    assert min(fit(log.reference[i], log.scans[i]) for i in range(0, 119, 10)) > 0.95


def test_upside_down_laser_is_mirrored(tmp_path):
    grid, truth = _write(tmp_path / "flip", flip=True)
    log = read_bag(tmp_path / "flip", reference_topic="/ground_truth")
    assert any("upside down" in n for n in log.report.notes)
    from toponav.localization.log_localize import ScanFit

    assert ScanFit(grid, 2.0)(log.reference[50], log.scans[50]) > 0.95


def test_tracking_on_a_bag_uses_its_own_odometry(tmp_path):
    grid, truth = _write(tmp_path / "drive")
    log = read_bag(tmp_path / "drive", reference_topic="/ground_truth")
    res = localize_log(log, grid, LogLocalizeConfig(particles=500), seed=0)
    s = res.summary
    assert s["odometry"] == "log" and s["reference_scans"] == 119
    assert s["median_error_m"] < 0.05 and not s["diverged"]
    # Odometry alone drifts away from the truth; the filter does not.
    assert np.allclose(res.odometry, log.odom)


def test_cli_maps_and_localizes_a_bag(tmp_path):
    grid, _ = _write(tmp_path / "drive")
    save_ros_map(grid, tmp_path / "world.yaml")
    out = runner.invoke(log_app, ["map", str(tmp_path / "drive"), "-o", str(tmp_path / "m.yaml"),
                                  "--reference-topic", "/ground_truth"])  # fmt: skip
    assert out.exit_code == 0, out.output
    flat = " ".join(out.output.split())
    assert "(reference poses" in flat and "T_base_laser [0.2, 0.05, 0.0]" in flat and (tmp_path / "m.pgm").exists()
    res = runner.invoke(log_app, ["localize", str(tmp_path / "drive"), "--map", str(tmp_path / "world.yaml"),
                                  "--reference-topic", "/ground_truth", "--json", str(tmp_path / "r.json"),
                                  "--plot", str(tmp_path / "r.png")])  # fmt: skip
    assert res.exit_code == 0, res.output
    import json

    summary = json.loads((tmp_path / "r.json").read_text())["summary"]
    assert summary["median_error_m"] < 0.05
    text = runner.invoke(log_app, ["localize", str(tmp_path / "drive"), "--map", str(tmp_path / "world.yaml"),
                                   "--json", str(tmp_path / "x.json"), "--scan-topic", "/nope"])  # fmt: skip
    assert isinstance(text.exception, ConfigError) and "--scan-topic" in str(text.exception)


def test_bag_errors(tmp_path):
    _write(tmp_path / "two", two_scans=True)
    with pytest.raises(ConfigError, match="--scan-topic.*several.*/scan_rear"):
        read_bag(tmp_path / "two")
    assert len(read_bag(tmp_path / "two", scan_topic="/scan_rear")) == 119
    _write(tmp_path / "noodom", odom=False)
    with pytest.raises(ConfigError, match="--odom-topic"):
        read_bag(tmp_path / "noodom")
    with pytest.raises(ConfigError, match="--reference-topic.*is a sensor_msgs"):
        read_bag(tmp_path / "two", scan_topic="/base_scan", reference_topic="/scan_rear")
    _write(tmp_path / "notf.bag", ros1=True, tf=False)
    log = read_bag(tmp_path / "notf.bag")
    assert np.all(log.scans[0].T_base_laser == 0.0) and any("T_base_laser = 0" in n for n in log.report.notes)
    assert np.allclose(read_bag(tmp_path / "notf.bag", T_base_laser=LASER).scans[0].T_base_laser, LASER)
    bad = tmp_path / "junk.bag"
    bad.write_bytes(b"not a bag at all\n" * 10)
    with pytest.raises(MapFormatError, match="junk.bag: not a readable ROS bag"):
        read_bag(bad)
    with pytest.raises(MapFormatError, match="no such bag"):
        read_bag(tmp_path / "missing.bag")
    with pytest.raises(ConfigError, match="poses"):
        read_bag(tmp_path / "notf.bag", poses="corrected")
    # A text log refuses the bag options.
    log_txt = tmp_path / "a.log"
    log_txt.write_text("FLASER 3 1.0 1.0 1.0 0 0 0 0 0 0 1.0 host 1.0\n")
    res = runner.invoke(log_app, ["map", str(log_txt), "-o", str(tmp_path / "m.yaml"), "--odom-topic", "/odom"])
    assert isinstance(res.exception, ConfigError) and "--odom-topic: only for ROS bags" in str(res.exception)


def test_interpolate_poses_takes_the_short_way_round_and_leaves_gaps():
    t = np.array([0.0, 1.0, 5.0])
    P = np.array([[0.0, 0.0, 3.0], [1.0, 2.0, -3.0], [2.0, 2.0, -3.0]])
    q = interpolate_poses([0.5, 3.0, -1.0, 1.0], t, P)
    assert np.allclose(q[0, :2], [0.5, 1.0]) and abs(wrap_angle(q[0, 2] - math.pi)) < 1e-9
    assert np.all(np.isnan(q[1])) and np.all(np.isnan(q[2]))  # a 4 s gap; before the stream
    assert np.allclose(q[3], P[1])


def test_a_reference_topic_that_starts_late(tmp_path):
    grid, truth = _write(tmp_path / "late", ref_from=60)
    log = read_bag(tmp_path / "late", reference_topic="/ground_truth")
    covered = np.all(np.isfinite(log.reference), axis=1)
    assert covered.sum() == 59 and not covered[:60].any()  # scans at t + 0.05 from the 60th message on
    from toponav.maps.log_mapping import map_from_log

    m = map_from_log(log)
    assert m.meta["poses"] == "reference" and m.meta["scans_mapped"] == 59
    res = localize_log(log, grid, LogLocalizeConfig(particles=500), seed=1)
    # Tracking starts at the first scan with a reference pose and runs on the bag's odometry.
    assert res.summary["scans"] == 59 and res.summary["median_error_m"] < 0.05


def test_cli_info(tmp_path):
    _write(tmp_path / "two", two_scans=True)
    out = runner.invoke(log_app, ["info", str(tmp_path / "two"), "--json", str(tmp_path / "i.json")])
    assert out.exit_code == 0, out.output
    flat = " ".join(out.output.split())
    assert "/scan_rear" in flat and "to read it: --scan-topic" in flat
    import json

    doc = json.loads((tmp_path / "i.json").read_text())
    assert {t["topic"] for t in doc["topics"]} == {"/base_scan", "/scan_rear", "/odom", "/ground_truth", "/tf_static"}
    one = runner.invoke(log_app, ["info", str(tmp_path / "two"), "--scan-topic", "/base_scan"])
    flat = " ".join(one.output.split())
    assert one.exit_code == 0 and "119 scans" in flat and "--reference-topic /ground_truth" in flat


def test_a_ground_truth_odometry_topic_is_not_the_robots_odometry(tmp_path):
    grid, truth = _write(tmp_path / "gt", ref_as_odometry=True)
    log = read_bag(tmp_path / "gt", reference_topic="/ground_truth")
    assert log.params["odom_topic"] == "/odom" and np.allclose(log.reference, truth[:119], atol=1e-6)
    assert read_bag(tmp_path / "gt").params["odom_topic"] == "/odom"  # /odom first among several
    with pytest.raises(ConfigError, match="both are /ground_truth"):
        read_bag(tmp_path / "gt", odom_topic="/ground_truth", reference_topic="/ground_truth")


def test_frame_slashes_infinite_range_max_and_a_given_offset_on_a_flipped_laser(tmp_path):
    grid, truth = _write(tmp_path / "odd", flip=True, scan_frame="/laser", range_max=math.inf)
    log = read_bag(tmp_path / "odd", reference_topic="/ground_truth", T_base_laser=LASER)
    s = log.scans[10]
    assert math.isfinite(s.range_max) and np.isfinite(s.ranges[s.valid()]).all()
    assert any("upside down by tf" in n for n in log.report.notes)
    from toponav.localization.log_localize import ScanFit

    assert ScanFit(grid, 2.0)(log.reference[50], log.scans[50]) > 0.95


def test_info_reports_a_bag_it_cannot_read(tmp_path):
    _write(tmp_path / "late", odom_delay=50.0)
    out = runner.invoke(log_app, ["info", str(tmp_path / "late"), "--json", str(tmp_path / "i.json")])
    assert out.exit_code == 0, out.output
    assert "falls within the odometry" in " ".join(out.output.split())
    import json

    assert "odometry" in json.loads((tmp_path / "i.json").read_text())["error"]
    res = runner.invoke(log_app, ["map", str(tmp_path / "late"), "-o", str(tmp_path / "m.yaml"), "--max-scans", "0"])
    assert isinstance(res.exception, ConfigError) and "--max-scans" in str(res.exception)


def test_a_damaged_bag_is_named_corrupt_and_most_lost_is_an_error(tmp_path):
    from toponav.core.errors import MapFormatError

    good = tmp_path / "good.bag"
    _write(good, ros1=True)
    data = good.read_bytes()
    bad = tmp_path / "bad.bag"
    found = None
    for at in range(len(data) // 5, len(data) // 2, max(1, len(data) // 400)):  # a header the reader trips on
        b = bytearray(data)
        b[at : at + 8] = b"\xff" * 8
        bad.write_bytes(bytes(b))
        try:
            log = read_log(bad, allow_partial=True)
        except MapFormatError:
            continue
        if log.report.corrupt:
            found = log
            break
    assert found is not None and "bag data corrupt after" in found.report.summary()
    assert 0 < len(found) < 119
    if found.report.lost_share() > 0.5:
        with pytest.raises(MapFormatError, match="--allow-partial"):
            read_log(bad)
