import json

import numpy as np
import pytest
from scipy import ndimage

from toponav.cli.main import main
from toponav.core.errors import ConfigError, ScenarioError
from toponav.eval import realmaps as rm
from toponav.eval.runner import TrialResult, run_scenario
from toponav.eval.scenario import load_scenario
from toponav.maps.grid import OccupancyGrid

RES = 0.05


def two_rooms_and_a_closet() -> OccupancyGrid:
    """A 12 x 6 m box: two rooms joined by a 1 m door, and a closet no door leads into."""
    rows, cols = int(6 / RES), int(12 / RES)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    wall = int(6 / RES)
    occ[:, wall : wall + 2] = True
    occ[int(2.5 / RES) : int(3.5 / RES), wall : wall + 2] = False  # the door
    c0 = int(10 / RES)  # the closet: x 10..12, y 4..6, walled off
    occ[int(4 / RES) : int(4 / RES) + 2, c0:] = True
    occ[int(4 / RES) :, c0 : c0 + 2] = True
    return OccupancyGrid.from_masks(occ, RES)


# -- the tour sampler ---------------------------------------------------------------------------
def test_reachable_area_is_the_largest_part_away_from_walls():
    g = two_rooms_and_a_closet()
    reach = rm.reachable_free(g, 0.3)
    assert reach.any() and not (reach & ~g.free).any()
    # Every reachable cell is 0.3 m from solid cells (cell centres 0.35 m apart at least).
    d = ndimage.distance_transform_edt(g.free) * RES
    assert d[reach].min() >= 0.3 + 0.5 * RES - 1e-9
    # One 8-connected part, holding both rooms but not the closet.
    assert ndimage.label(reach, structure=np.ones((3, 3)))[1] == 1
    assert reach[g.geometry.world_to_cell(np.array([3.0, 3.0]))[0], g.geometry.world_to_cell(np.array([3.0, 3.0]))[1]]
    closet = g.geometry.world_to_cell(np.array([11.0, 5.0]))
    assert not reach[closet[0], closet[1]]


def test_tour_goals_lie_on_reachable_cells_apart_and_repeat_with_the_seed():
    g = two_rooms_and_a_closet()
    reach = rm.reachable_free(g, 0.3)
    pts, sep = rm.sample_tour(reach, g.geometry, 7, np.random.default_rng(5), 2.0)
    assert pts.shape == (7, 2) and sep == 2.0
    rc = g.geometry.world_to_cell(pts)
    assert reach[rc[:, 0], rc[:, 1]].all()
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert d[np.triu_indices(7, 1)].min() >= 2.0
    again, _ = rm.sample_tour(reach, g.geometry, 7, np.random.default_rng(5), 2.0)
    np.testing.assert_array_equal(pts, again)
    other, _ = rm.sample_tour(reach, g.geometry, 7, np.random.default_rng(6), 2.0)
    assert not np.array_equal(pts, other)


def test_tours_cover_the_whole_reachable_area_not_only_the_roomy_part():
    g = two_rooms_and_a_closet()
    reach = rm.reachable_free(g, 0.3)
    rng = np.random.default_rng(0)
    pts = np.vstack([rm.sample_tour(reach, g.geometry, 4, rng, 1.0)[0] for _ in range(150)])
    # Cells in the east room beside the closet are as likely as the west room's, area for area.
    west = (pts[:, 0] < 6.0).mean()
    geo_w = reach[:, : int(6 / RES)].sum() / reach.sum()
    assert abs(west - geo_w) < 0.08
    east_below_closet = ((pts[:, 0] > 10.0) & (pts[:, 1] < 4.0)).mean()
    assert east_below_closet > 0.02


def test_a_crowded_area_shrinks_the_separation_and_a_tiny_one_is_an_error():
    g = two_rooms_and_a_closet()
    reach = rm.reachable_free(g, 0.3)
    pts, sep = rm.sample_tour(reach, g.geometry, 6, np.random.default_rng(1), 50.0)
    assert len(pts) == 6 and sep < 50.0
    with pytest.raises(ConfigError, match="fewer than"):
        rm.sample_tour(np.zeros_like(reach), g.geometry, 3, np.random.default_rng(1), 1.0)


