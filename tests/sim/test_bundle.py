import numpy as np
import pytest
import yaml

from toponav.core.errors import UnknownName
from toponav.io.ros_map import load_ros_map
from toponav.sim.worlds import catalog
from toponav.sim.worlds.bundle import BUNDLE_SEED, MIN_ROUTE, export_generated, route_lower_bound
from toponav.sim.worlds.catalog import WORLD_FILES, export_world, list_worlds, world_path
from toponav.sim.worlds.generators import GeneratedWorld, generate

NAMES = ["office-comb", "office-loop", "office-open"]


def test_catalog_lists_the_bundled_worlds():
    infos = list_worlds()
    assert [i.name for i in infos] == NAMES
    for info in infos:
        assert info.description and info.path == world_path(info.name)
        assert all((info.path / f).is_file() for f in WORLD_FILES)
    with pytest.raises(UnknownName, match="office-comb, office-loop, office-open"):
        world_path("office-tower")


@pytest.mark.parametrize("name", NAMES)
def test_bundled_files_load_and_match_the_generator(name):
    folder = world_path(name)
    world = load_ros_map(folder / "world.yaml")
    plan = load_ros_map(folder / "plan.yaml")
    gw = generate(name, BUNDLE_SEED)
    # The bundle is up to date: `python -m toponav.sim.worlds.bundle` would not change it.
    assert np.array_equal(world.data, gw.world.data)
    assert np.array_equal(plan.data, gw.plan.data)
    assert world.geometry == gw.world.geometry == plan.geometry
    places = yaml.safe_load((folder / "places.yaml").read_text())
    assert places["frame"] == "world"
    assert {k: tuple(v) for k, v in places["places"].items()} == gw.places


@pytest.mark.parametrize("name", NAMES)
def test_bundled_scenario(name):
    folder = world_path(name)
    sc = yaml.safe_load((folder / "scenario.yaml").read_text())
    assert sc["name"] == name
    assert sc["world"] == {"map": "world.yaml"}
    assert sc["prior"] == {"kind": "grid", "map": "world.yaml"}
    assert sc["method"] == "metric" and sc["trials"] == 5 and sc["success_radius"] == 0.5
    assert sc["limits"] == {"time_per_task_s": 300}
    assert sc["robot"] == {
        "radius": 0.25,
        "max_speed": 0.6,
        "lidar": {"beams": 360, "fov_deg": 270, "max_range": 10.0},
    }
    places = sc["places"]
    assert all(p["prior"] == p["world"] for p in places.values())
    start = sc["start"]["place"]
    assert start == next(iter(places)) and sc["start"]["theta"] == 0.0
    tasks = sc["tasks"]
    assert 4 <= len(tasks) <= 6 and set(tasks) <= set(places) and start not in tasks
    xy = {k: tuple(v["world"]) for k, v in places.items()}
    assert route_lower_bound(xy, start, tasks) >= MIN_ROUTE


def test_export_world_copies_the_files(tmp_path):
    path = export_world("office-loop", tmp_path / "here")
    assert path == tmp_path / "here" / "scenario.yaml"
    for f in WORLD_FILES:
        assert (tmp_path / "here" / f).read_bytes() == (world_path("office-loop") / f).read_bytes()


def test_export_generated_writes_loadable_maps(tmp_path, make_box):
    grid = make_box(40.0, 24.0, 0.1)
    places = {"a": (1.0, 1.0), "b": (39.0, 23.0), "c": (1.0, 23.0), "d": (39.0, 1.0), "e": (20.0, 12.0)}
    gw = GeneratedWorld("tiny", grid, grid, places, "a box")
    scenario = export_generated(gw, tmp_path)
    assert scenario == tmp_path / "scenario.yaml"
    assert np.array_equal(load_ros_map(tmp_path / "world.yaml").data, grid.data)
    sc = yaml.safe_load(scenario.read_text())
    assert sc["start"]["place"] == "a" and sc["tasks"][0] == "b"
    assert catalog.DATA_DIR.is_dir()
