"""Smoke test of the performance suite on toy sizes: it runs, and its JSON has the agreed shape.

No timing is asserted: the goals live in the benchmark rows, not in tests.
"""

from __future__ import annotations

import json
import math

import pytest
from typer.testing import CliRunner

from toponav.cli.bench_cmd import bench_app
from toponav.eval import perf
from toponav.eval.perf import _harness

ROW_KEYS = {"benchmark", "unit", "toponav", "peer", "peer_value", "speedup", "goal", "meets_goal"}
TIME_UNITS = {"ms", "s"}


@pytest.fixture(scope="module")
def tiny_doc():
    return perf.run_suite("tiny")


def _check_row(r: dict) -> None:
    assert ROW_KEYS <= set(r), r
    assert isinstance(r["benchmark"], str) and r["benchmark"]
    assert isinstance(r["unit"], str) and r["unit"]
    for k in ("toponav", "peer_value", "speedup"):
        assert r[k] is None or (isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0), (k, r)
    assert r["meets_goal"] in (True, False, None)
    if r["goal"] is None:
        assert r["meets_goal"] is None
    if r["peer"] is None:
        assert r["peer_value"] is None and r["speedup"] is None
    if r["speedup"] is not None:
        # speedup > 1 always means toponav leads: peer/toponav for times, toponav/peer for rates
        expect = r["peer_value"] / r["toponav"] if r["unit"] in TIME_UNITS else r["toponav"] / r["peer_value"]
        assert r["speedup"] == pytest.approx(expect, rel=1e-12)
    if r["peer"] is not None and r["peer_value"] is None:
        assert r["note"], "a peer row without a figure must say why"


def test_tiny_suite_json_shape(tiny_doc):
    doc = json.loads(json.dumps(tiny_doc))  # JSON round trip: no NaN, no numpy scalars
    assert doc["profile"] == "tiny"
    m = doc["machine"]
    for k in ("cpu", "cores", "usable_cores", "numba_threads", "versions", "load_average"):
        assert k in m
    assert m["numba_threads"] >= 1 and m["cores"] >= 1
    assert {"toponav", "numpy", "numba"} <= set(m["versions"])
    rows = doc["results"]
    names = " ".join(r["benchmark"] for r in rows)
    for word in (
        "raycast",
        "MCL beam model, update + estimate",
        "MCL likelihood field, update + estimate",
        "weighting",
        "likelihood-field build",
        "route query",
        "grid A*",
        "simulation",
    ):
        assert word in names
    for r in rows:
        _check_row(r)
    assert any(r["benchmark"].startswith("toponav demo") and r["toponav"] is None for r in rows)
    met, missed, undecided = perf.goal_summary(doc)
    assert met + missed + undecided == sum(1 for r in rows if r["goal"])


def test_missing_peers_are_rows_not_crashes(monkeypatch):
    real = _harness.optional_import
    monkeypatch.setattr("toponav.eval.perf.route.optional_import", lambda name: None)
    monkeypatch.setattr("toponav.eval.perf.grid.optional_import", lambda name: None)
    doc = perf.run_suite("tiny", only=["route", "grid"])
    peer_rows = [r for r in doc["results"] if r["peer"]]
    assert peer_rows
    for r in peer_rows:
        _check_row(r)
        assert r["peer_value"] is None and r["speedup"] is None and r["meets_goal"] is None
        assert r["note"].startswith(perf.PEER_MISSING)
    assert real("no_such_module_for_toponav") is None


def test_unknown_benchmark_is_refused():
    from toponav.core.errors import UnknownName

    with pytest.raises(UnknownName):
        perf.run_suite("tiny", only=["nope"])


def test_cli_perf_writes_json(tmp_path):
    out = tmp_path / "perf.json"
    res = CliRunner().invoke(bench_app, ["perf", "--tiny", "--only", "grid,field", "--json", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads(out.read_text())
    assert {r["benchmark"].split(" ")[0] for r in doc["results"]} == {"grid", "likelihood-field"}
    for r in doc["results"]:
        _check_row(r)
    assert "goals:" in res.output
