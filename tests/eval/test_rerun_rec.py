"""``--rerun`` recordings, read back with Rerun's own reader."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rerun")

from toponav.cli.main import main  # noqa: E402
from toponav.eval.rerun_rec import metric_to_pixels, read_entities  # noqa: E402
from toponav.eval.runner import run_trial  # noqa: E402
from toponav.eval.scenario import load_scenario  # noqa: E402

SHORT = """
name: box
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  a: {prior: [1.5, 1.5], world: [1.5, 1.5]}
  b: {prior: [4.0, 2.0], world: [4.0, 2.0]}
start: {place: a, theta: 0.0}
tasks: [b]
method: metric
params: {particles: 300}
robot: {radius: 0.2, max_speed: 0.6, lidar: {beams: 90, fov_deg: 270, max_range: 10.0}}
trials: 2
limits: {time_per_task_s: 30}
success_radius: 0.5
"""


def test_metric_to_pixels_maps_corners(scenario_dir):
    folder, write = scenario_dir
    sc = load_scenario(write(SHORT))
    mat, trans = metric_to_pixels(sc.world)
    rows, cols = sc.world.shape
    ox, oy, _ = sc.world.geometry.origin
    res = sc.world.resolution
    # the origin (lower-left corner) is the image's bottom-left; the far corner its top-right
    np.testing.assert_allclose(mat @ [ox, oy, 0] + trans, [0, rows, 0], atol=1e-9)
    np.testing.assert_allclose(mat @ [ox + cols * res, oy + rows * res, 0] + trans, [cols, 0, 0], atol=1e-9)


def test_run_rerun_file_read_back(scenario_dir, tmp_path, capsys):
    folder, write = scenario_dir
    path = write(SHORT)
    out = tmp_path / "run.rrd"
    js = tmp_path / "r.json"
    rc = main(["run", str(path), "--rerun", str(out), "--json", str(js)])
    assert rc in (0, 1), capsys.readouterr().err
    assert out.stat().st_size > 10_000
    ents = read_entities(out)
    doc = json.loads(js.read_text())
    sc = load_scenario(path)
    for seed in (0, 1):
        r = f"/seed{seed}"
        # one row per step: the same number of steps the trial took
        steps = len(run_trial(sc, seed).truth)
        assert ents[f"{r}/world/m/truth"]["rows"] == steps
        assert ents[f"{r}/map/m/estimate"]["rows"] == steps
        assert ents[f"{r}/world/m/scan"]["rows"] == steps
        assert ents[f"{r}/map/m/particles"]["rows"] == steps
        assert ents[f"{r}/error_m"]["rows"] == steps
        assert ents[f"{r}/world/map"]["static"] and "Image:buffer" in ents[f"{r}/world/map"]["components"]
        assert ents[f"{r}/map/m/places"]["static"]
        assert ents[f"{r}/map/m/path"]["rows"] >= 1
        assert "LineStrips2D:strips" in ents[f"{r}/map/m/path"]["components"]
        assert ents[f"{r}/task"]["rows"] == 2  # start and end of the one task
    # the recorder draws no random number: the records are those of a run without it
    plain = [rec for s in (0, 1) for rec in run_trial(sc, s).records]
    assert [r["time_s"] for r in doc["records"]] == [r["time_s"] for r in plain]


def test_run_rerun_refuses_a_folder(scenario_dir, tmp_path, capsys):
    folder, write = scenario_dir
    rc = main(["run", str(write(SHORT)), "--rerun", str(tmp_path)])
    assert rc == 2
    assert "--rerun" in capsys.readouterr().err


def test_log_localize_rerun(tmp_path, capsys):
    from tests.cli.test_log_cmd import _world  # the synthetic log's room

    from toponav.io.carmen import flaser_angles
    from toponav.io.ros_map import save_ros_map
    from toponav.maps.raycast import Raycaster

    g = _world()
    save_ros_map(g, tmp_path / "room.yaml")
    caster = Raycaster(g)
    angles = flaser_angles(181)
    lines = ["# synthetic", "PARAM robot_frontlaser_offset 0.0 nohost 0"]
    for i, x in enumerate(np.linspace(1.0, 6.5, 20)):
        p = (x, 1.2, 0.0)
        vals = " ".join(f"{v:.3f}" for v in caster.cast_poses(np.array(p), angles, 81.91))
        pose = " ".join(f"{v:.6f}" for v in p)
        lines.append(f"FLASER 181 {vals} {pose} {pose} {i * 0.5:.6f} nohost {i * 0.5:.6f}")
    log = tmp_path / "room-corrected.log"
    log.write_text("\n".join(lines) + "\n")
    out = tmp_path / "loc.rrd"
    rc = main(["log", "localize", str(log), "--map", str(tmp_path / "room.yaml"), "--json", str(tmp_path / "l.json"),
               "--particles", "200", "--rerun", str(out)])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    ents = read_entities(out)
    for name in ("/map/m/estimate", "/map/m/scan", "/map/m/particles", "/map/m/truth", "/error_m"):
        assert ents[name]["rows"] == 20, name
    assert ents["/map/map"]["static"]


def test_recording_appears_whole_or_not_at_all(tmp_path):
    from toponav.eval.rerun_rec import RerunLog

    out = tmp_path / "a.rrd"
    out.write_bytes(b"old")
    rec = RerunLog(out)
    rec.set_time(0.0, 0)
    rec.log("x", rec.rr.Scalars(1.0))
    assert out.read_bytes() == b"old"  # still the old file while recording
    rec.abort()
    assert out.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd"]
    rec = RerunLog(out)
    for k in range(3):
        rec.set_time(0.1 * k, k)
        rec.log("x", rec.rr.Scalars(float(k)))
    rec.close()
    assert read_entities(out)["/x"]["rows"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.rrd"]


def test_graph_of_the_method_is_recorded(scenario_dir, tmp_path):
    from types import SimpleNamespace

    from toponav.eval.rerun_rec import RerunLog, TrialRecorder
    from toponav.topology.graph import TopoMap

    folder, write = scenario_dir
    sc = load_scenario(write(SHORT))
    tm = TopoMap()
    tm.add_node("n0", pose=(1.0, 1.0, 0.0), kind="junction")
    tm.add_node("n1", pose=(4.0, 1.0, 0.0), kind="room")
    tm.add_node("n2", pose=(4.0, 3.0, 0.0), kind="room")
    tm.add_edge("n0", "n1")
    tm.add_edge("n1", "n2")
    out = tmp_path / "g.rrd"
    log = RerunLog(out)
    TrialRecorder(log, 7).on_start(sc, 7, None, SimpleNamespace(topomap=tm))
    log.close()
    ents = read_entities(out)
    nodes = ents["/seed7/map/m/graph/nodes"]
    assert nodes["static"] and "Points2D:labels" in nodes["components"]
    assert "LineStrips2D:strips" in ents["/seed7/map/m/graph/edges"]["components"]
    assert ents["/seed7/map/m/places"]["static"] and ents["/seed7/world/map"]["static"]