def test_make_tour_measures_its_legs_and_time_limits_scale_with_them():
    g = two_rooms_and_a_closet()
    reach = rm.reachable_free(g, 0.3)
    t = rm.make_tour(reach, g.geometry, 5, 2, 0, "two-rooms")
    assert len(t.points) == 6 and len(t.legs_m) == 5
    straight = np.linalg.norm(np.diff(t.points, axis=0), axis=1)
    assert np.all(np.array(t.legs_m) >= straight - 1e-9)
    again = rm.make_tour(reach, g.geometry, 5, 2, 0, "two-rooms")
    np.testing.assert_array_equal(t.points, again.points)
    assert not np.array_equal(t.points, rm.make_tour(reach, g.geometry, 5, 3, 0, "two-rooms").points)
    assert rm.time_limits([0.0, 10.0, 25.5]) == [60.0, 100.0, 162.0]
    # A fifth of the reachable area's diagonal on a small map, 3 m on a large one.
    rc = np.argwhere(reach)
    diag = np.hypot(*((rc.max(axis=0) - rc.min(axis=0) + 1) * RES))
    assert rm.default_separation(reach, g.geometry) == pytest.approx(0.2 * diag) and 0.2 * diag < 3.0
    assert rm.default_separation(np.ones((800, 800), dtype=bool), g.geometry) == 3.0


# -- summaries -----------------------------------------------------------------------------------
def _rec(method, trial, task, ok, reason="", quality=None, collisions=0, m="box"):
    return {
        "map": m, "method": method, "quality": quality, "trial": trial, "task": task, "success": ok,
        "reason": "" if ok else (reason or "timeout"), "collisions": collisions,
    }  # fmt: skip


def test_after_failure_rate_counts_the_tasks_right_after_a_failed_one():
    recs = [
        # trial 0: T F T F F -> after a failure: T (task 2), F (task 4)
        *[_rec("metric", 0, k, ok) for k, ok in enumerate([True, False, True, False, False])],
        # trial 1, given out of order: F T -> after a failure: T
        _rec("metric", 1, 1, True),
        _rec("metric", 1, 0, False, "collision", collisions=1),
        # another method's failures never count for this one
        *[_rec("sketch", 0, k, ok, quality="poor") for k, ok in enumerate([False, True, True])],
    ]
    metric = [r for r in recs if r["method"] == "metric"]
    assert rm.after_failure(metric) == (2, 3)
    s = rm.summarize(metric)
    assert s["tasks"] == 7 and s["successes"] == 3
    assert s["success_rate"] == pytest.approx(3 / 7)
    assert s["after_failure_success_rate"] == pytest.approx(2 / 3) and s["tasks_after_failure"] == 3
    assert s["failures_by_reason"] == {"collision": 1, "timeout": 3} and s["collisions"] == 1
    rows = rm.results_rows(recs)
    assert [(r["method"], r["quality"], r["trials"]) for r in rows] == [("metric", None, 2), ("sketch", "poor", 1)]
    assert rows[1]["after_failure_success_rate"] == 1.0
    ov = rm.overall(recs)
    assert ov["success_rate_by_method"] == {"metric": pytest.approx(3 / 7), "sketch": pytest.approx(2 / 3)}
    assert ov["cascade"]["metric"]["after_failure_success_rate"] == pytest.approx(2 / 3)
    assert ov["by_method"]["sketch"]["by_quality"]["poor"]["tasks"] == 3
    assert ov["all"]["tasks_after_failure"] == 4


def test_no_failure_leaves_the_after_failure_rate_undefined():
    s = rm.summarize([_rec("metric", 0, k, True) for k in range(3)])
    assert s["after_failure_success_rate"] is None and s["tasks_after_failure"] == 0
    assert rm.summarize([])["success_rate"] is None


