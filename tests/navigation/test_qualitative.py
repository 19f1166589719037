"""The ``qualitative`` method: loop closures on a simulated drive with a revisit, and the navigator on a short
path (with and without vision)."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError, ScenarioError, UnknownPlace
from toponav.core.types import CameraSpec, RobotSpec
from toponav.eval.qualitative_bench import CAMERA, mapping_closures
from toponav.eval.runner import run_trial
from toponav.eval.scenario import ScenarioModel, scenario_from_model
from toponav.io.ros_map import save_ros_map
from toponav.navigation import Goal, Prior, StartHint, make_navigator
from toponav.navigation.qualitative import QualitativeConfig, qualitative_map
from toponav.sim.worlds.teach_floor import teach_floor

ROUTE = ["hall-west", "hall-9", "hall-3", "hall-9"]  # east, back west, east again: a revisit of 6 m


def _doc(world_yaml, tasks, params=None, route=ROUTE, **extra):
    g = teach_floor(0)
    doc = {
        "name": "q-test",
        "world": {"map": str(world_yaml)},
        "prior": {"kind": "teach", "route": route, "seed": 0},
        "places": {n: {"world": list(g.places[n])} for n in dict.fromkeys(route)},
        "start": {"place": route[0], "theta": 0.0},
        "tasks": tasks,
        "method": "qualitative",
        "params": params or {},
        "robot": {"radius": 0.25, "camera": dict(CAMERA)},
        "limits": {"time_per_task_s": 120},
        "success_radius": 0.5,
        "trials": 1,
    }
    doc.update(extra)
    return doc


@pytest.fixture(scope="module")
def world_yaml(tmp_path_factory):
    p = tmp_path_factory.mktemp("qworld") / "world.yaml"
    save_ros_map(teach_floor(0).world, p)
    return p


@pytest.fixture(scope="module")
def scenario(world_yaml):
    doc = _doc(world_yaml, ["hall-9"])
    return scenario_from_model(ScenarioModel.model_validate(doc), world_yaml.parent / "s.yaml")


def test_closures_on_a_drive_with_a_revisit_are_all_true(scenario):
    qmap = qualitative_map(scenario.teach_runs, QualitativeConfig().map_config())
    assert 30 < len(qmap) < 80  # a node every 0.5 m or 10 deg of about 21 m
    figs = mapping_closures(qmap, QualitativeConfig().map_config().closure.exclude_recent)
    assert figs["true_closures"] >= 8
    assert figs["false_pct"] == 0.0  # not one false closure
    assert figs["missed_pct"] <= 20.0
    # every closure ties the third leg to the first, heading change within 3 deg of the truth
    tr = qmap.runs[0].truth[qmap.node_frame]
    for c in qmap.closures:
        true_dth = (tr[c.node, 2] - tr[c.match, 2] + np.pi) % (2 * np.pi) - np.pi
        assert abs(c.dtheta - true_dth) < np.radians(3.0)
    # closure edges make the graph cut across: a closure edge each way
    kinds = [e.attrs.get("kind") for e in qmap.topomap.edges]
    assert kinds.count("closure") == 2 * len({(min(c.node, c.match), max(c.node, c.match)) for c in qmap.closures})


def test_the_navigator_follows_a_short_path(scenario):
    res = run_trial(scenario, 0)
    rec = res.records[0]
    assert rec["success"], rec
    assert rec["teach"]["max_deviation_m"] <= 0.3
    # hall-west -> hall-9 is the first taught leg: the route is that leg, not the loop after it
    assert rec["method"]["route_length_m"] < 10.0
    assert rec["method"]["closure_rate"] > 0.5
    assert rec["method"]["ms_per_image"] > 0


def test_vision_off_runs_on_odometry_alone(world_yaml):
    doc = _doc(world_yaml, ["hall-9"], params={"vision": False})
    sc = scenario_from_model(ScenarioModel.model_validate(doc), world_yaml.parent / "s.yaml")
    rec = run_trial(sc, 0).records[0]
    assert rec["method"]["images"] == 0 and rec["method"]["closures"] == 0


def test_bad_setups_fail_clearly(world_yaml, scenario):
    with pytest.raises(ConfigError, match="camera"):
        make_navigator("qualitative", RobotSpec(), {}, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="unknown key"):
        make_navigator("qualitative", RobotSpec(camera=CameraSpec()), {"join": 1}, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="join_ahead"):
        make_navigator("qualitative", RobotSpec(camera=CameraSpec()), {"join_ahead": -1}, np.random.default_rng(0))
    nav = make_navigator("qualitative", scenario.robot, {}, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="teach prior"):
        nav.reset(Prior("grid"), StartHint(np.zeros(3)), Goal(np.zeros(2), "x"))
    with pytest.raises(UnknownPlace, match="kitchen"):
        nav.reset(scenario.prior, scenario.start_hint, Goal(np.zeros(2), "kitchen"))
    with pytest.raises(ScenarioError, match="params"):
        scenario_from_model(
            ScenarioModel.model_validate(_doc(world_yaml, ["hall-9"], params={"speed": 0})),
            world_yaml.parent / "s.yaml",
        )
