"""Output folders are replaced as a whole: never two runs' files in one folder, never a half-written one."""

from __future__ import annotations

import csv
import json

import pytest

import toponav.cli.main as cli_main
from toponav.core.fileio import OUTPUT_MARKER
from toponav.sim.worlds import world_path

DEMO = world_path("office-loop") / "scenario.yaml"


def _leftovers(folder):
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


@pytest.fixture
def one_task(scenario_dir, good_yaml):
    _, write = scenario_dir
    return write(good_yaml.replace("tasks: [b, c]", "tasks: [b]"))


def test_run_report_again_keeps_no_trajectories_of_the_old_seeds(one_task, tmp_path, capsys):
    rep = tmp_path / "rep"
    assert (
        cli_main.main(["run", str(one_task), "--trials", "2", "--seed", "3", "--workers", "1", "--report", str(rep)])
        == 0
    )
    assert sorted(p.name for p in rep.glob("trajectory_seed*.png")) == ["trajectory_seed3.png", "trajectory_seed4.png"]
    assert (
        cli_main.main(["run", str(one_task), "--trials", "1", "--seed", "7", "--workers", "1", "--report", str(rep)])
        == 0
    )
    assert sorted(p.name for p in rep.glob("trajectory_seed*.png")) == ["trajectory_seed7.png"]
    assert json.loads((rep / "results.json").read_text())["seeds"] == [7]
    assert (rep / OUTPUT_MARKER).is_file() and not _leftovers(rep)


def test_interrupted_report_leaves_the_old_folder_as_it_was(one_task, tmp_path, capsys, monkeypatch):
    rep = tmp_path / "rep"
    assert cli_main.main(["run", str(one_task), "--trials", "1", "--workers", "1", "--report", str(rep)]) == 0
    before = {p.name: p.read_bytes() for p in rep.iterdir()}
    import toponav.eval.report as report

    def half_then_ctrl_c(result, out, **_k):
        (out / "trajectory_seed99.png").write_bytes(b"half")
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "write_report", half_then_ctrl_c)
    capsys.readouterr()
    assert (
        cli_main.main(["run", str(one_task), "--trials", "1", "--seed", "99", "--workers", "1", "--report", str(rep)])
        == 130
    )
    assert capsys.readouterr().err.strip().splitlines()[-1] == "error: interrupted"
    assert {p.name: p.read_bytes() for p in rep.iterdir()} == before
    assert not _leftovers(rep)


def test_a_folder_toponav_did_not_write_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    mine = tmp_path / "thesis"
    mine.mkdir()
    (mine / "chapter1.tex").write_text("precious")
    monkeypatch.setattr(cli_main, "_run_with_progress", lambda *a, **k: pytest.fail("ran before the check"))
    assert cli_main.main(["run", str(DEMO), "--report", str(mine)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --report") and "did not write" in err and len(err.splitlines()) == 1
    assert (mine / "chapter1.tex").read_text() == "precious"


def test_the_current_folder_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(cli_main, "_run_with_progress", lambda *a, **k: pytest.fail("ran before the check"))
    assert cli_main.main(["demo", "--out", "."]) == 2
    assert "current folder" in capsys.readouterr().err


def _poses_rows(drive):
    with (drive / "poses.csv").open() as f:
        return list(csv.DictReader(f))


def test_vision_record_again_keeps_no_old_frames(tmp_path, capsys):
    out = tmp_path / "drives"
    base = ["vision", "record", str(DEMO), "-o", str(out), "--legs", "1", "--no-lighting-change"]
    assert cli_main.main([*base, "--every", "1.0"]) == 0
    n_first = len(list((out / "reference" / "frames").glob("*.png")))
    assert cli_main.main([*base, "--every", "3.0"]) == 0
    for drive in ("reference", "query"):
        frames = sorted(p.name for p in (out / drive / "frames").glob("*.png"))
        rows = _poses_rows(out / drive)
        assert frames == sorted(r["file"].split("/")[-1] for r in rows)
    assert len(rows) < n_first
    assert not _leftovers(out)
