"""The ``sketch`` method end to end, on a synthesised sketch of a bundled world."""

import numpy as np
import pytest
import yaml

from toponav.core.errors import ConfigError, ScenarioError
from toponav.core.types import RobotSpec
from toponav.eval.runner import run_trial
from toponav.eval.scenario import load_scenario
from toponav.eval.sketch_bench import true_scales
from toponav.io.ros_map import load_ros_map
from toponav.maps.sketch import dominant_direction
from toponav.navigation import NAVIGATORS
from toponav.navigation.base import Goal, Prior, StartHint
from toponav.navigation.sketch import SketchConfig, SketchNavigator
from toponav.sim.sketch_synth import synthesize_sketch, write_sketch_scenario
from toponav.sim.worlds import world_path

ROBOT = {"radius": 0.25, "max_speed": 0.5, "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0}}


@pytest.fixture(scope="module")
def office_sketch(tmp_path_factory):
    d = world_path("office-loop")
    world = load_ros_map(d / "world.yaml")
    sk = synthesize_sketch(world, "fair", 3, walls=load_ros_map(d / "plan.yaml"))
    return d, sk, tmp_path_factory.mktemp("sketch")


def test_sketch_is_registered_for_sketch_priors():
    assert NAVIGATORS.get("sketch") is SketchNavigator
    assert SketchNavigator.priors == ("sketch",)


def test_sketch_reaches_a_room_on_a_fair_sketch(office_sketch):
    d, sk, out = office_sketch
    places = {"lobby": (23.5, 3.0), "storage-1": (17.8, 3.0), "meeting-b": (13.45, 4.6)}
    path = write_sketch_scenario(
        out / "run",
        sk,
        world_yaml=d / "world.yaml",
        places=places,
        start="lobby",
        tasks=["meeting-b"],
        trials=1,
        extra={"robot": ROBOT, "limits": {"time_per_task_s": 120}, "success_radius": 1.0},
    )
    sc = load_scenario(path)
    res = run_trial(sc, 0)
    rec = res.records[0]
    assert rec["success"], rec
    assert rec["collisions"] == 0
    # The per-step scale estimates come back as traces, one value per step, and stay plausible.
    a, b = res.traces["scale_a"], res.traces["scale_b"]
    assert len(a) == len(res.truth) and np.all(np.isfinite(a[1:]))
    # Each estimated scale against the true scale along the same axis (the navigator's axes follow
    # the sketch's dominant direction), once the robot has driven 5 m. This route runs along the
    # first axis (10 m of it, 7 m along the second): that scale must be right (a swap of the axes
    # fails); the second, driven along in short legs, only plausible.
    phi = dominant_direction(sk.grid)
    est = np.stack([a, b], 1)
    true = true_scales(sk, res.truth[:, :2], phi)
    step = np.diff(res.truth[:, :2], axis=0)
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*step.T))])
    along = np.abs(step @ np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])).sum(axis=0)
    i = int(np.argmax(along))
    assert along[i] > along[1 - i]
    keep = travelled >= 5.0
    err = np.median(np.abs(est[keep, i] / true[keep, i] - 1.0))
    swapped = np.median(np.abs(est[keep, i] / true[keep, 1 - i] - 1.0))
    assert err < 0.10 and err < swapped, (err, swapped)
    assert np.median(np.abs(est[keep, 1 - i] / true[keep, 1 - i] - 1.0)) < 0.5


def test_sketch_needs_a_known_start(office_sketch):
    _, sk, _ = office_sketch
    nav = SketchNavigator(RobotSpec(), SketchConfig(), np.random.default_rng(0))
    with pytest.raises(ConfigError, match="start pose"):
        nav.reset(Prior("sketch", sk.grid), StartHint(None), Goal(np.array([5.0, 5.0])))


def test_sketch_config_validation():
    with pytest.raises(ConfigError):
        SketchConfig(rho=0)
    with pytest.raises(ConfigError):
        SketchConfig(max_speed=-1)


def test_goal_the_sketch_does_not_connect_is_one_clear_error(office_sketch, tmp_path):
    d, sk, _ = office_sketch
    places = {"lobby": (23.5, 3.0), "meeting-b": (13.45, 4.6)}
    path = write_sketch_scenario(
        tmp_path / "s", sk, world_yaml=d / "world.yaml", places=places, start="lobby", tasks=["meeting-b"], trials=1
    )
    # Move the goal's sketch position outside the drawing (onto the paper around it).
    doc = yaml.safe_load(path.read_text())
    doc["places"]["meeting-b"]["prior"] = [0.2, 0.2]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert "tasks[0]" in msg and "meeting-b" in msg and "\n" not in msg
    doc["places"]["meeting-b"]["prior"] = doc["places"]["lobby"]["prior"]
    doc["start"]["prior"] = [0.2, 0.2, 0.0]
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ScenarioError, match="start.prior"):
        load_scenario(path)


@pytest.mark.slow
def test_a_start_estimate_3_m_off_on_a_sketch_is_recovered_not_no_route(office_sketch, tmp_path):
    """The robot is told it starts 3 m from where it is on the drawing. The sketch filter alone
    would track the wrong place; the scan no longer fits there, the estimate is doubted, matched
    over the drawing at a lattice of scales and re-seeded, and the robot reaches its goal."""
    d, sk, _ = office_sketch
    places = {"lobby": (23.5, 3.0), "storage-1": (17.8, 3.0), "meeting-b": (13.45, 4.6)}
    extra = {"robot": ROBOT, "limits": {"time_per_task_s": 150}, "success_radius": 1.0}
    path = write_sketch_scenario(
        tmp_path / "s", sk, world_yaml=d / "world.yaml", places=places, start="lobby",
        tasks=["meeting-b", "lobby"], trials=1, extra=extra,
    )  # fmt: skip
    doc = yaml.safe_load(path.read_text())
    x, y, th = doc["start"]["prior"]
    doc["start"]["prior"] = [x + 3.0, y, th]
    path.write_text(yaml.safe_dump(doc))
    res = run_trial(load_scenario(path), 0)
    for rec in res.records:
        assert rec["success"], rec
        assert rec["collisions"] == 0
    assert res.records[-1]["method"]["reseeds"] >= 1  # the navigator's counts over the tour
    # Without the re-localization the same start fails a task: the test measures the mechanism.
    doc["params"] = {"relocalize": False}
    path.write_text(yaml.safe_dump(doc))
    alone = run_trial(load_scenario(path), 0)
    assert not all(rec["success"] for rec in alone.records)
