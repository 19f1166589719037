"""The ``image-mcl`` method in a small world: reaches a taught place from a named start and from an unknown one."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import CameraSpec, RobotSpec
from toponav.navigation import Goal, Prior, StartHint, make_navigator
from toponav.navigation.image_mcl import ImageMCLNavConfig, directed_graph

FRONT = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)
ROBOT = RobotSpec(camera=FRONT)


@pytest.fixture(scope="module")
def front_run(teach_world, teach_places):
    from toponav.sim.teacher import TeacherConfig, teach

    return teach(teach_world, ROBOT, teach_places, ["door", "desk", "shelf"], np.random.default_rng(5),
                 config=TeacherConfig(camera_every=5))  # fmt: skip


def _drive(world, run, start_hint, goal_name, seed=0, limit_s=150.0):
    from toponav.sim.simulator import Simulator

    nav = make_navigator("image-mcl", ROBOT, {}, np.random.default_rng(seed))
    nav.reset(Prior("teach", extras={"teach_runs": [run]}), start_hint, Goal(np.zeros(2), goal_name))
    sim = Simulator(world, ROBOT, run.truth[0], np.random.default_rng(seed + 1), image_every=5)
    while sim.t < limit_s and not nav.status.done:
        sim.step(nav.step(sim.observe()))
    return nav, sim


def test_reaches_the_goal_node(teach_world, teach_places, front_run):
    nav, sim = _drive(teach_world, front_run, StartHint(np.zeros(3), place="door"), "shelf")
    assert nav.status.state.value == "succeeded", nav.status
    assert float(np.hypot(*(sim.truth[:2] - teach_places["shelf"]))) < 0.6
    assert sim.collision_count == 0
    f = nav.figures()
    assert f["nodes"] >= 5 and f["nodes_reached"] >= 1 and f["route_nodes"] >= 2


def test_unknown_start_localizes_first(teach_world, teach_places, front_run):
    nav, sim = _drive(teach_world, front_run, StartHint(None), "desk", seed=3)
    assert nav.status.state.value == "succeeded", nav.status
    assert float(np.hypot(*(sim.truth[:2] - teach_places["desk"]))) < 0.6
    assert sim.collision_count == 0


def test_plans_the_taught_way(front_run):
    from toponav.navigation.image_mcl import visual_map_for

    vmap = visual_map_for(front_run, ImageMCLNavConfig().map_config())
    g = directed_graph(vmap.topomap, 3.0)
    e = vmap.topomap.edges[0]
    assert g.edge(e.source, e.target).cost == pytest.approx(e.length)
    assert g.edge(e.target, e.source).cost == pytest.approx(3.0 * e.length)
    np.testing.assert_allclose(g.edge(e.target, e.source).path, e.path[::-1])


def test_gap_centre_aims_between_the_door_posts():
    from toponav.navigation.image_mcl import gap_centre

    posts = np.array([[0.8, 0.7], [0.8, 0.65], [0.8, -0.3], [0.8, -0.35], [3.0, 0.0]])  # a door off to the left
    np.testing.assert_allclose(gap_centre(posts, np.array([1.0, 0.0])), [1.0, 0.175])
    np.testing.assert_allclose(gap_centre(posts[:2], np.array([1.0, 0.0])), [1.0, 0.0])  # one side only


def test_needs_a_camera_and_a_teach_prior(front_run):
    with pytest.raises(ConfigError, match="camera"):
        make_navigator("image-mcl", RobotSpec(), {}, np.random.default_rng(0))
    nav = make_navigator("image-mcl", ROBOT, {}, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="teach prior"):
        nav.reset(Prior("grid", extras={}), StartHint(None), Goal(np.zeros(2), "desk"))
    with pytest.raises(ConfigError, match="reach_similarity"):
        make_navigator("image-mcl", ROBOT, {"reach_similarity": 0.0}, np.random.default_rng(0))
