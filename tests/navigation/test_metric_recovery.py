"""The metric baseline where real maps broke it: self-similar corridors, a wrong start estimate,
furniture the map lacks on the planned path, and a gap barely wider than the robot."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toponav.eval.runner import run_trial
from toponav.eval.scenario import load_scenario
from toponav.io.ros_map import save_ros_map
from toponav.maps.grid import OccupancyGrid

RES = 0.05


def _save(occ: np.ndarray, path: Path) -> str:
    save_ros_map(OccupancyGrid.from_masks(occ, RES, (0.0, 0.0, 0.0)), path)
    return path.name


def _cells(m: float) -> int:
    return int(round(m / RES))


def _scenario(tmp: Path, world: str, prior: str, places: dict, start: str, tasks: list[str], extra: str = "") -> Path:
    lines = [
        "name: recovery",
        f"world: {{map: {world}}}",
        f"prior: {{kind: grid, map: {prior}}}",
        "places:",
    ]
    for name, (pp, pw) in places.items():
        lines.append(f"  {name}: {{prior: [{pp[0]}, {pp[1]}], world: [{pw[0]}, {pw[1]}]}}")
    lines += [
        start,
        f"tasks: [{', '.join(tasks)}]",
        "method: metric",
        "robot: {radius: 0.25, max_speed: 0.6}",
        "trials: 1",
        "limits: {time_per_task_s: 150}",
        "success_radius: 0.4",
        extra,
    ]
    p = tmp / "scenario.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def niche_corridor(length=30.0, width=2.0, depth=0.6) -> tuple[np.ndarray, float]:
    """A long corridor whose walls are the same everywhere but for a door niche every 5 m."""
    rows, cols = _cells(width + 2 * depth + 0.4), _cells(length + 0.4)
    occ = np.ones((rows, cols), dtype=bool)
    r0, r1 = _cells(depth + 0.2), _cells(depth + 0.2 + width)
    occ[r0:r1, 4:-4] = False
    for i, x in enumerate(np.arange(4.0, length - 2.0, 5.0)):
        c0, c1 = _cells(x), _cells(x + 1.0)
        if i % 2:
            occ[r1 : r1 + _cells(depth), c0:c1] = False
        else:
            occ[r0 - _cells(depth) : r0, c0:c1] = False
    return occ, depth + 0.2 + width / 2


@pytest.mark.parametrize("seed", [0, 1])
def test_mcl_stays_within_0_3_m_along_a_self_similar_corridor(tmp_path, seed):
    """A 30 m corridor, default odometry noise: the estimate never strays 0.3 m from the truth.
    (With AMCL's ``1 + sum pz**3`` weighting it strayed 0.5 m on seed 0: the cloud spreads along
    the corridor faster than the niches pull it back.)"""
    occ, y = niche_corridor()
    name = _save(occ, tmp_path / "corridor.yaml")
    sc = load_scenario(
        _scenario(tmp_path, name, name, {"a": ((1.5, y), (1.5, y)), "b": ((28.5, y), (28.5, y))},
                  "start: {place: a, theta: 0.0}", ["b"])  # fmt: skip
    )
    rec = run_trial(sc, seed).records[0]
    assert rec["success"], rec
    assert rec["localization_error_max_m"] <= 0.3, rec


def two_way_world(gap: float | None) -> np.ndarray:
    """A 16 x 7 m room around a central block: a 2 m corridor below it and one above.
    ``gap`` set: a box in the lower corridor leaves only that much room [m] beside the block."""
    occ = np.zeros((_cells(7.0), _cells(16.0)), dtype=bool)
    occ[:4, :] = occ[-4:, :] = occ[:, :4] = occ[:, -4:] = True
    occ[_cells(2.0) : _cells(5.0), _cells(3.0) : _cells(13.0)] = True
    if gap is not None:
        occ[:_cells(2.0 - gap), _cells(7.5) : _cells(8.5)] = True
    return occ


def test_gap_barely_wider_than_the_robot_is_not_where_it_gets_stuck(tmp_path):
    """A box leaves 0.55 m (robot 0.5 m) in the short way; a 2 m corridor goes round. The robot
    gets there without touching anything: the planner prefers the wide way, or the robot backs
    out of the gap, marks it and takes the other."""
    occ = two_way_world(gap=0.55)
    name = _save(occ, tmp_path / "world.yaml")
    places = {"a": ((1.5, 1.0), (1.5, 1.0)), "b": ((14.5, 1.0), (14.5, 1.0))}
    sc = load_scenario(_scenario(tmp_path, name, name, places, "start: {place: a, theta: 0.0}", ["b", "a"]))
    trial = run_trial(sc, 0)
    for rec in trial.records:
        assert rec["success"], rec
        assert rec["collisions"] == 0
    # It went round: the gap (x in [7.5, 8.5], below the block) was not driven through.
    below = (trial.truth[:, 1] < 2.0) & (trial.truth[:, 0] > 7.4) & (trial.truth[:, 0] < 8.6)
    assert not below.any()


def test_furniture_on_the_planned_path_is_driven_round(tmp_path):
    """The map lacks a 1 x 1 m box standing on the straight line between two places."""
    prior = two_way_world(gap=None)
    world = prior.copy()
    world[_cells(0.5) : _cells(1.5), _cells(7.5) : _cells(8.5)] = True
    pn = _save(prior, tmp_path / "prior.yaml")
    wn = _save(world, tmp_path / "world.yaml")
    places = {"a": ((1.5, 1.0), (1.5, 1.0)), "b": ((14.5, 1.0), (14.5, 1.0))}
    sc = load_scenario(_scenario(tmp_path, wn, pn, places, "start: {place: a, theta: 0.0}", ["b", "a"]))
    trial = run_trial(sc, 0)
    for rec in trial.records:
        assert rec["success"], rec
        assert rec["collisions"] == 0


def test_a_start_estimate_3_m_off_is_recovered_not_no_route(scenario_dir):
    """The robot is told it starts 3 m from where it is. The filter notices that the scans do
    not fit, re-localizes, and the robot reaches its goals (no ``no_route``)."""
    tmp_path, _ = scenario_dir  # the box world of tests/conftest.py as world.yaml
    name = "world.yaml"
    places = {"b": ((10.0, 6.5), (10.0, 6.5)), "c": ((3.0, 6.0), (3.0, 6.0))}
    start = "start: {world: [1.5, 1.5, 0.0], prior: [4.5, 1.5, 0.0]}"
    sc = load_scenario(_scenario(tmp_path, name, name, places, start, ["b", "c"]))
    trial = run_trial(sc, 0)
    for rec in trial.records:
        assert rec["success"], rec
        assert rec["collisions"] == 0
    assert trial.records[0]["method"]["relocalizations"] >= 1
