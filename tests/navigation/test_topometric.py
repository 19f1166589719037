"""The ``topometric`` navigator: configuration, the topometric map, a closed loop on a plan prior."""

from pathlib import Path

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import RobotSpec
from toponav.eval.runner import run_trial
from toponav.eval.scenario import load_scenario
from toponav.navigation import NAVIGATORS, Goal, StartHint, TopometricConfig, make_navigator
from toponav.navigation.topometric import load_or_build_topomap
from toponav.planning.exits import ExitConfig
from toponav.sim.worlds import world_path

SCENARIO = """\
name: loop-on-plan
world: {{map: {world}}}
prior: {{kind: floorplan, map: {plan}{topomap}}}
places:
  lobby: {{prior: [23.5, 3.0], world: [23.5, 3.0]}}
  corridor-southeast: {{prior: [37.0, 7.0], world: [37.0, 7.0]}}
  office-101: {{prior: [29.95, 3.0], world: [29.95, 3.0]}}
start: {{place: lobby, theta: 0.0}}
tasks: [corridor-southeast, office-101]
method: topometric
robot:
  radius: 0.25
  max_speed: 0.6
  lidar: {{beams: 360, fov_deg: 270, max_range: 10.0}}
trials: 1
limits: {{time_per_task_s: 120}}
success_radius: 0.5
"""


def _scenario(tmp_path: Path, topomap: str = "") -> Path:
    d = world_path("office-loop")
    p = tmp_path / "scenario.yaml"
    p.write_text(SCENARIO.format(world=d / "world.yaml", plan=d / "plan.yaml", topomap=topomap))
    return p


def test_registered_for_floor_plans():
    assert NAVIGATORS.get("topometric").priors == ("floorplan",)


def test_config_is_validated():
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="unknown key"):
        make_navigator("topometric", RobotSpec(), {"nope": 1}, rng)
    with pytest.raises(ConfigError, match="node_radius"):
        make_navigator("topometric", RobotSpec(), {"node_radius": 0.0}, rng)
    with pytest.raises(ConfigError, match="evidence_scans"):
        TopometricConfig(evidence_scans=0)
    cfg = TopometricConfig(exits={"min_width": 0.9})
    assert cfg.exits == ExitConfig(min_width=0.9)
    with pytest.raises(ConfigError, match="exits"):
        TopometricConfig(exits={"bogus": 1})
    # The paper's parameters are the defaults.
    assert TopometricConfig().node_radius == 3.5 and TopometricConfig().guide_spacing == 1.0


def test_needs_a_known_start(tmp_path):
    sc = load_scenario(_scenario(tmp_path))
    nav = make_navigator("topometric", sc.robot, None, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="start pose"):
        nav.reset(sc.prior, StartHint(pose=None), Goal(sc.prior.place("office-101"), "office-101"))


def test_closed_loop_on_the_plan_of_a_bundled_world(tmp_path):
    """Two tasks on office-loop, the plan (no furniture) as the prior, the furnished world as truth."""
    sc = load_scenario(_scenario(tmp_path))
    trial = run_trial(sc, 0)
    assert [r["success"] for r in trial.records] == [True, True], trial.records
    assert all(r["collisions"] == 0 for r in trial.records)
    figs = trial.records[0]["method"]
    assert figs["matches"] > 0 and figs["exit_steps"] > figs["guide_steps"]
    err = np.hypot(*(trial.truth[:, :2] - trial.estimate[:, :2]).T)
    assert np.nanmax(err) < 0.5


def test_topomap_from_the_plan_or_from_a_file(tmp_path):
    sc = load_scenario(_scenario(tmp_path))
    cfg = TopometricConfig()
    built = load_or_build_topomap(sc.prior, sc.robot, cfg)
    assert {"lobby", "corridor-southeast", "office-101"} <= set(built.places)
    assert all(n.radius == 3.5 for n in built.nodes)
    path = tmp_path / "loop.json"
    built.save(path)
    sc2 = load_scenario(_scenario(tmp_path, topomap=f", topomap: {path}"))
    assert sc2.prior.extras["topomap_path"] == path
    loaded = load_or_build_topomap(sc2.prior, sc2.robot, cfg)
    assert loaded == built
    # The hybrid state after reset: the start node, and the start pose relative to it.
    nav = make_navigator("topometric", sc2.robot, None, np.random.default_rng(0))
    nav.reset(sc2.prior, sc2.start_hint, Goal(sc2.prior.place("office-101"), "office-101"))
    node, rel = nav.hybrid_state()
    assert node == loaded.place("lobby")
    assert np.hypot(*rel[:2]) < 0.5


def test_the_hybrid_state_says_tracking_and_notices_a_wrong_pose(tmp_path):
    """The same states as MCL: ``tracking`` on the way, not ``tracking`` soon after the hybrid
    state is moved 3 m off (the scan no longer fits the plan there), and back once the keyframes
    matched over the plan have put the estimate right."""
    from toponav.eval.runner import World, spawn_rngs
    from toponav.sim.simulator import Simulator

    sc = load_scenario(_scenario(tmp_path))
    sim_rng, nav_rng = spawn_rngs(0, 2)
    sim = Simulator(World(sc.world), sc.robot, sc.start_world, sim_rng, dt=sc.dt, people=sc.people)
    nav = make_navigator("topometric", sc.robot, None, nav_rng)
    nav.reset(sc.prior, sc.start_hint, sc.goal(sc.tasks[0]))
    states = []
    for _ in range(150):
        sim.step(nav.step(sim.observe()))
        states.append(nav.localizer_state())
    assert states.count("tracking") > 0.7 * len(states)
    nav._T_map_odom = nav._T_map_odom + np.array([0.0, 3.0, 0.0])  # the belief carried 3 m
    after = []
    for _ in range(100):
        sim.step(nav.step(sim.observe()))
        after.append(nav.localizer_state())
    assert {"uncertain", "lost"} & set(after[:10]), after  # noticed within a second
    # ... and, not tracking, the keyframes matched over the plan put the estimate back
    assert nav.figures()["unsure_fixes"] >= 1 and after[-1] == "tracking"
    assert np.hypot(*(nav.estimate()[:2] - sim.truth[:2])) < 0.3


def test_global_matching_over_the_plan_puts_a_shifted_estimate_back(tmp_path):
    """The recovery after a failure and the check on arrival: keyframes of the last metres matched
    over the whole plan move an estimate that is 1.5 m off back to the robot."""
    from toponav.eval.runner import World, spawn_rngs
    from toponav.sim.simulator import Simulator

    sc = load_scenario(_scenario(tmp_path))
    sim_rng, nav_rng = spawn_rngs(0, 2)
    sim = Simulator(World(sc.world), sc.robot, sc.start_world, sim_rng, dt=sc.dt, people=sc.people)
    nav = make_navigator("topometric", sc.robot, None, nav_rng)
    nav.reset(sc.prior, sc.start_hint, sc.goal(sc.tasks[0]))
    for _ in range(300):  # 30 s: past the lobby's look-alike stretch of corridor
        sim.step(nav.step(sim.observe()))
    assert len(nav._keyframes) >= 2
    obs = sim.observe()
    truth = sim.truth
    nav._T_map_odom = nav._T_map_odom + np.array([1.5, 0.0, 0.0])
    assert nav._global_relocalize(np.asarray(obs.odom, dtype=float))
    assert np.hypot(*(nav.estimate()[:2] - truth[:2])) < 0.3
    assert not nav._global_relocalize(np.asarray(obs.odom, dtype=float))  # now where the plan says
