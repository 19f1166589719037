"""One error path: every bad input, unwritable output and interruption is one plain `error:` line."""

from __future__ import annotations

import os
import stat
import sys

import pytest

import toponav.cli.main as cli_main
from toponav.core.errors import ScenarioError, ToponavError
from toponav.eval.scenario import load_scenario
from toponav.sim.worlds import world_path

DEMO = str(world_path("office-loop") / "scenario.yaml")


def _one_error(capsys, rc: int, expected_rc: int = 2) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert rc == expected_rc, cap
    assert "Traceback" not in cap.err + cap.out
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    return err


@pytest.fixture
def no_simulation(monkeypatch):
    """A run that got past its checks fails the test: an unwritable output must fail before the work."""

    def boom(*_a, **_k):
        raise AssertionError("the run started before its outputs were checked")

    monkeypatch.setattr(cli_main, "_run_with_progress", boom)


@pytest.fixture
def blocker(tmp_path):
    """A regular file: a path below it can be written by nobody, root included."""
    p = tmp_path / "blocker"
    p.write_text("x")
    return p


@pytest.mark.parametrize("option", ["--json", "--report"])
def test_run_unwritable_output_fails_before_the_run(capsys, no_simulation, blocker, option):
    err = _one_error(capsys, cli_main.main(["run", DEMO, option, str(blocker / "out")]))
    assert option in err and "blocker" in err


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc")
@pytest.mark.parametrize("option, path", [("--json", "/proc/r.json"), ("--report", "/proc/rep")])
def test_run_into_proc_fails_before_the_run(capsys, no_simulation, option, path):
    err = _one_error(capsys, cli_main.main(["run", DEMO, option, path]))
    assert path in err


def test_run_json_names_a_folder(capsys, no_simulation, tmp_path):
    err = _one_error(capsys, cli_main.main(["run", DEMO, "--json", str(tmp_path)]))
    assert "folder" in err


@pytest.mark.parametrize(
    "args",
    [
        ["demo", "--out", "{b}/demo"],
        ["worlds", "export", "office-loop", "{b}/w"],
        ["build", "floorplan", "plan.png", "--resolution", "0.05", "-o", "{b}/m.json"],
        ["sketch", "synth", "world.yaml", "-o", "{b}/sk"],
        ["sketch", "import", "s.png", "--approx-resolution", "0.05", "-o", "{b}/s.yaml"],
        ["log", "map", "some.log", "-o", "{b}/m.yaml"],
        ["log", "info", "some.log", "--json", "{b}/i.json"],
        ["vision", "retrieval", "drives", "--json", "{b}/r.json"],
        ["vision", "record", DEMO, "-o", "{b}/drives"],
        ["route", "plan", "m.json", "--from", "a", "--to", "b", "--json", "{b}/r.json"],
    ],
)
def test_unwritable_outputs_are_one_line(capsys, no_simulation, blocker, args):
    err = _one_error(capsys, cli_main.main([a.replace("{b}", str(blocker)) for a in args]))
    assert str(blocker) in err


def test_os_error_inside_a_command_is_one_line(capsys, monkeypatch, tmp_path):
    import toponav.sim.worlds as worlds

    def denied(*_a, **_k):
        raise PermissionError(13, "Permission denied", "/srv/maps[1]/my[bold]file.yaml")

    monkeypatch.setattr(worlds, "export_world", denied)
    err = _one_error(capsys, cli_main.main(["worlds", "export", "office-loop", str(tmp_path / "w")]))
    assert err == "error: /srv/maps[1]/my[bold]file.yaml: Permission denied"


def test_error_text_is_never_markup(capsys, monkeypatch):
    msg = "place at [x, y] = [1.0, 2.0] in my[bold]file.yaml and foo[/x].yaml\nsecond line"

    def bad(*_a, **_k):
        raise ScenarioError(msg)

    monkeypatch.setattr(cli_main, "_run_with_progress", bad)
    err = _one_error(capsys, cli_main.main(["run", DEMO]))
    assert err == "error: place at [x, y] = [1.0, 2.0] in my[bold]file.yaml and foo[/x].yaml second line"


@pytest.mark.parametrize("name", ["foo[/x].yaml", "my[bold]file.yaml", "[red]x[/red].yaml"])
def test_scenario_names_print_literally(capsys, name):
    err = _one_error(capsys, cli_main.main(["run", name]))
    assert name in err


def _chained_system_error():
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt:
        # what a numba kernel interrupted by Ctrl-C raises
        raise SystemError("<built-in function kernel> returned a result with an exception set")  # noqa: B904


@pytest.mark.parametrize("raiser", ["keyboard", "system"])
def test_interrupt_is_one_line_and_130(capsys, monkeypatch, raiser):
    def interrupted(*_a, **_k):
        if raiser == "keyboard":
            raise KeyboardInterrupt
        _chained_system_error()

    monkeypatch.setattr(cli_main, "_run_with_progress", interrupted)
    err = _one_error(capsys, cli_main.main(["run", DEMO]), expected_rc=130)
    assert err == "error: interrupted"


