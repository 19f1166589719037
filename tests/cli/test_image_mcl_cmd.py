"""`toponav build visual` and `toponav bench image-mcl` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import toponav.cli.main as cli_main
from toponav.core.types import CameraSpec, RobotSpec
from toponav.io.teach_run import save_teach_run
from toponav.localization.visual_map import VisualMap

FRONT = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)


def _one_error(capsys, rc: int) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert rc == 2 and "Traceback" not in cap.err + cap.out
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    return err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, teach_world, teach_places):
    from toponav.sim.teacher import TeacherConfig, teach

    run = teach(teach_world, RobotSpec(camera=FRONT), teach_places, ["door", "desk"], np.random.default_rng(2),
                config=TeacherConfig(camera_every=5))  # fmt: skip
    d = tmp_path_factory.mktemp("visual") / "run"
    save_teach_run(run, d)
    return d


def test_build_visual_writes_map_database_and_picture(tmp_path, run_dir, capsys):
    out = tmp_path / "map.json"
    rc = cli_main.main(["build", "visual", str(run_dir), "-o", str(out), "--png", str(tmp_path / "map.png")])
    assert rc == 0, capsys.readouterr()
    vmap = VisualMap.load(out)
    assert len(vmap.topomap) >= 3 and (tmp_path / "map.images.npz").is_file()
    assert (tmp_path / "map.png").stat().st_size > 10_000
    assert "nodes" in capsys.readouterr().out


def test_build_visual_errors(tmp_path, run_dir, capsys):
    err = _one_error(capsys, cli_main.main(["build", "visual", str(tmp_path / "none"), "-o", str(tmp_path / "m.json")]))
    assert "teach-run folder" in err
    err = _one_error(capsys, cli_main.main(["build", "visual", str(run_dir), "-o", str(tmp_path / "m.json"),
                                            "--merge-within", "-1"]))  # fmt: skip
    assert "merge_within" in err
    err = _one_error(capsys, cli_main.main(["build", "visual", str(run_dir), "-o", str(tmp_path / "m.txt")]))
    assert ".json" in err


def test_bench_json_schema(tmp_path, capsys, monkeypatch):
    """All three experiments on a short route of office-loop (the real sizes are the benchmark's)."""
    import toponav.eval.image_mcl_bench as bench

    route = ["meeting-a", "corridor-southwest", "meeting-a"]
    short = {"route": route, "room": "meeting-a", "end": "corridor-southwest"}
    monkeypatch.setattr(bench, "WORLDS", {"office-loop": short})
    monkeypatch.setattr(bench, "B_LENGTH", 2.0)
    out, js = tmp_path / "bench", tmp_path / "res.json"
    rc = cli_main.main(["bench", "image-mcl", "--worlds", "office-loop", "--conditions", "daylight", "--trials", "1",
                        "--b-trials", "2", "--methods", "image-mcl", "--workers", "1", "--out", str(out),
                        "--json", str(js)])  # fmt: skip
    assert rc == 0, capsys.readouterr()
    doc = json.loads(js.read_text())
    assert doc["format"] == "toponav.bench.image-mcl"
    rows = doc["results"]
    a = [r for r in rows if r["experiment"] == "A"]
    assert {r["descriptor"] for r in a} == {"bow", "fourier", "vlad", "c2f"}
    for r in rows:
        assert r["world"] == "office-loop" and "condition" in r
        metric = {"A": "top1_accuracy", "B": "found_within_10m_rate", "C": "success_rate"}[r["experiment"]]
        assert 0.0 <= r[metric] <= 1.0
        assert ("descriptor" in r) == (r["experiment"] == "A") and ("method" in r) == (r["experiment"] != "A")
    assert [r["experiment"] for r in rows].count("B") == 1 and [r["experiment"] for r in rows].count("C") == 1
    assert {p.name for p in out.glob("*.png")} == {"image-mcl-A.png", "image-mcl-B.png", "image-mcl-C.png"}
    err = _one_error(capsys, cli_main.main(["bench", "image-mcl", "--experiments", "D", "--out", str(tmp_path / "x")]))
    assert "experiment" in err
