import numpy as np
import pytest

from toponav.core.errors import ScenarioError
from toponav.eval.scenario import load_scenario


def test_good_scenario_loads(scenario_dir, good_yaml):
    _, write = scenario_dir
    sc = load_scenario(write(good_yaml))
    assert sc.name == "box" and sc.tasks == ("b", "c") and tuple(sc.seeds) == (0, 1)
    assert sc.same_frame and sc.prior.grid is sc.world
    np.testing.assert_allclose(sc.start_world, [1.5, 1.5, 0.0])
    assert sc.robot.lidar.beams == 180 and sc.robot.radius == 0.2
    assert sc.goal("b").name == "b"
    o = sc.with_overrides(trials=3, seed=10)
    assert tuple(o.seeds) == (10, 11, 12)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("tasks: [b, c]\n", ""), r"tasks: required field is missing"),
        (lambda s: s.replace("radius: 0.2", "radius: -1"), r"robot\.radius: .*greater than 0"),
        (lambda s: s.replace("trials: 2", "trials: 2\ntrails: 3"), r"trails: unknown field"),
        (lambda s: s.replace("tasks: [b, c]", "tasks: [b, zz]"), r"tasks\[1\]: unknown place 'zz'"),
        (lambda s: s.replace("{place: a,", "{place: q,"), r"start\.place: unknown place 'q'"),
        (lambda s: s.replace("world: {map: world.yaml}", "world: {map: nope.yaml}"), r"world\.map: "),
        (lambda s: s.replace("method: metric", "method: teleport"), r"method: unknown method 'teleport'"),
        (
            lambda s: s.replace(
                "b: {prior: [10.0, 6.5], world: [10.0, 6.5]}", "b: {prior: [10.0, 6.5], world: [0.05, 0.05]}"
            ),
            r"places\.b\.world: .*not on a free",
        ),
        (lambda s: s.replace("kind: grid", "kind: napkin"), r"prior\.kind"),
        (lambda s: s.replace("kind: grid, map: world.yaml", "kind: teach"), r"prior\.kind: method 'metric' works on"),
        (lambda s: s + "params: {warp_drive: 1}\n", r"unknown key\(s\) warp_drive"),
        (lambda s: s.replace("success_radius: 0.5", "success_radius: fast"), r"success_radius"),
    ],
)
def test_bad_scenarios_give_one_clear_line(scenario_dir, good_yaml, edit, message):
    _, write = scenario_dir
    path = write(edit(good_yaml))
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    text = str(info.value)
    assert "\n" not in text and str(path) in text


def test_unreadable_files(scenario_dir, tmp_path):
    _, write = scenario_dir
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "missing.yaml")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(write("name: [unclosed\n"))
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(write("- a\n- b\n"))
