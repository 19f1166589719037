"""The metric baseline: configuration, global start, and the real SLAM map (skips without data)."""

from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import RobotSpec
from toponav.eval.runner import run_scenario, run_trial
from toponav.eval.scenario import load_scenario
from toponav.navigation import make_navigator

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data"


def test_params_are_validated():
    with pytest.raises(ConfigError, match="unknown key"):
        make_navigator("metric", RobotSpec(), {"nope": 1}, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="goal_tolerance"):
        make_navigator("metric", RobotSpec(), {"goal_tolerance": -1.0}, np.random.default_rng(0))


def test_global_start_localizes_then_arrives(scenario_dir, good_yaml):
    _, write = scenario_dir
    text = good_yaml.replace("start: {place: a, theta: 0.0}", "start: {place: a, theta: 0.0, known: false}")
    sc = load_scenario(write(text))
    assert sc.start_hint.pose is None
    trial = run_trial(sc, 1)
    assert trial.records[0]["success"], trial.records[0]


@pytest.mark.realdata
@pytest.mark.skipif(not (DATA / "hbrs-brsu-c069" / "map.yaml").exists(), reason="../shared/data absent")
def test_metric_on_the_real_hbrs_map():
    sc = load_scenario(ROOT / "examples" / "hbrs-c069" / "scenario.yaml")
    res = run_scenario(sc, workers=2)
    s = res.summary()
    assert s["tasks"] >= 20
    assert s["success_rate"] >= 0.95, s
    assert s["collisions"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("world", ["office-loop", "office-comb", "office-open"])
def test_metric_on_each_bundled_world(world):
    """The baseline on the exact world map: >= 95 % of >= 20 trial-tasks, no collisions."""
    from toponav.sim.worlds import world_path

    sc = load_scenario(world_path(world) / "scenario.yaml").with_overrides(trials=4)
    res = run_scenario(sc, workers=1)
    s = res.summary()
    assert s["tasks"] >= 20
    assert s["success_rate"] >= 0.95, s
    assert s["collisions"] == 0


def test_stuck_watchdog():
    from toponav.navigation.base import StuckWatchdog

    w = StuckWatchdog(timeout_s=2.0)
    assert not w.stuck(0.0, [0.0, 0.0])
    assert not w.stuck(1.9, [0.1, 0.0])  # within 0.25 m: the clock keeps running
    assert w.stuck(2.1, [0.2, 0.0]) and w.reason().startswith("stuck:")
    assert not w.stuck(2.2, [0.6, 0.0])  # moving on resets it
    w.reset()
    assert not w.stuck(10.0, [0.6, 0.0])
