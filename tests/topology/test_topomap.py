import json

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError, UnknownName, UnknownPlace
from toponav.topology import Edge, Node, TopoMap


def sample_map(directed: bool = False) -> TopoMap:
    rng = np.random.default_rng(4)
    m = TopoMap(directed=directed, attrs={"source": "test", "scale": 0.1 + 0.2})
    for i in range(6):
        x, y, th = rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(-np.pi, np.pi)
        m.add_node(
            f"n{i}",
            (x, y, th),
            name=("lab" if i == 0 else "kitchen" if i == 3 else None),
            kind="junction" if i % 2 else "node",
            radius=float(rng.uniform(0, 3)),
            seen=int(i),
            desc=np.array([0.1, 1 / 3]),
        )
    m.add_edge("n0", "n1")
    m.add_edge("n1", "n2", path=[m.node("n1").xy, [0.3333333333333333, 1e-17], m.node("n2").xy], speed=0.7)
    m.add_edge("n3", "n2", cost=2.5, duration=np.float64(1.1))
    m.add_edge("n4", "n5", length=7.25)
    return m


def test_node_edge_defaults():
    m = sample_map()
    e = m.edge("n1", "n0")  # either order on an undirected map
    assert e.source == "n0" and e.target == "n1"
    d = np.hypot(*(m.node("n0").xy - m.node("n1").xy))
    assert e.length == pytest.approx(d) and e.cost == e.length
    np.testing.assert_array_equal(e.path[0], m.node("n0").xy)
    np.testing.assert_array_equal(e.path_from("n1")[0], m.node("n1").xy)
    bent = m.edge("n1", "n2")
    assert bent.length > np.hypot(*(m.node("n1").xy - m.node("n2").xy))
    assert m.edge("n2", "n3").cost == 2.5
    assert m.edge("n4", "n5").length == 7.25
    assert m.places == {"lab": "n0", "kitchen": "n3"}
    assert m.place("kitchen") == "n3"
    assert sorted(m.neighbors("n2")) == ["n1", "n3"]


def test_unknown_place_lists_names():
    m = sample_map()
    with pytest.raises(UnknownPlace, match="kitchen, lab") as err:
        m.place("garage")
    assert "garage" in str(err.value)


def test_bad_building():
    m = sample_map()
    with pytest.raises(ConfigError):
        m.add_node("n0", (0, 0, 0))
    with pytest.raises(ConfigError, match="lab"):
        m.add_node("x", (0, 0, 0), name="lab")
    with pytest.raises(UnknownName):
        m.add_edge("n0", "ghost")
    with pytest.raises(ConfigError):
        m.add_edge("n1", "n0")  # already there
    with pytest.raises(ConfigError):
        m.add_edge("n0", "n0")
    with pytest.raises(ConfigError):
        m.add_edge("n0", "n2", cost=-1.0)
    with pytest.raises(ConfigError):
        Node("a", (0, 0, 0), attrs={"pose": 1})
    with pytest.raises(UnknownName):
        m.edge("n0", "n5")


def test_nearest_node():
    m = sample_map()
    for nid in m.node_ids:
        assert m.nearest_node(m.node(nid).xy + 1e-6) == nid
    jn = m.nearest_node(m.node("n0").xy, kind="junction")
    assert m.node(jn).kind == "junction"
    with pytest.raises(UnknownName, match="kinds"):
        m.nearest_node((0, 0), kind="door")


@pytest.mark.parametrize("directed", [False, True])
def test_json_round_trip_exact(tmp_path, directed):
    m = sample_map(directed)
    data = m.to_json()
    assert data["format"] == "toponav.topomap" and data["version"] == 1 and data["frame"] == "map"
    assert data["directed"] is directed
    json.dumps(data, allow_nan=False)  # plain JSON
    path = tmp_path / "sub" / "map.json"
    m.save(path)
    back = TopoMap.load(path)
    assert back.to_json() == data
    assert back == m
    for a, b in zip(m.nodes, back.nodes):
        assert a == b
        assert a.pose.tobytes() == b.pose.tobytes()
    for a, b in zip(m.edges, back.edges):
        assert a == b
        assert a.path.tobytes() == b.path.tobytes()
    assert back.node("n2").attrs["desc"] == [0.1, 1 / 3]
    assert back.edge("n1", "n2").path[1, 1] == 1e-17
    assert back.attrs["scale"] == 0.1 + 0.2
    assert list(tmp_path.joinpath("sub").iterdir()) == [path]  # no temporary file left behind


def test_remove_and_replace():
    m = sample_map()
    m.remove_node("n3")
    assert "kitchen" not in m.places and not m.has_edge("n2", "n3")
    m.add_node(Node("n1", (1.0, 2.0, 0.0), name="hall"), replace=True)
    assert m.place("hall") == "n1" and m.has_edge("n0", "n1")
    m.remove_edge("n1", "n0")
    assert not m.has_edge("n0", "n1")
    e = m.add_edge(Edge("n0", "n2", 3.0, path=[[0, 0], [1, 1]]))
    assert m.edge("n2", "n0") is e


def bad_variants():
    good = sample_map().to_json()

    def edit(fn):
        d = json.loads(json.dumps(good))
        fn(d)
        return d

    yield "format", edit(lambda d: d.update(format="other"))
    yield "version", edit(lambda d: d.update(version=2))
    yield r"nodes\[1\]\.pose", edit(lambda d: d["nodes"][1].update(pose=[1, 2]))
    yield r"nodes\[2\]\.pose\[0\]", edit(lambda d: d["nodes"][2].update(pose=["x", 0, 0]))
    yield r"nodes\[0\]\.radius", edit(lambda d: d["nodes"][0].update(radius=-1))
    yield r"edges\[0\]\.target", edit(lambda d: d["edges"][0].update(target="ghost"))
    yield r"edges\[1\]\.path", edit(lambda d: d["edges"][1].update(path=[[0, 1, 2]]))
    yield r"edges\[2\]\.cost", edit(lambda d: d["edges"][2].update(cost=-3))
    yield r"nodes\[4\]", edit(lambda d: d["nodes"][4].update(id="n0"))
    yield "edges", edit(lambda d: d.pop("edges"))


@pytest.mark.parametrize("field,data", list(bad_variants()))
def test_load_errors_name_file_and_field(tmp_path, field, data):
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(data))
    with pytest.raises(MapFormatError, match=rf"broken\.json: {field}"):
        TopoMap.load(path)


def test_load_not_json_and_missing(tmp_path):
    path = tmp_path / "junk.json"
    path.write_text("{not json")
    with pytest.raises(MapFormatError, match="junk.json"):
        TopoMap.load(path)
    with pytest.raises(MapFormatError, match="missing.json"):
        TopoMap.load(tmp_path / "missing.json")


def test_save_failure_keeps_old_file(tmp_path):
    path = tmp_path / "map.json"
    m = sample_map()
    m.save(path)
    before = path.read_text()
    m.add_node("bad", (0, 0, 0), payload=float("nan"))
    with pytest.raises(ConfigError):
        m.save(path)
    assert path.read_text() == before
    assert list(tmp_path.iterdir()) == [path]