# -- HouseExpo -----------------------------------------------------------------------------------
def test_houseexpo_outline_becomes_walls_around_free_space_with_slits_closed():
    # A 4 x 3 m house; an interior wall 0.1 m thick from the south wall up to y = 2 (a slit of the outline).
    verts = [[0, 0], [1.95, 0], [1.95, 2], [2.05, 2], [2.05, 0], [4, 0], [4, 3], [0, 3]]
    g = rm.houseexpo_grid({"verts": verts, "id": "test"})
    assert g.resolution == 0.05

    def at(x, y):
        rc = g.geometry.world_to_cell(np.array([x, y]))
        return int(g.data[rc[0], rc[1]])

    assert at(1.0, 1.5) == 0 and at(3.0, 1.5) == 0 and at(2.0, 2.5) == 0  # rooms and the way round the wall
    assert at(2.0, 1.0) == 100  # the interior wall
    assert at(-0.02, 1.5) == 100 and at(4.02, 1.5) == 100 and at(2.5, 3.02) == 100  # outline
    assert at(-0.4, -0.4) == -1  # outside
    assert abs(g.free.sum() * 0.05**2 - (12.0 - 0.2)) < 0.6
    # The two rooms connect only round the end of the interior wall.
    lab, n = ndimage.label(g.free)
    assert n == 1
    with pytest.raises(ConfigError, match="verts"):
        rm.houseexpo_grid({"rooms": []})


def test_houseexpo_doors_keep_their_width():
    # Two 3 x 3 m rooms joined by a 0.8 m opening in a 0.1 m wall.
    verts = [[0, 0], [3, 0], [3, 1.1], [3.1, 1.1], [3.1, 0], [6.1, 0], [6.1, 3], [3.1, 3], [3.1, 1.9], [3, 1.9],
             [3, 3], [0, 3]]  # fmt: skip
    g = rm.houseexpo_grid({"verts": verts})
    col = g.geometry.world_to_cell(np.array([3.05, 1.5]))[1]
    width = g.free[:, col].sum() * 0.05
    assert abs(width - 0.8) <= 0.05 + 1e-9
    reach = rm.reachable_free(g, 0.25 + rm.GOAL_MARGIN)
    assert reach[:, : col - 10].any() and reach[:, col + 10 :].any()
    assert ndimage.label(reach, structure=np.ones((3, 3)))[1] == 1


# -- configuration, scenarios, figures --------------------------------------------------------------
def test_config_rejects_unknown_names():
    with pytest.raises(ConfigError, match="unknown map 'atlantis'"):
        rm.RealMapsConfig(maps=("atlantis",))
    with pytest.raises(ConfigError, match="unknown method 'teleport'"):
        rm.RealMapsConfig(methods=("teleport",))
    with pytest.raises(ConfigError, match="quality"):
        rm.RealMapsConfig(qualities=("sublime",))
    with pytest.raises(ConfigError, match="--trials"):
        rm.RealMapsConfig(trials=0)
    with pytest.raises(ConfigError, match="data folder"):
        rm.resolve_maps(rm.RealMapsConfig(data_dir="/nonexistent/data"))
    assert rm.RealMapsConfig(methods=("metric", "sketch"), qualities=("poor",)).variants() == [
        ("metric", None),
        ("sketch", "poor"),
    ]


def test_per_task_time_limits_in_a_scenario(scenario_dir, good_yaml):
    _, write = scenario_dir
    text = good_yaml.replace("limits: {time_per_task_s: 120}", "limits: {time_per_task_s: 120, per_task_s: [0.5, 0.3]}")
    sc = load_scenario(write(text)).with_overrides(trials=1)
    assert sc.time_limit(0) == 0.5 and sc.time_limit(1) == 0.3
    recs = run_scenario(sc, workers=1).records
    assert [r["reason"] for r in recs] == ["timeout", "timeout"]
    assert [r["time_s"] for r in recs] == pytest.approx([0.5, 0.3])
    with pytest.raises(ScenarioError, match="per_task_s"):
        load_scenario(write(text.replace("[0.5, 0.3]", "[0.5]"), "bad.yaml"))


def test_failure_figure_per_failed_task(tmp_path, scenario_dir, good_yaml):
    _, write = scenario_dir
    sc = load_scenario(write(good_yaml)).with_overrides(trials=1)
    truth = np.array([[1.5, 1.5, 0.0], [2.0, 1.6, 0.0], [2.5, 1.8, 0.0], [2.6, 2.5, 0.0]])
    recs = [
        {"task": 0, "from": "a", "goal": "b", "success": True, "reason": "", "time_s": 0.2},
        {"task": 1, "from": "b", "goal": "c", "success": False, "reason": "stuck", "time_s": 0.2},
    ]
    trial = TrialResult(0, recs, truth, truth.copy(), np.array([0, 0, 1, 1], dtype=np.int32))
    job = rm.Job("box", "metric", None, 0, sc, tmp_path)
    (png,) = rm.failure_figures(job, trial, tmp_path)
    assert png == tmp_path / "box" / "metric" / "tour0_task2_stuck.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- on the real data ----------------------------------------------------------------------------
