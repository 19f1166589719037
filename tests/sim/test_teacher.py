"""The scripted teacher: names typed near their places, repeatable, and clear errors."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.types import CameraSpec, RobotSpec
from toponav.sim.teacher import TeacherConfig, teach


def test_names_are_typed_within_0_3_m_in_route_order(short_teach_run):
    run = short_teach_run
    assert [e.value for e in run.places()] == ["door", "desk", "shelf"]
    for e in run.places():
        place = np.asarray(run.meta["places_world"][e.value])
        assert np.hypot(*(run.truth[e.frame, :2] - place)) <= 0.3
    # Frames every 2 steps (0.2 s), odometry from the simulator, so it drifts from the truth.
    assert np.allclose(np.diff(run.t), 0.2)
    assert len(run.segments()) == 2
    speeds = np.hypot(*np.diff(run.truth[:, :2], axis=0).T) / 0.2
    assert speeds.max() <= 0.46 and np.percentile(speeds, 75) > 0.2


def test_same_seed_same_run(teach_world, short_teach_run, teach_places):
    again = teach(
        teach_world, RobotSpec(camera=CameraSpec()), teach_places, ["door", "desk", "shelf"], np.random.default_rng(3)
    )
    assert np.array_equal(again.odom, short_teach_run.odom) and again.events == short_teach_run.events
    assert np.array_equal(again.images[40], short_teach_run.images[40])


def test_bad_routes(teach_world, teach_places):
    robot = RobotSpec(camera=CameraSpec())
    with pytest.raises(UnknownPlace, match="unknown place 'attic'"):
        teach(teach_world, robot, teach_places, ["door", "attic"], np.random.default_rng(0))
    with pytest.raises(ConfigError, match="twice in a row"):
        teach(teach_world, robot, teach_places, ["door", "door"], np.random.default_rng(0))
    with pytest.raises(ConfigError, match="needs a robot with a camera"):
        teach(teach_world, RobotSpec(), teach_places, ["door", "desk"], np.random.default_rng(0))
    with pytest.raises(ConfigError, match="speed"):
        TeacherConfig(speed=(0.5, 0.2))
