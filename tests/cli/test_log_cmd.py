"""``toponav log map`` and ``toponav log localize`` on a small synthetic CARMEN log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from toponav.cli.log_cmd import log_app
from toponav.core.errors import ConfigError, MapFormatError
from toponav.io.carmen import flaser_angles
from toponav.io.ros_map import load_ros_map
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

runner = CliRunner()


def _world() -> OccupancyGrid:
    occ = np.zeros((100, 160), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[40:60, 60:70] = True
    occ[70:72, 100:160] = True
    return OccupancyGrid.from_masks(occ, 0.05)


@pytest.fixture(scope="module")
def corrected_log(tmp_path_factory) -> Path:
    g = _world()
    caster = Raycaster(g)
    angles = flaser_angles(181)
    xs = np.linspace(1.0, 6.5, 23)
    poses = [(x, 1.2, 0.0) for x in xs] + [(6.5, 1.2 + 0.25 * k, np.pi / 2) for k in range(1, 8)]
    lines = ["# synthetic", "PARAM robot_frontlaser_offset 0.0 nohost 0"]
    for i, p in enumerate(poses):
        r = caster.cast_poses(np.array(p), angles, 81.91)
        vals = " ".join(f"{v:.3f}" for v in r)
        pose = " ".join(f"{v:.6f}" for v in p)
        lines.append(f"FLASER 181 {vals} {pose} {pose} {i * 0.5:.6f} nohost {i * 0.5:.6f}")
        lines.append(f"ODOM {pose} 0 0 0 {i * 0.5 + 0.1:.6f} nohost {i * 0.5 + 0.1:.6f}")
    path = tmp_path_factory.mktemp("logs") / "room-corrected.log"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_map_then_localize(corrected_log, tmp_path):
    yaml_path = tmp_path / "out" / "room.yaml"
    res = runner.invoke(log_app, ["map", str(corrected_log), "-o", str(yaml_path), "--png", str(tmp_path / "m.png")])
    assert res.exit_code == 0, res.output
    assert yaml_path.exists() and (tmp_path / "out" / "room.pgm").exists() and (tmp_path / "m.png").exists()
    grid = load_ros_map(yaml_path)
    assert grid.resolution == pytest.approx(0.05) and grid.occupied.sum() > 100
    assert "reference poses" in " ".join(res.output.split())

    out = tmp_path / "run.json"
    res = runner.invoke(
        log_app,
        ["localize", str(corrected_log), "--map", str(yaml_path), "--json", str(out), "--particles", "200",
         "--odom-noise", "0.1,0.1", "--plot", str(tmp_path / "run.png"), "--seed", "3"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    s = doc["summary"]
    for key in ("median_error_m", "p95_error_m", "median_error_rad", "diverged", "scans", "time_per_update_ms"):
        assert key in s
    assert s["scans"] == 30 and len(doc["scans"]) == 30 and s["seed"] == 3
    assert s["median_error_m"] < 0.05 and not s["diverged"]
    assert doc["log_report"]["counts"]["FLASER"] == 30
    assert {"scan", "t", "estimate", "reference", "error_m", "fit"} <= set(doc["scans"][0])
    assert (tmp_path / "run.png").stat().st_size > 1000


def test_map_with_scan_matching(corrected_log, tmp_path):
    args = ["map", str(corrected_log), "-o", str(tmp_path / "sm.yaml"), "--scan-match", "--odom-noise", "0.1,0.1",
            "--poses-out", str(tmp_path / "p.json"), "--png", str(tmp_path / "sm.png")]  # fmt: skip
    res = runner.invoke(log_app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "p.json").read_text())
    assert len(doc["scans_records"]) == 30 and doc["odom_noise"] == [0.1, 0.1]
    assert doc["scan_matched_error_m"]["median"] < doc["odometry_error_m"]["median"]
    assert "scan-matched odometry poses" in " ".join(res.output.split())
    bad = runner.invoke(log_app, ["map", str(corrected_log), "-o", str(tmp_path / "x.yaml"), "--odom-noise", "0.1,0.1"])
    assert isinstance(bad.exception, ConfigError) and "only with --scan-match" in str(bad.exception)


def test_info(corrected_log, tmp_path):
    out = runner.invoke(log_app, ["info", str(corrected_log), "--json", str(tmp_path / "i.json")])
    assert out.exit_code == 0, out.output
    doc = json.loads((tmp_path / "i.json").read_text())
    assert doc["scans"] > 0 and doc["reference"] and doc["report"]["format"] == "carmen"
    assert "reference poses: yes" in " ".join(out.output.split())
    missing = runner.invoke(log_app, ["info", str(tmp_path / "none.log")])
    assert isinstance(missing.exception, MapFormatError)


def test_localize_errors(corrected_log, tmp_path):
    yaml_path = tmp_path / "room.yaml"
    assert runner.invoke(log_app, ["map", str(corrected_log), "-o", str(yaml_path)]).exit_code == 0
    bad = runner.invoke(
        log_app, ["localize", str(corrected_log), "--map", str(yaml_path), "--json", str(tmp_path / "x.json"),
                  "--odom-noise", "0.1"],
    )  # fmt: skip
    assert isinstance(bad.exception, ConfigError) and "--odom-noise" in str(bad.exception)
    zero = runner.invoke(
        log_app, ["localize", str(corrected_log), "--map", str(yaml_path), "--json", str(tmp_path / "p.json"),
                  "--particles", "0"],
    )  # fmt: skip
    assert isinstance(zero.exception, ConfigError) and "--particles" in str(zero.exception)
    assert not (tmp_path / "p.json").exists()
    missing = runner.invoke(
        log_app, ["localize", str(tmp_path / "nope.log"), "--map", str(yaml_path), "--json", str(tmp_path / "y.json")]
    )
    assert isinstance(missing.exception, MapFormatError)
    no_map = runner.invoke(
        log_app,
        ["localize", str(corrected_log), "--map", str(tmp_path / "none.yaml"), "--json", str(tmp_path / "z.json")],
    )
    assert isinstance(no_map.exception, MapFormatError)
    raw = runner.invoke(
        log_app, ["localize", str(corrected_log), "--map", str(yaml_path), "--json", str(tmp_path / "w.json"),
                  "--poses", "raw"],
    )  # fmt: skip
    assert isinstance(raw.exception, ConfigError) and "initial pose" in str(raw.exception)
    assert not (tmp_path / "w.json").exists()
