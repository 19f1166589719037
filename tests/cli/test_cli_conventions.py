"""CLI conventions: -h, bare groups print help (exit 0), metavars, choices checked first, progress on stderr."""

from __future__ import annotations

import pytest

import toponav.cli.main as cli_main


def _one_error(capsys, rc):
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and err.startswith("error: "), cap
    assert "Traceback" not in cap.err + cap.out
    return err


@pytest.mark.parametrize("args", [[], ["log"], ["bench"], ["worlds"], ["vision"]])
def test_a_bare_group_prints_its_help_and_exits_0(capsys, args):
    assert cli_main.main(args) == 0
    out = capsys.readouterr().out
    assert out.startswith("Usage: toponav") and "Commands" in out


@pytest.mark.parametrize(
    "args, metavar",
    [(["-h"], "COMMAND"), (["run", "-h"], "SCENARIO"), (["log", "map", "-h"], "LOG"),
     (["vision", "record", "-h"], "SCENARIO"), (["worlds", "export", "-h"], "DEST")],
)  # fmt: skip
def test_dash_h_is_help_with_argument_names(capsys, args, metavar):
    assert cli_main.main(args) == 0
    usage = capsys.readouterr().out.splitlines()[0]
    assert usage.startswith("Usage: toponav") and metavar in usage


@pytest.mark.parametrize(
    "args, shown",
    [
        (["log", "map", "missing.log", "-o", "m.yaml", "--poses", "bogus"], "'auto', 'corrected', 'raw'"),
        (["log", "localize", "missing.log", "--map", "m.yaml", "--json", "o.json", "--beam-model", "x"], "'amcl'"),
        (["sketch", "synth", "missing.yaml", "-o", "out", "--quality", "great"], "'good', 'fair', 'poor'"),
        (["vision", "record", "missing.yaml", "-o", "out", "--lighting", "noon"], "'daylight'"),
        (["vision", "retrieval", "missing", "--features", "surf"], "'sift', 'orb'"),
    ],
)
def test_choices_are_checked_before_any_work(capsys, args, shown):
    err = _one_error(capsys, cli_main.main(args))
    assert shown in err and "-h`" in err  # before the missing input is even looked at


def test_choices_are_shown_in_help(capsys):
    assert cli_main.main(["log", "map", "-h"]) == 0
    assert "auto|corrected|raw" in capsys.readouterr().out


def test_unknown_method_and_descriptors_refused_before_the_work(capsys, monkeypatch):
    monkeypatch.setattr(cli_main, "_run_with_progress", lambda *a, **k: pytest.fail("ran"))
    err = _one_error(capsys, cli_main.main(["run", "missing.yaml", "--method", "teleport"]))
    assert "--method" in err and "metric" in err and "topometric" in err
    err = _one_error(capsys, cli_main.main(["vision", "retrieval", "missing", "--descriptors", "bow,gist"]))
    assert "gist" in err and "fourier" in err


def test_usage_mistakes_are_one_line(capsys):
    err = _one_error(capsys, cli_main.main(["run", "--no-such-option", "x.yaml"]))
    assert "--no-such-option" in err
    err = _one_error(capsys, cli_main.main(["run"]))
    assert "SCENARIO" in err


def test_summary_line_counts_successful_tasks_and_has_no_dict_reprs():
    s = {"tasks": 4, "succeeded": 3, "mean_time_s": 12.34, "mean_path_length_m": 8.0, "collisions": 0,
         "failures_by_reason": {"timeout": 1}}  # fmt: skip
    line = cli_main.summary_line(s)
    assert line == "over the 3 successful tasks: mean time 12.3 s, mean path 8.0 m · collisions 0 · failures: timeout 1"
    none = cli_main.summary_line({**s, "succeeded": 0, "mean_time_s": None, "mean_path_length_m": None})
    assert "no successful task" in none and "{" not in none


def test_progress_goes_to_stderr_and_results_stay_whole_when_piped(capsys, scenario_dir, good_yaml):
    _, write = scenario_dir
    sc = write(good_yaml.replace("tasks: [b, c]", "tasks: [b]"))
    assert cli_main.main(["run", str(sc), "--trials", "1", "--workers", "1"]) == 0
    cap = capsys.readouterr()
    assert "seed 0: 1/1 tasks succeeded" in cap.err and "seed 0:" not in cap.out
    lines = cap.out.splitlines()
    summary = [x for x in lines if x.startswith("over the 1 successful task: mean time")]
    assert len(summary) == 1 and "collisions 0 · failures: none" in summary[0]
