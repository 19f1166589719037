"""Nav2 route graphs (GeoJSON) to and from TopoMap."""

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from toponav.cli.main import app
from toponav.core.errors import MapFormatError, UnknownPlace
from toponav.io.route_geojson import (
    load_route_geojson,
    save_route_geojson,
    topomap_from_geojson,
    topomap_to_geojson,
)
from toponav.maps.grid import OccupancyGrid
from toponav.planning.route import plan_route
from toponav.topology.build_floorplan import build_floorplan_topomap
from toponav.topology.graph import TopoMap

runner = CliRunner()
RES = 0.05


@pytest.fixture(scope="module")
def plan_map() -> TopoMap:
    """A corridor with two rooms behind doors, from the floor-plan builder, with named places."""
    import cv2

    f = np.zeros((int(8 / RES), int(16 / RES)), dtype=bool)
    f[: int(2 / RES), :] = True
    f[int(2.2 / RES) :, : int(5 / RES)] = True
    f[int(2.2 / RES) :, int(8 / RES) : int(13 / RES)] = True
    f[int(2 / RES) : int(2.2 / RES), int(2 / RES) : int(2.9 / RES)] = True
    f[int(2 / RES) : int(2.2 / RES), int(10 / RES) : int(10.9 / RES)] = True
    k = 10
    f = np.pad(f, k)
    wall = cv2.dilate(f.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool) & ~f
    g = OccupancyGrid.from_masks(wall, RES, (0.0, 0.0, 0.0), unknown=~(f | wall))
    return build_floorplan_topomap(g, {"lab": (3.0, 6.0), "office": (11.0, 6.0), "exit": (15.5, 1.5)})


def _hand_graph(one_way=False) -> dict:
    """A small Nav2-style graph as a person would draw it: a square with a tail, metadata on some features."""
    pts = {0: [0.0, 0.0], 1: [4.0, 0.0], 2: [4.0, 3.0], 3: [0.0, 3.0], 4: [6.0, 3.0]}
    feats = [{"type": "Feature", "properties": {"id": i, "frame": "map"},
              "geometry": {"type": "Point", "coordinates": p}} for i, p in pts.items()]  # fmt: skip
    feats[4]["properties"]["metadata"] = {"name": "dock", "class": "charger"}
    k = 10
    pairs = [(0, 1), (1, 2), (2, 3), (3, 0), (2, 4)]
    for u, v in pairs:
        for a, b in ((u, v), (v, u)):
            if one_way and (a, b) == (2, 1):
                continue
            props = {"id": k, "startid": a, "endid": b}
            if (a, b) == (0, 1):
                props["metadata"] = {"speed_limit": 50.0}
            feats.append({"type": "Feature", "properties": props,
                          "geometry": {"type": "MultiLineString", "coordinates": [[pts[a], pts[b]]]}})  # fmt: skip
            k += 1
    return {"type": "FeatureCollection", "name": "hand", "features": feats}


def test_export_then_import_gives_the_same_map(plan_map, tmp_path):
    data = topomap_to_geojson(plan_map)
    nodes = [f for f in data["features"] if f["geometry"]["type"] == "Point"]
    edges = [f for f in data["features"] if "startid" in f["properties"]]
    assert len(nodes) == len(plan_map) and len(edges) == 2 * plan_map.number_of_edges
    ids = [f["properties"]["id"] for f in data["features"]]
    assert len(set(ids)) == len(ids) and all(isinstance(i, int) for i in ids)
    # Every edge feature runs from its start node to its end node.
    where = {f["properties"]["id"]: f["geometry"]["coordinates"] for f in nodes}
    for f in edges:
        line = f["geometry"]["coordinates"][0]
        assert np.allclose(line[0], where[f["properties"]["startid"]])
        assert np.allclose(line[-1], where[f["properties"]["endid"]])
        assert f["properties"]["cost"] >= 0 and f["properties"]["overridable"] is True
    named = {f["properties"]["metadata"].get("name") for f in nodes} - {None}
    assert named == {"lab", "office", "exit"}
    save_route_geojson(plan_map, tmp_path / "g.geojson")
    back = load_route_geojson(tmp_path / "g.geojson")
    assert back == plan_map
    a = plan_route(plan_map, plan_map.place("lab"), plan_map.place("exit"))
    b = plan_route(back, back.place("lab"), back.place("exit"))
    assert a.nodes == b.nodes and a.length == b.length