def test_unrelated_system_error_is_not_an_interrupt(monkeypatch):
    def broken(*_a, **_k):
        raise SystemError("a real bug")

    monkeypatch.setattr(cli_main, "_run_with_progress", broken)
    with pytest.raises(SystemError):
        cli_main.main(["run", DEMO])


# -- bounds -------------------------------------------------------------------------------------


def test_negative_seed_is_refused(capsys, no_simulation):
    err = _one_error(capsys, cli_main.main(["run", DEMO, "--seed", "-1"]))
    assert "--seed" in err and "-1" in err


@pytest.mark.parametrize(
    "args",
    [
        ["sketch", "synth", "world.yaml", "-o", "out", "--seed", "-3"],
        ["log", "map", "x.log", "-o", "m.yaml", "--seed", "-3"],
    ],
)
def test_negative_seed_is_refused_elsewhere(capsys, args):
    err = _one_error(capsys, cli_main.main(args))
    assert "--seed" in err


@pytest.mark.parametrize(
    "seeds, needle",
    [("[-1, 2]", "seeds must be >= 0, got -1"), ("[]", "expected at least one seed")],
)
def test_bad_seeds_in_the_scenario(capsys, no_simulation, scenario_dir, good_yaml, seeds, needle):
    _, write = scenario_dir
    s = write(good_yaml.replace("trials: 2", f"seeds: {seeds}"))
    err = _one_error(capsys, cli_main.main(["run", str(s)]))
    assert str(s) in err and "seeds" in err and needle in err
    with pytest.raises(ScenarioError):
        load_scenario(s)


def test_trials_above_the_limit_say_how_to_lift_it(capsys, no_simulation):
    err = _one_error(capsys, cli_main.main(["run", DEMO, "--trials", "1000000000"]))
    assert "10000" in err and "--max-trials 1000000000" in err
    err = _one_error(capsys, cli_main.main(["run", DEMO, "--trials", "30", "--max-trials", "20"]))
    assert "--max-trials 30" in err


def test_scenario_trials_above_the_limit(capsys, no_simulation, scenario_dir, good_yaml):
    _, write = scenario_dir
    s = write(good_yaml.replace("trials: 2", "trials: 50"))
    err = _one_error(capsys, cli_main.main(["run", str(s), "--max-trials", "20"]))
    assert str(s) in err and "trials" in err and "--max-trials 50" in err


def test_the_limit_can_be_lifted(scenario_dir, good_yaml):
    _, write = scenario_dir
    sc = load_scenario(write(good_yaml.replace("trials: 2", "trials: 10001")), max_trials=20_000)
    assert len(sc.seeds) == 10001
    assert len(sc.with_overrides(trials=12_000, max_trials=20_000).seeds) == 12_000
    with pytest.raises(ScenarioError, match="--max-trials"):
        sc.with_overrides(trials=10_001)
    with pytest.raises(ScenarioError, match="seed"):
        sc.with_overrides(seed=-1, max_trials=20_000)


def test_help_documents_the_limit_and_exit_codes(capsys):
    assert cli_main.main(["run", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--max-trials" in out
    assert "130" in (cli_main.__doc__ or "") and "error:" in (cli_main.__doc__ or "")


# -- outputs that are not regular files ---------------------------------------------------------


@pytest.mark.skipif(sys.platform != "linux", reason="Linux devices")
def test_export_into_dev_null_keeps_the_device(capsys, monkeypatch):
    """A device as an output is written into, never replaced (as root it could otherwise be)."""
    before = os.stat("/dev/null")
    from toponav.cli.outputs import check_output_file

    check_output_file("/dev/null", "--json")
    check_output_file("-", "--json")
    after = os.stat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino


def test_toponav_error_without_message_still_names_something(capsys, monkeypatch):
    def bare(*_a, **_k):
        raise ToponavError()

    monkeypatch.setattr(cli_main, "_run_with_progress", bare)
    err = _one_error(capsys, cli_main.main(["run", DEMO]))
    assert err == "error: ToponavError"


def test_seeds_are_lazy_even_when_the_limit_is_lifted(scenario_dir, good_yaml):
    """A billion trials, allowed: the seeds are a range, not a list built up front."""
    import time

    _, write = scenario_dir
    sc = load_scenario(write(good_yaml))
    t0 = time.perf_counter()
    big = sc.with_overrides(trials=10**9, seed=5, max_trials=10**9)
    assert isinstance(big.seeds, range) and len(big.seeds) == 10**9 and big.seeds[-1] == 10**9 + 4
    assert time.perf_counter() - t0 < 1.0
    doc = good_yaml.replace("trials: 2", "trials: 1000000000")
    assert isinstance(load_scenario(write(doc), max_trials=10**9).seeds, range)
