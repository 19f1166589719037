"""``toponav vision record`` and ``toponav vision retrieval`` on one leg of a bundled world."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from toponav.cli.vision_cmd import drive_poses, read_drive, vision_app
from toponav.sim.worlds import export_world

runner = CliRunner()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("vision")
    scenario = export_world("office-loop", tmp / "world")
    text = scenario.read_text().replace(
        "lidar: {beams: 360, fov_deg: 270, max_range: 10.0}",
        "lidar: {beams: 360, fov_deg: 270, max_range: 10.0}\n  camera: {width: 256, height: 64}",
    )
    scenario.write_text(text)
    out = tmp / "drives"
    res = runner.invoke(vision_app, ["record", str(scenario), "-o", str(out), "--every", "0.75", "--legs", "1"])
    assert res.exit_code == 0, res.output
    return out


def test_record_writes_two_drives_and_a_lighting_change(dataset):
    ds = json.loads((dataset / "dataset.json").read_text())
    assert ds["reference"] == "reference" and ds["queries"] == ["query", "query-daylight"]
    ref, ref_files = read_drive(dataset / "reference")
    q, _ = read_drive(dataset / "query")
    ql, _ = read_drive(dataset / "query-daylight")
    assert len(ref) > 20 and len(ref_files) == len(ref) and all(f.is_file() for f in ref_files)
    step = np.hypot(*np.diff(ref[:, :2], axis=0).T)
    assert np.median(step) == pytest.approx(0.75, abs=0.05)
    # the query drive departs from the reference path, and the lighting drive follows the query drive
    d = np.min(np.hypot(*(q[:, None, :2] - ref[None, :, :2]).transpose(2, 0, 1)), axis=1)
    assert 0.05 < d.max() < 0.75
    assert np.array_equal(q, ql)
    meta = json.loads((dataset / "query-daylight" / "drive.json").read_text())
    assert meta["lighting"] == "daylight" and meta["camera"]["width"] == 256


def test_retrieval_reports_every_descriptor(dataset, tmp_path):
    out = tmp_path / "r.json"
    res = runner.invoke(
        vision_app, ["retrieval", str(dataset), "--json", str(out), "--bow-words", "300", "--vlad-words", "16"]
    )
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    rows = doc["results"]
    assert {(r["query"], r["descriptor"]) for r in rows} == {
        (q, d) for q in ("query", "query-daylight") for d in ("bow", "fourier", "vlad", "c2f")
    }
    acc = {(r["query"], r["descriptor"]): r["top1_accuracy"] for r in rows}
    assert max(acc[("query", d)] for d in ("bow", "fourier", "vlad")) >= 0.9
    assert max(acc[("query-daylight", d)] for d in ("bow", "fourier", "vlad")) >= 0.8
    assert acc[("query-daylight", "c2f")] >= acc[("query-daylight", "vlad")]  # re-ranking its shortlist
    assert all(r["query_ms"] >= 0 and r["n_queries"] > 20 for r in rows)


def test_bad_inputs(tmp_path):
    res = runner.invoke(vision_app, ["retrieval", str(tmp_path)])
    assert res.exit_code != 0
    with pytest.raises(Exception, match="every"):
        drive_poses(np.array([[0.0, 0.0], [1.0, 0.0]]), None, 0.0, None)
