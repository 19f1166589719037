"""``toponav log localize --global --starts K [--start-times] [--kidnap]``: runs, JSON, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from toponav.cli.main import main
from toponav.io.carmen import flaser_angles
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster


def _world() -> OccupancyGrid:
    occ = np.zeros((100, 160), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[40:60, 60:70] = True
    occ[70:72, 100:160] = True
    return OccupancyGrid.from_masks(occ, 0.05)


@pytest.fixture(scope="module")
def log_and_map(tmp_path_factory) -> tuple[Path, Path]:
    caster = Raycaster(_world())
    angles = flaser_angles(181)
    xs = np.linspace(1.0, 6.5, 23)
    poses = [(x, 1.2, 0.0) for x in xs] + [(6.5, 1.2 + 0.25 * k, np.pi / 2) for k in range(1, 8)]
    lines = ["# synthetic"]
    for i, p in enumerate(poses):
        vals = " ".join(f"{v:.3f}" for v in caster.cast_poses(np.array(p), angles, 81.91))
        pose = " ".join(f"{v:.6f}" for v in p)
        lines.append(f"FLASER 181 {vals} {pose} {pose} {i * 0.5:.6f} nohost {i * 0.5:.6f}")
    d = tmp_path_factory.mktemp("lf")
    log = d / "room-corrected.log"
    log.write_text("\n".join(lines) + "\n")
    assert main(["log", "map", str(log), "-o", str(d / "room.yaml")]) == 0
    return log, d / "room.yaml"


def test_starts_and_kidnap_write_the_pooled_summary(log_and_map, tmp_path):
    log, yaml_path = log_and_map
    out = tmp_path / "lf.json"
    rc = main(["log", "localize", str(log), "--map", str(yaml_path), "--global", "--starts", "2", "--kidnap",
               "--duration", "8", "--kidnap-after", "4", "--particles", "1500", "--json", str(out),
               "--plot", str(tmp_path / "lf.png")])  # fmt: skip
    assert rc == 0
    doc = json.loads(out.read_text())
    s = doc["summary"]
    for key in ("found_rate", "median_time_to_found_s", "wrong_convergences", "confidently_wrong_share",
                "kidnap_recovered_rate", "median_time_to_recover_s", "kidnap_noticed_rate"):  # fmt: skip
        assert key in s
    assert s["runs"] == 2 and len(doc["runs"]) == 2 and len(s["start_scans"]) == 2
    assert {"state", "error_m", "localized"} <= set(doc["runs"][0]["scans"][0])
    assert (tmp_path / "lf.png").stat().st_size > 1000
    out2 = tmp_path / "t.json"
    rc = main(["log", "localize", str(log), "--map", str(yaml_path), "--global", "--starts", "1", "--start-times",
               "3.0", "--duration", "5", "--particles", "1000", "--json", str(out2)])  # fmt: skip
    assert rc == 0 and json.loads(out2.read_text())["summary"]["start_scans"] == [6]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--global", "--starts", "0"], "--starts"),
        (["--global", "--starts", "2", "--start-times", "1,99"], "outside the log"),
        (["--global", "--starts", "2", "--start-times", "1"], "--start-times"),
        (["--global", "--starts", "1", "--start-times", "-1"], "outside the log"),
        (["--starts", "2"], "--global"),
        (["--global", "--kidnap"], "--starts"),
        (["--global", "--starts", "1", "--kidnap", "--duration", "5", "--kidnap-after", "9"], "kidnap_after_s"),
    ],
)
def test_bad_input_is_one_error_line_and_exit_2(log_and_map, tmp_path, capsys, extra, words):
    log, yaml_path = log_and_map
    out = tmp_path / "bad.json"
    rc = main(["log", "localize", str(log), "--map", str(yaml_path), "--json", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and not out.exists()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and words in lines[0], err
    assert "Traceback" not in err
