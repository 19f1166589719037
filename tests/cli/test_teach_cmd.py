"""`toponav teach`, `toponav teach-import` and `toponav bench teach` from the command line."""

from __future__ import annotations

import json

import pytest

import toponav.cli.main as cli_main
from toponav.io.teach_bag import write_teach_bag
from toponav.io.teach_run import load_teach_run, save_teach_run

SCENARIO = """
name: box
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  door: {prior: [1.5, 3.0], world: [1.5, 3.0]}
  desk: {prior: [8.0, 3.0], world: [8.0, 3.0]}
start: {place: door, theta: 0.0}
tasks: [desk]
"""


def _one_error(capsys, rc: int) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert rc == 2 and "Traceback" not in cap.err + cap.out
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    return err


def test_teach_writes_a_run_folder(scenario_dir, capsys):
    folder, write = scenario_dir
    sc = write(SCENARIO)
    rc = cli_main.main(["teach", str(sc), "--route", "door,desk", "--lighting", "dim", "-o", str(folder / "run")])
    assert rc == 0, capsys.readouterr()
    run = load_teach_run(folder / "run")
    assert [e.value for e in run.places()] == ["door", "desk"] and run.meta["lighting"] == "dim"
    assert "2 frames" not in capsys.readouterr().out  # the summary counts the real frames
    err = _one_error(capsys, cli_main.main(["teach", str(sc), "--route", "door,nowhere", "-o", str(folder / "x")]))
    assert "unknown place 'nowhere'" in err
    err = _one_error(
        capsys, cli_main.main(["teach", str(sc), "--route", "door,desk", "--lighting", "noon", "-o", str(folder / "x")])
    )
    assert "--lighting" in err


def test_teach_import_reads_a_bag(tmp_path, tiny_teach_run, capsys):
    pytest.importorskip("rosbags")
    bag = write_teach_bag(tiny_teach_run, tmp_path / "bag")
    rc = cli_main.main(["teach-import", str(bag), "-o", str(tmp_path / "run")])
    assert rc == 0, capsys.readouterr()
    assert load_teach_run(tmp_path / "run").place_names() == ["door", "hall"]
    err = _one_error(capsys, cli_main.main(["teach-import", str(tmp_path / "none"), "-o", str(tmp_path / "r2")]))
    assert "no such bag" in err


def test_a_broken_teach_folder_is_one_error_line(scenario_dir, tiny_teach_run, capsys):
    folder, write = scenario_dir
    save_teach_run(tiny_teach_run, folder / "run")
    doc = json.loads((folder / "run" / "teach.json").read_text())
    doc["version"] = 7
    (folder / "run" / "teach.json").write_text(json.dumps(doc))
    sc = write(
        SCENARIO.replace("{kind: grid, map: world.yaml}", "{kind: teach, run: run}").replace(
            "tasks: [desk]", "tasks: [hall]\nmethod: place-graph\nrobot: {camera: {}}"
        )
    )
    err = _one_error(capsys, cli_main.main(["run", str(sc)]))
    assert "prior.run" in err and "version: expected 1, got 7" in err


def test_bench_teach_bad_options(capsys, tmp_path):
    err = _one_error(capsys, cli_main.main(["bench", "teach", "--conditions", "fog", "--out", str(tmp_path / "b")]))
    assert "unknown condition 'fog'" in err
    err = _one_error(capsys, cli_main.main(["bench", "teach", "--pairs", "some", "--out", str(tmp_path / "b")]))
    assert "--pairs" in err
