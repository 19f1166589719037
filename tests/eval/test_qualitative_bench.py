"""``toponav bench qualitative`` / ``posegraph``: the jobs, the scenario documents, the --json schema."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

import toponav.cli.main as cli_main
from toponav.cli.main import app
from toponav.core.pose_graph import PoseGraph
from toponav.eval import qualitative_bench as qb
from toponav.eval.scenario import ScenarioModel
from toponav.io.g2o import write_g2o

ROW_KEYS = {"experiment", "sequence", "condition", "method", "missed_pct", "false_pct", "ms_per_image",
            "success_rate", "max_deviation_m"}  # fmt: skip


def test_jobs_cover_the_four_experiments_and_every_document_validates(tmp_path):
    js = qb.jobs(2, quick=True)
    assert {j[0] for j in js} == {"A", "B", "C", "D"}
    assert sum(j[0] == "A" for j in js) == len(qb.CONDITIONS_A)  # one sequence when quick
    assert len(qb.jobs(10, quick=False)) == 3 * 4 + 10 * (3 + 1 + 3)
    for e, s, c, m, _ in js:
        doc = qb.scenario_doc(e, s, "same-light" if c == "mapping" else c, m, tmp_path / "world.yaml")
        model = ScenarioModel.model_validate(doc)
        if e in ("B", "D"):
            assert model.robot.odom_noise[0] == pytest.approx(qb.ODOM_FACTOR * ScenarioModel.model_validate(
                {**doc, "robot": {"radius": 0.25}}).robot.odom_noise[0])  # fmt: skip
        if c == "blackout":
            assert model.faults.camera_blackout.duration_s == pytest.approx(2.0)
        assert (model.prior.kind == "grid") == (m == "metric")


def test_summary_rows_have_the_issue_schema():
    recs = [
        {"experiment": "A", "sequence": "museum", "condition": "mapping", "method": "qualitative", "seed": 0,
         "missed_pct": 4.0, "false_pct": 0.0, "ms_per_image": 9.0, "images": 98, "true_closures": 25},
        {"experiment": "B", "sequence": "replay", "condition": "odometry-x4", "method": "metric", "seed": 0,
         "success": True, "max_deviation_m": 0.2, "within_deviation": True},
        {"experiment": "B", "sequence": "replay", "condition": "odometry-x4", "method": "metric", "seed": 1,
         "success": False, "max_deviation_m": 0.7, "within_deviation": False},
        {"experiment": "C", "sequence": "shortcut", "condition": "same-light", "method": "qualitative", "seed": 0,
         "success": True, "max_deviation_m": 0.1, "shortcut": True, "ms_per_image": 8.0, "closure_rate": 0.9},
    ]  # fmt: skip
    rows = qb.summarize(recs)
    assert len(rows) == 3
    for r in rows:
        assert ROW_KEYS <= set(r)
    a, b, c = rows
    assert a["missed_pct"] == 4.0 and a["success_rate"] is None and a["max_deviation_m"] is None
    assert b["success_rate"] == 0.5 and b["max_deviation_m"] == 0.7 and b["missed_pct"] is None
    assert b["within_deviation_rate"] == 0.5
    assert c["shortcut_rate"] == 1.0 and c["closure_rate"] == 0.9
    json.dumps(rows)
    tables = qb.markdown({"results": rows})
    assert "| museum | mapping | 98 | - | 25 | 4.0 | 0.0 | 9.0 | 112 / 38 / 14 | 7 | 0 | 19 |" in tables["A"]
    assert "| replay | odometry-x4 | metric | 2 | 50% | 50% | 0.700 |" in tables["B"]


def test_posegraph_cli_table_json_and_errors(tmp_path, capsys):
    g = PoseGraph([[0, 0, 0], [1.2, 0.1, 0.0], [2.1, 0.0, 0.1]], [0, 1, 0], [1, 2, 2],
                  [[1, 0, 0], [1, 0, 0], [1.8, 0, 0]], [np.eye(3)] * 3)  # fmt: skip
    f = tmp_path / "tiny.g2o"
    write_g2o(g, f)
    out = tmp_path / "pg.json"
    r = CliRunner().invoke(app, ["bench", "posegraph", str(f), "--backends", "scipy", "--json", str(out),
                                 "--write", str(tmp_path / "relaxed")])  # fmt: skip
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["format"] == "toponav.bench.posegraph"
    row = doc["results"][0]
    assert row["cost"] == pytest.approx(0.5 * 3 * (0.2 / 3) ** 2, rel=1e-6)
    assert (tmp_path / "relaxed" / "tiny-scipy.g2o").is_file()
    capsys.readouterr()
    for argv, text in (
        (["bench", "posegraph", str(f), "--backends", "ceres"], "unknown back end"),
        (["bench", "posegraph", str(tmp_path / "none.g2o")], "cannot read a g2o file"),
        (["bench", "qualitative", "--trials", "0", "--out", str(tmp_path / "q")], "--trials"),
    ):
        assert cli_main.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and text in err[0]