DATA = rm.default_data_dir()
needs_houseexpo = pytest.mark.skipif(
    not (DATA / "houseexpo-samples" / "house_expo_room_0000.json").is_file(), reason="../shared/data absent"
)


@pytest.mark.realdata
@needs_houseexpo
def test_cli_runs_a_tiny_suite_on_a_real_map(tmp_path, capsys):
    out, js = tmp_path / "out", tmp_path / "r.json"
    args = ["bench", "realmaps", "--maps", "houseexpo-0000", "--methods", "metric", "--trials", "1", "--goals", "2"]
    assert main([*args, "--workers", "1", "--out", str(out), "--json", str(js)]) == 0
    doc = json.loads(js.read_text())
    assert doc == json.loads((out / "realmaps.json").read_text())
    (row,) = doc["results"]
    assert (row["map"], row["method"], row["quality"], row["tasks"]) == ("houseexpo-0000", "metric", None, 2)
    for k in ("success_rate", "after_failure_success_rate", "collisions", "failures_by_reason"):
        assert k in row
    assert set(doc["overall"]) >= {"success_rate_by_method", "cascade"} and doc["wall_time_s"] > 0
    info = doc["maps"]["houseexpo-0000"]
    assert info["kind"] == "plan" and not info["from_cache"] and len(info["tours"][0]["points"]) == 3
    for r in doc["records"]:
        assert r["time_limit_s"] == pytest.approx(60 + 4 * r["shortest_path_m"], abs=0.1)
    assert "houseexpo-0000" in (out / "realmaps.md").read_text()
    assert "houseexpo-0000" in capsys.readouterr().out
    # Same seeds, same tours and records; the built map now comes from the cache.
    again = rm.run_realmaps(
        rm.RealMapsConfig(maps=("houseexpo-0000",), methods=("metric",), trials=1, goals=2, workers=1), out
    )
    assert again["records"] == doc["records"] and again["maps"]["houseexpo-0000"]["from_cache"]


def test_cli_bad_input_is_one_error_line(capsys, tmp_path):
    for args, needle in (
        (["--maps", "atlantis"], "unknown map 'atlantis'"),
        (["--methods", "metric,teleport"], "unknown method 'teleport'"),
        (["--data", str(tmp_path / "nowhere")], "not found"),
    ):
        assert main(["bench", "realmaps", *args, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and needle in err and len(err.splitlines()) == 1


def test_goals_of_a_log_map_stay_near_where_the_robot_drove():
    """Free space seen only through windows (far from the log's path) is not where goals go."""
    from toponav.eval.realmaps import DRIVEN_RADIUS, _near_driven
    from toponav.maps.grid import GridGeometry

    geo = GridGeometry(0.1, (0.0, 0.0, 0.0), (100, 200))
    reachable = np.ones(geo.shape, dtype=bool)
    path = np.stack([np.linspace(1.0, 9.0, 50), np.full(50, 5.0)], axis=1)  # drove along y = 5, x in [1, 9]
    near = _near_driven(reachable, geo, path)
    xy = geo.cell_to_world(np.argwhere(near))
    d = np.min(np.hypot(xy[:, None, 0] - path[None, :, 0], xy[:, None, 1] - path[None, :, 1]), axis=1)
    assert near.any() and d.max() <= DRIVEN_RADIUS + 0.1
    assert not near[:, 150:].any()  # x > 15 m: seen, never driven


def test_percentages_never_round_a_failure_away():
    from toponav.eval.realmaps import _pct

    assert _pct(305 / 306) == "99.7 %"
    assert _pct(1.0) == "100 %" and _pct(0.0) == "0 %" and _pct(0.5) == "50 %"
    assert _pct(1 / 400) == "0.2 %" and _pct(None) == "–"
