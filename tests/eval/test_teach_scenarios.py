"""Teach priors in scenario files, the camera rate and blackout faults, deviation metrics."""

import numpy as np
import pytest

from toponav.core.errors import ScenarioError
from toponav.eval.metrics import distances_to_polyline, teach_figures
from toponav.eval.runner import run_trial
from toponav.eval.scenario import load_scenario
from toponav.io.teach_run import save_teach_run

TEACH = """
name: box-teach
world: {{map: world.yaml}}
prior: {prior}
places:
  door: {{world: [1.5, 3.0]}}
  desk: {{world: [8.0, 3.0]}}
start: {{place: door, theta: 0.0}}
tasks: [desk]
method: place-graph
robot: {{radius: 0.25, camera: {{every: 3}}}}
trials: 1
limits: {{time_per_task_s: 60}}
success_radius: 0.5
{extra}
"""


def test_teach_run_folder_prior_gives_places_from_name_events(scenario_dir, short_teach_run):
    folder, write = scenario_dir
    save_teach_run(short_teach_run, folder / "run")
    sc = load_scenario(write(TEACH.format(prior="{kind: teach, run: run}", extra="")))
    assert sc.prior.kind == "teach" and len(sc.prior.extras["teach_runs"]) == 1
    # shelf was named while teaching but is not listed: it comes from the run (truth at its frame).
    assert set(sc.places) == {"door", "desk", "shelf"}
    shelf = next(e for e in short_teach_run.places() if e.value == "shelf")
    assert np.allclose(sc.places["shelf"].world, short_teach_run.truth[shelf.frame, :2])
    assert np.allclose(
        sc.places["desk"].prior,
        short_teach_run.odom[next(e.frame for e in short_teach_run.places() if e.value == "desk"), :2],
    )
    assert sc.image_every == 3 and sc.camera_blackout is None


@pytest.mark.slow
def test_on_the_fly_teach_route_and_blackout_fault(scenario_dir):
    _, write = scenario_dir
    text = TEACH.format(
        prior="{kind: teach, route: [door, desk], lighting: dim, seed: 1}",
        extra="faults: {camera_blackout: {at_s: 1.0, duration_s: 2.0}}",
    )
    sc = load_scenario(write(text))
    run = sc.teach_runs[0]
    assert [e.value for e in run.places()] == ["door", "desk"] and run.meta["lighting"] == "dim"
    assert sc.camera_blackout == (1.0, 3.0)
    # A short trial: the navigator is LOST while the camera is black, the record says so.
    res = run_trial(sc.with_overrides(params={"lost_timeout_s": 30.0}), 0)
    rec = res.records[0]
    assert rec["method"]["lost_events"] >= 1
    assert "teach" in rec and rec["teach"]["segments"][0]["max_m"] >= rec["teach"]["segments"][0]["mean_m"]
    assert np.any(res.traces["lost"] > 0)


@pytest.mark.parametrize(
    "prior, extra, message",
    [
        ("{kind: teach}", "", "either run .* or route"),
        ("{kind: teach, run: nowhere}", "", "prior.run: .*nowhere: no such teach-run folder"),
        ("{kind: teach, route: [door, attic]}", "", "place 'attic' needs places.attic.world"),
        ("{kind: teach, route: [door, desk], lighting: noon}", "", "unknown lighting 'noon'"),
        (
            "{kind: teach, route: [door, desk]}",
            "faults: {camera_blackout: {at_s: 1.0, duration_s: 0}}",
            "faults.camera_blackout.duration_s",
        ),
    ],
)
def test_bad_teach_priors(scenario_dir, prior, extra, message):
    _, write = scenario_dir
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(write(TEACH.format(prior=prior, extra=extra)))
    assert "\n" not in str(info.value)


def test_teach_figures_per_leg_and_whole_tour(short_teach_run):
    run = short_teach_run
    path = run.truth[:, :2]
    truth = np.column_stack([path[:50] + [0.0, 0.1], np.zeros(50)])
    whole = teach_figures([run], truth, {})
    assert whole["segments"][0]["max_m"] == pytest.approx(0.1, abs=0.02)
    legs = {
        "teach_run": np.zeros(50),
        "edge_first": np.zeros(50),
        "edge_last": np.full(50, 10.0),
        "leg": np.r_[np.zeros(25), np.ones(25)],
    }
    per = teach_figures([run], truth, legs)
    assert [s["leg"] for s in per["segments"]] == [0, 1]
    assert per["segments"][1]["max_m"] > per["segments"][0]["max_m"]  # leg 1 is measured against frames 0..10 only
    assert distances_to_polyline(np.array([[0.0, 1.0]]), np.array([[-1.0, 0.0], [1.0, 0.0]]))[0] == pytest.approx(1.0)
