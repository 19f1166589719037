"""Observations from separate streams by stamp, counters, latency, status states, node setup (no ROS needed)."""

from __future__ import annotations

import numpy as np
import pytest

import toponav.cli.main as cli_main
from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan, NavState
from toponav.ros.assembler import (
    InputCounters,
    LatencyStats,
    ObservationAssembler,
    seconds_to_stamp,
    stamp_to_seconds,
    status_state,
)
from toponav.ros.setup import nest_dotted, read_places, setup_from_files, setup_from_scenario
from toponav.sim.worlds import world_path

LOOP = world_path("office-loop")


def _scan(n: int = 5) -> LaserScan:
    return LaserScan(np.full(n, 2.0), np.linspace(-1, 1, n), 0.05, 10.0)


def test_scan_waits_for_odometry_that_covers_its_stamp_and_interpolates():
    asm = ObservationAssembler(InputCounters())
    assert asm.on_odom(0.0, np.array([0.0, 0.0, 0.0])) == []
    assert asm.on_scan(0.05, _scan()) == []  # odometry ends at 0.0: wait
    assert asm.pending
    (obs,) = asm.on_odom(0.1, np.array([1.0, 0.0, 0.2]))
    assert obs.t == 0.05
    np.testing.assert_allclose(obs.odom, [0.5, 0.0, 0.1])
    # A stamp that odometry holds exactly gives that sample, bit for bit.
    p = np.array([1.0 / 3.0, 2.0 / 7.0, 0.123456789])
    asm.on_odom(0.2, p)
    (obs,) = asm.on_scan(0.2, _scan())
    assert np.array_equal(obs.odom, p)


def test_out_of_order_and_late_input_is_counted_never_raised():
    c = InputCounters()
    asm = ObservationAssembler(c)
    asm.on_odom(1.0, np.zeros(3))
    asm.on_odom(0.5, np.ones(3))  # backwards
    assert asm.on_scan(1.0, _scan())
    assert asm.on_scan(1.0, _scan()) == []  # duplicate stamp
    assert asm.on_scan(2.0, _scan()) == []  # waits for odometry ...
    (late,) = asm.on_scan(3.0, _scan())  # ... and is forced out by the next scan
    assert late.t == 2.0 and np.array_equal(late.odom, np.zeros(3))
    counts = c.as_dict()
    assert counts["odom"] == {"late: scan used the latest pose": 1, "stamp not after the previous one": 1}
    assert counts["scan"] == {"stamp not after the previous scan": 1}
    assert c.total() == 3 and c.total("scan") == 1


def test_images_are_attached_by_stamp_and_can_be_required():
    asm = ObservationAssembler(InputCounters(), require_image=True)
    asm.on_odom(0.0, np.zeros(3))
    asm.on_odom(1.0, np.zeros(3))
    img0, img1 = np.zeros((2, 2, 3), np.uint8), np.ones((2, 2, 3), np.uint8)
    asm.on_image(0.4, img0)
    assert asm.on_scan(0.5, _scan()) == []  # no image at or after 0.5 yet
    (obs,) = asm.on_image(0.6, img1)
    assert obs.image is img0  # the newest at or before the scan


def test_stamps_round_trip_and_latency_percentiles():
    for t in (0.0, 0.1, 0.30000000000000004, 1234.5678901):
        assert abs(stamp_to_seconds(*seconds_to_stamp(t)) - t) < 1e-9
    lat = LatencyStats()
    assert lat.summary()["n"] == 0
    for ms in range(1, 101):
        lat.add(ms / 1000)
    s = lat.summary()
    assert s["n"] == 100 and s["median_ms"] == pytest.approx(50.5) and s["max_ms"] == pytest.approx(100.0)
    assert 99.0 <= s["p99_ms"] <= 100.0


def test_status_states():
    assert status_state(False, False, None, None) == "idle"
    assert status_state(True, True, NavState.RUNNING, "tracking") == "driving"
    assert status_state(True, True, NavState.LOST, "lost") == "lost"
    assert status_state(True, False, NavState.SUCCEEDED, None) == "reached"
    assert status_state(True, False, NavState.FAILED, None) == "failed"
    assert status_state(True, False, NavState.RUNNING, "lost") == "lost"
    assert status_state(True, False, NavState.RUNNING, "tracking") == "tracking"


def test_setup_from_files_and_from_a_scenario(tmp_path):
    places = read_places(LOOP / "places.yaml")
    assert places["lobby"].tolist() == [23.5, 3.0]
    params = tmp_path / "p.yaml"
    params.write_text("particles: 500\n")
    s = setup_from_files(
        method="metric", prior_kind="grid", map_path=LOOP / "world.yaml", places_path=LOOP / "places.yaml",
        params_path=params, start_place="lobby",
    )  # fmt: skip
    assert s.params == {"particles": 500} and s.start.pose.tolist() == [23.5, 3.0, 0.0]
    assert s.with_params({"max_beams": 30}).params == {"particles": 500, "max_beams": 30}
    with pytest.raises(ConfigError, match="unknown key"):
        s.with_params({"nope": 1})
    sc = setup_from_scenario(LOOP / "scenario.yaml", seed=3)
    assert sc.method == "metric" and sc.seed == 3 and sc.start.pose is not None
    assert nest_dotted({"a.b": 1, "c": 2}) == {"a": {"b": 1}, "c": 2}


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ros", "node"], "give --scenario, or --method, --prior-kind, --map"),
        (["ros", "node", "--method", "nope", "--prior-kind", "grid", "--map", "m.yaml"], "unknown method 'nope'"),
        (["ros", "node", "--method", "topometric", "--prior-kind", "grid", "--map", "m.yaml"], "works on priors"),
        (
            [
                "ros",
                "node",
                "--method",
                "metric",
                "--prior-kind",
                "grid",
                "--map",
                str(LOOP / "world.yaml"),
                "--start",
                "1,2",
            ],
            "--start: expected X,Y,THETA",
        ),  # fmt: skip
        (
            [
                "ros",
                "node",
                "--method",
                "metric",
                "--prior-kind",
                "grid",
                "--map",
                str(LOOP / "world.yaml"),
                "--places",
                str(LOOP / "places.yaml"),
                "--start-place",
                "nowhere",
            ],
            "unknown place 'nowhere'; known:",
        ),
        (["ros", "node", "--scenario", str(LOOP / "scenario.yaml"), "--method", "metric"], "leave out --method"),
        (["ros", "node", "--scenario", "missing.yaml"], "scenario file not found"),
        (["ros", "node", "--scenario", str(LOOP / "scenario.yaml"), "--bogus"], "unknown option or argument"),
        (["ros", "sim", str(LOOP / "scenario.yaml"), "--goals", "where"], "--goals: expected name or pose"),
        (["ros", "sim", str(LOOP / "scenario.yaml"), "--real-time-factor", "0"], "--real-time-factor: expected > 0"),
        (["ros", "sim", str(LOOP / "scenario.yaml"), "--json", "r.json"], "--json: only with --tasks"),
        (["ros", "record", str(LOOP)], "already exists"),
    ],
)
def test_bad_input_is_one_error_line_before_ros_starts(capsys, argv, needle):
    rc = cli_main.main(argv)
    cap = capsys.readouterr()
    assert rc == 2, cap
    assert "Traceback" not in cap.err + cap.out
    err = cap.err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and needle in err, err
