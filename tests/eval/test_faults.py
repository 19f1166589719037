"""Faults in simulation: the robot carried away mid-task (``faults.kidnap``)."""

import numpy as np
import pytest

from toponav.core.errors import ScenarioError
from toponav.eval.runner import kidnap_figures, run_trial
from toponav.eval.scenario import load_scenario

KIDNAP = "faults: {kidnap: {at_s: 8.0, to: [3.0, 6.0, 1.0]}}\n"


def test_kidnap_figures_on_hand_made_steps():
    t = np.arange(1, 11) * 1.0
    err = np.array([0.1, 0.1, 4.0, 4.0, 3.0, 0.3, 0.9, 0.2, 0.1, 0.1])
    lost = np.array([0, 0, 0, 1, 1, 1, 0, 0, 0, 0], dtype=bool)
    coll = np.zeros(10, dtype=bool)
    coll[4] = True
    f = kidnap_figures(t, err, lost, coll, k0=2, at_s=3.0)
    assert f["noticed_after_s"] == pytest.approx(1.0)  # lost first at t = 4
    assert f["relocalized_after_s"] == pytest.approx(5.0)  # within 0.5 m for good from t = 8
    assert f["collisions_while_lost"] == 1
    never = kidnap_figures(t, np.full(10, 2.0), np.zeros(10, bool), coll, k0=2, at_s=3.0)
    assert never["noticed_after_s"] is None and never["relocalized_after_s"] is None


def test_kidnap_to_an_unknown_place_is_one_clear_error(scenario_dir, good_yaml):
    _, write = scenario_dir
    p = write(good_yaml + "faults: {kidnap: {at_s: 5.0, to: attic}}\n")
    with pytest.raises(ScenarioError, match="faults.kidnap.to: unknown place 'attic'"):
        load_scenario(p)


def test_metric_notices_a_kidnapping_and_finds_itself_again(scenario_dir, good_yaml):
    """Carried 4 m at 8 s, unseen by the odometry: the navigator says it is lost within 5 s,
    stops driving on the wrong pose (no collision), finds itself and still reaches both goals."""
    _, write = scenario_dir
    sc = load_scenario(write(good_yaml + KIDNAP))
    trial = run_trial(sc, 0)
    k = trial.kidnap
    assert k is not None and k["task"] == 0
    assert k["noticed_after_s"] is not None and k["noticed_after_s"] <= 5.0
    assert k["relocalized_after_s"] is not None and k["relocalized_after_s"] <= 20.0
    assert k["collisions_while_lost"] == 0
    assert all(r["success"] for r in trial.records), trial.records
    assert trial.records[0]["kidnap"] == k
