import json

import pytest

from toponav.cli.main import main


def test_version(capsys):
    assert main(["--version"]) == 0
    assert "toponav" in capsys.readouterr().out


def test_worlds_list_and_export(capsys, tmp_path):
    assert main(["worlds", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("office-loop", "office-comb", "office-open"):
        assert name in out
    assert main(["worlds", "export", "office-loop", str(tmp_path / "w")]) == 0
    for f in ("world.yaml", "world.pgm", "plan.yaml", "plan.pgm", "scenario.yaml", "places.yaml"):
        assert (tmp_path / "w" / f).is_file()


def test_unknown_world_is_one_clear_line(capsys, tmp_path):
    assert main(["worlds", "export", "atlantis", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "atlantis" in err and "office-loop" in err
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "missing.yaml"], "not found"),
        (["run", "{s}", "--method", "teleport"], "unknown method 'teleport'"),
        (["run", "{s}", "--trials", "0"], "trials"),
        (["run", "{s}", "--workers", "0"], "--workers"),
    ],
)
def test_run_bad_input(capsys, scenario_dir, good_yaml, args, needle):
    _, write = scenario_dir
    s = str(write(good_yaml))
    rc = main([a.replace("{s}", s) for a in args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_run_writes_json_and_report(scenario_dir, good_yaml, tmp_path):
    _, write = scenario_dir
    s = write(good_yaml)
    rc = main(
        [
            "run",
            str(s),
            "--trials",
            "1",
            "--workers",
            "1",
            "--json",
            str(tmp_path / "r.json"),
            "--report",
            str(tmp_path / "rep"),
        ]
    )
    doc = json.loads((tmp_path / "r.json").read_text())
    assert rc == (0 if doc["summary"]["succeeded"] == doc["summary"]["tasks"] else 1)
    assert doc["seeds"] == [0] and (tmp_path / "rep" / "report.md").is_file()


def test_usage_error_exits_nonzero(capsys):
    assert main(["run"]) == 2