def test_a_hand_drawn_nav2_graph(tmp_path):
    m = topomap_from_geojson(_hand_graph(), "hand.geojson")
    assert not m.directed and len(m) == 5 and m.number_of_edges == 5
    assert m.places == {"dock": "4"} and m.node("4").kind == "charger"
    assert m.edge("0", "1").attrs["nav2"]["metadata"] == {"speed_limit": 50.0}
    r = plan_route(m, "0", "4")
    assert r.nodes in (["0", "1", "2", "4"], ["0", "3", "2", "4"]) and r.length == pytest.approx(9.0)
    one_way = topomap_from_geojson(_hand_graph(one_way=True), "oneway.geojson")
    assert one_way.directed and one_way.number_of_edges == 9
    # 2 -> 1 is gone: from the dock back to 1 goes round the square.
    assert plan_route(one_way, "4", "1").length == pytest.approx(2 + 4 + 3 + 4)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.update(type="Feature"), "type"),
        (lambda d: d["features"][0]["properties"].update(id="a"), "features[0].properties.id"),
        (lambda d: d["features"][1]["properties"].update(id=0), "features[1].properties.id"),
        (lambda d: d["features"][5]["properties"].update(endid=99), "features[5].properties.endid"),
        (lambda d: d["features"][5]["properties"].update(cost=-1), "features[5].properties.cost"),
        (lambda d: d["features"][5]["geometry"].update(type="Polygon"), "features[5].geometry.type"),
        (lambda d: d["features"][2]["geometry"].update(coordinates=[1.0]), "features[2].geometry.coordinates"),
        (lambda d: d["features"][3].update(properties={"name": "x"}), "features[3]"),
        # found by benchmarks/fuzz.py: a name that is a list or an object was an unhashable-type TypeError
        (lambda d: d["features"][4]["properties"]["metadata"].update(name=["a"]), "features[4].properties.metadata"),
        (lambda d: d["features"][4]["properties"]["metadata"].update(name={"a": 1}), "features[4].properties"),
    ],
)
def test_bad_graphs_name_the_field(mutate, field):
    d = _hand_graph()
    mutate(d)
    with pytest.raises(MapFormatError, match="^bad.geojson: " + re.escape(field)):
        topomap_from_geojson(d, "bad.geojson")


def test_cli_export_import_and_plan(plan_map, tmp_path):
    plan_map.save(tmp_path / "m.json")
    out = runner.invoke(app, ["route", "export", str(tmp_path / "m.json"), "-o", str(tmp_path / "g.geojson")])
    assert out.exit_code == 0, out.output
    assert json.loads((tmp_path / "g.geojson").read_text())["type"] == "FeatureCollection"
    back = runner.invoke(app, ["route", "import", str(tmp_path / "g.geojson"), "-o", str(tmp_path / "b.json")])
    assert back.exit_code == 0, back.output
    assert TopoMap.load(tmp_path / "b.json") == plan_map
    plan = runner.invoke(app, ["route", "plan", str(tmp_path / "g.geojson"), "--from", "lab", "--to", "office",
                               "--json", str(tmp_path / "r.json")])  # fmt: skip
    assert plan.exit_code == 0, plan.output
    doc = json.loads((tmp_path / "r.json").read_text())
    assert doc["names"][0] == "lab" and doc["names"][-1] == "office" and 15.0 < doc["length_m"] < 20.0
    bad = runner.invoke(app, ["route", "plan", str(tmp_path / "m.json"), "--from", "kitchen", "--to", "lab"])
    assert isinstance(bad.exception, UnknownPlace) and "--from" in str(bad.exception)
    missing = runner.invoke(app, ["route", "import", str(tmp_path / "none.geojson"), "-o", str(tmp_path / "x.json")])
    assert isinstance(missing.exception, MapFormatError)
    (tmp_path / "junk.geojson").write_text("{not json")
    junk = runner.invoke(app, ["route", "import", str(tmp_path / "junk.geojson"), "-o", str(tmp_path / "x.json")])
    assert isinstance(junk.exception, MapFormatError) and "not valid JSON" in str(junk.exception)
    assert not (tmp_path / "x.json").exists()


def test_edited_exports_and_nav2_ids(plan_map):
    """A toponav export edited as a Nav2 user would: what the features say wins."""

    def edges_of(d):
        return [f for f in d["features"] if "startid" in f["properties"]]

    d = topomap_to_geojson(plan_map)
    first = edges_of(d)[0]["properties"]
    u, v = first["startid"], first["endid"]
    d["features"].remove(edges_of(d)[0])  # one direction deleted: a one-way edge now
    m = topomap_from_geojson(d, "edited.geojson")
    ids = {n.id: i for i, n in enumerate(plan_map.nodes)}
    back = {i: n for n, i in ids.items()}
    assert m.directed and not m.has_edge(back[u], back[v]) and m.has_edge(back[v], back[u])
    d = topomap_to_geojson(plan_map)
    edges_of(d)[1]["properties"]["cost"] = 100.0  # the return direction made dearer
    m = topomap_from_geojson(d, "edited.geojson")
    assert m.directed and m.edge(back[v], back[u]).cost == 100.0 and m.edge(back[u], back[v]).cost < 100.0
    # Nav2 node ids survive a round trip through toponav.
    hand = _hand_graph()
    for f in hand["features"]:
        p = f["properties"]
        for key in ("id", "startid", "endid"):
            if key in p and (key != "id" or "startid" not in p):
                p[key] += 100
    out = topomap_to_geojson(topomap_from_geojson(hand, "hand.geojson"))
    assert sorted(f["properties"]["id"] for f in out["features"] if "startid" not in f["properties"]) == [
        100, 101, 102, 103, 104]


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["features"].append(dict(d["features"][5])), "features[15]"),  # a parallel arc
        (lambda d: d["features"][0]["properties"].update(metadata={"toponav": {"attrs": [1]}}),
         "features[0].properties.metadata.toponav.attrs"),
        (lambda d: d["features"][0]["properties"].update(metadata={"toponav": {"attrs": {"pose": 1}}}),
         "features[0]"),
        (lambda d: d["features"][5]["properties"].update(metadata={"toponav": {"attrs": {"cost": 3}}}),
         "features[5]"),
        (lambda d: d.update(toponav={"attrs": "x"}), "toponav.attrs"),
    ],
)
def test_bad_toponav_fields_name_the_feature(mutate, field):
    d = _hand_graph()
    mutate(d)
    with pytest.raises(MapFormatError, match="^bad.geojson: " + re.escape(field)):
        topomap_from_geojson(d, "bad.geojson")
