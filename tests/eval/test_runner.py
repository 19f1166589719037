import json
from dataclasses import dataclass

import numpy as np
import pytest

from toponav.core.types import Command, NavStatus
from toponav.eval.report import write_report, write_results_json
from toponav.eval.runner import run_scenario, run_trial
from toponav.eval.scenario import load_scenario
from toponav.navigation import NAVIGATORS, Navigator, register_navigator


@dataclass(frozen=True)
class _RamConfig:
    speed: float = 0.5


if "test-ram" not in NAVIGATORS:

    @register_navigator("test-ram")
    class _Ram(Navigator):
        """Drives straight ahead whatever it sees: it must hit the wall."""

        Config = _RamConfig

        def reset(self, prior, start, goal):
            self._status = NavStatus.running()

        def set_goal(self, goal):
            self._status = NavStatus.running()

        def step(self, obs):
            return Command(self.config.speed, 0.0)


if "test-dead-reckoning" not in NAVIGATORS:

    @register_navigator("test-dead-reckoning")
    class _DeadReckoning(Navigator):
        """Drives a gentle arc; its estimate is the start pose composed with the odometry."""

        Config = _RamConfig

        def reset(self, prior, start, goal):
            self._status = NavStatus.running()
            self._start = np.asarray(start.pose, dtype=np.float64)
            self._o0 = None
            self._est = None

        def set_goal(self, goal):
            self._status = NavStatus.running()

        def step(self, obs):
            from toponav.core.se2 import compose, relative

            if self._o0 is None:
                self._o0 = np.asarray(obs.odom, dtype=np.float64).copy()
            self._est = compose(self._start, relative(self._o0, np.asarray(obs.odom, dtype=np.float64)))
            return Command(0.4, 0.3)

        def estimate(self):
            return None if self._est is None else self._est.copy()


@pytest.fixture
def box_scenario(scenario_dir, good_yaml):
    _, write = scenario_dir
    return load_scenario(write(good_yaml))


def test_metric_closes_the_loop_on_the_box_world(box_scenario):
    trial = run_trial(box_scenario, 0)
    assert [r["success"] for r in trial.records] == [True, True], trial.records
    for r in trial.records:
        assert r["collisions"] == 0
        assert r["final_distance_m"] <= box_scenario.success_radius
        assert r["path_length_m"] >= r["straight_line_m"] - box_scenario.success_radius
        assert r["localization_error_mean_m"] < 0.3
    assert trial.truth.shape == trial.estimate.shape and len(trial.truth) == len(trial.task_index)
    assert trial.snapshots and trial.snapshots[0].particles.shape[1] == 3


def test_same_seed_gives_identical_results_json(box_scenario, tmp_path):
    sc = box_scenario.with_overrides(trials=2)
    a = run_scenario(sc, workers=1)
    b = run_scenario(sc, workers=2)
    write_results_json(a, tmp_path / "a.json")
    write_results_json(b, tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    c = run_scenario(sc.with_overrides(seed=5, trials=1), workers=1)
    assert c.records[0]["path_length_m"] != a.records[0]["path_length_m"]


def test_collision_fails_the_task(box_scenario):
    sc = box_scenario.with_overrides(method="test-ram", trials=1)
    trial = run_trial(sc, 0)
    first = trial.records[0]
    assert not first["success"] and first["reason"] == "collision" and first["collisions"] == 1
    # The robot never overlaps a wall: its clearance stays positive along the whole path.
    from toponav.sim.world import World

    clear = World(sc.world).clearance(trial.truth[:, :2])
    assert np.all(clear >= sc.robot.radius - 1e-9)


def test_report_files(box_scenario, tmp_path):
    sc = box_scenario.with_overrides(trials=1)
    res = run_scenario(sc, workers=1)
    out = write_report(res, tmp_path / "rep")
    doc = json.loads((out / "results.json").read_text())
    assert doc["summary"]["tasks"] == 2 and len(doc["records"]) == 2
    assert set(doc["summary"]) >= {"success_rate", "tasks", "succeeded", "failures_by_reason"}
    assert (out / "trajectory_seed0.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "trajectory_seed0.png" in md and "| a -> b |" in md


def test_truth_and_estimate_are_paired_at_the_observation(scenario_dir, good_yaml):
    """With exact odometry, a dead-reckoning estimate equals the pose its observation was taken at."""
    _, write = scenario_dir
    text = good_yaml.replace("method: metric", "method: test-dead-reckoning").replace(
        "robot: {radius: 0.2,", "robot: {odom_noise: [0, 0, 0, 0], radius: 0.2,"
    ).replace("time_per_task_s: 120", "time_per_task_s: 3")
    sc = load_scenario(write(text)).with_overrides(trials=1)
    trial = run_trial(sc, 0)
    np.testing.assert_allclose(trial.truth[0], sc.start_world, atol=1e-12)
    assert np.hypot(*np.diff(trial.truth[:, :2], axis=0).T).max() > 0.03  # the robot moves 4 cm a step
    np.testing.assert_allclose(trial.estimate, trial.truth, atol=1e-9)
    assert trial.records[0]["localization_error_max_m"] < 1e-9
