"""The place-graph method in closed loop on a short teach run in the box world."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.types import CameraSpec, NavState, RobotSpec
from toponav.eval.metrics import distances_to_polyline
from toponav.navigation import Goal, Prior, StartHint, make_navigator
from toponav.sim.simulator import Simulator

ROBOT = RobotSpec(camera=CameraSpec())


def drive(world, run, start_place, goal, *, offset=(0.0, 0.0, 0.0), params=None, blackout=None, max_s=120.0):
    """Run the navigator from a taught place (plus an offset) to ``goal``; the states and true poses per step."""
    places = run.meta["places_world"]
    k0 = next(e.frame for e in run.places() if e.value == start_place)
    start = run.truth[k0] + np.asarray(offset)
    sim = Simulator(world, ROBOT, start, np.random.default_rng(5), image_every=2, camera_blackout=blackout)
    nav = make_navigator("place-graph", ROBOT, params or {}, np.random.default_rng(0))
    nav.reset(Prior("teach", extras={"teach_runs": [run]}), StartHint(None, place=start_place), Goal(np.zeros(2), goal))
    states, poses = [], []
    while sim.t < max_s and not nav.status.done:
        sim.step(nav.step(sim.observe()))
        states.append(nav.status.state)
        poses.append(sim.truth)
    final = float(np.hypot(*(sim.truth[:2] - np.asarray(places[goal]))))
    return nav, np.array(poses), states, final, sim


@pytest.mark.slow
def test_recovers_from_a_one_metre_lateral_offset(teach_world, short_teach_run):
    nav, poses, _, final, sim = drive(teach_world, short_teach_run, "door", "desk", offset=(0.0, -1.0, 0.0))
    assert nav.status.state is NavState.SUCCEEDED and final < 0.5 and sim.collision_count == 0
    # Pulled back onto the taught path: within 0.35 m once 4 m along, within 0.15 m at the end.
    seg = short_teach_run.segments()[0]
    taught = short_teach_run.truth[seg.first : seg.last + 1, :2]
    along = poses[:, 0] > short_teach_run.truth[seg.first, 0] + 4.0
    assert distances_to_polyline(poses[along, :2], taught).max() < 0.35
    assert distances_to_polyline(poses[-1:, :2], taught)[0] < 0.15


@pytest.mark.slow
def test_lost_on_a_blacked_out_camera_then_recovers(teach_world, short_teach_run):
    nav, _, states, final, _ = drive(teach_world, short_teach_run, "door", "desk", blackout=(4.0, 9.0))
    lost_at = [k for k, s in enumerate(states) if s is NavState.LOST]
    assert lost_at and 4.0 <= (lost_at[0] + 1) * 0.1 <= 5.0  # noticed within a second of the blackout
    assert nav.status.state is NavState.SUCCEEDED and final < 0.5
    assert nav.figures()["lost_events"] >= 1 and nav.figures()["recoveries"] >= 1


def test_a_camera_that_stays_black_fails_the_task(teach_world, short_teach_run):
    nav, _, _, _, _ = drive(
        teach_world, short_teach_run, "door", "desk", blackout=(1.0, 1e9), params={"lost_timeout_s": 5.0}
    )
    assert nav.status.state is NavState.FAILED and nav.status.reason.startswith("lost")


@pytest.mark.slow
def test_goes_back_along_the_taught_route(teach_world, short_teach_run):
    nav, _, _, final, sim = drive(teach_world, short_teach_run, "shelf", "door", max_s=200.0)
    assert nav.status.state is NavState.SUCCEEDED and final < 0.5 and sim.collision_count == 0


def test_unknown_names_and_missing_camera(short_teach_run):
    nav = make_navigator("place-graph", ROBOT, {}, np.random.default_rng(0))
    prior = Prior("teach", extras={"teach_runs": [short_teach_run]})
    with pytest.raises(UnknownPlace, match="taught: desk, door, shelf"):
        nav.reset(prior, StartHint(None, place="door"), Goal(np.zeros(2), "kitchen"))
    with pytest.raises(ConfigError, match="needs a camera"):
        make_navigator("place-graph", RobotSpec(), {}, np.random.default_rng(0))
