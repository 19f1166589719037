"""Regional nominal paths along a logical route, and progress along them."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.planning.regional import GuideTracker, nominal_path, regional_path
from toponav.planning.route import plan_route
from toponav.topology.build_floorplan import guide_points
from toponav.topology.graph import TopoMap


def _map() -> TopoMap:
    m = TopoMap()
    xy = {"a": (0.0, 0.0), "b": (4.0, 0.0), "c": (4.0, 3.0)}
    for k, (x, y) in xy.items():
        m.add_node(k, (x, y, 0.0), kind="junction", radius=3.5)
    for u, v in (("a", "b"), ("b", "c")):
        path = np.array([xy[u], xy[v]])
        m.add_edge(u, v, path=path, guide_points=guide_points(path, 1.0).tolist())
    return m


def test_route_guide_points_are_joined_and_oriented():
    m = _map()
    route = plan_route(m, "c", "a")
    rp = regional_path(m, route.nodes)
    assert rp.nodes == ["c", "b", "a"]
    assert rp.guide[0, :2] == pytest.approx([4.0, 3.0])
    assert rp.guide[-1, :2] == pytest.approx([0.0, 0.0])
    assert len(rp.guide) == 8  # 4 + 5 points, the shared node once
    assert rp.guide[rp.node_index[1], :2] == pytest.approx([4.0, 0.0])
    assert rp.guide[1, 2] == pytest.approx(-np.pi / 2)  # heading down from c
    assert abs(rp.guide[-2, 2]) == pytest.approx(np.pi)  # then west to a
    assert rp.length == pytest.approx(7.0)
    # The regional piece between two nodes is the edge's guide points, from the first.
    assert nominal_path(m, "b", "a")[0, :2] == pytest.approx([4.0, 0.0])
    # A last leg to a goal off the node.
    rp2 = regional_path(m, ["a", "b"], goal_xy=(6.0, 0.0))
    assert rp2.guide[-1, :2] == pytest.approx([6.0, 0.0]) and rp2.length == pytest.approx(6.0)


def test_tracker_progress_and_previous_node():
    m = _map()
    rp = regional_path(m, ["a", "b", "c"])
    tr = GuideTracker(rp, lookahead=1.0)
    assert tr.update((0.5, 0.2)) == 2  # first guide point >= 1 m ahead of s = 0.5
    assert tr.previous_node() == 0
    tr.update((2.5, 0.0))
    tr.update((4.1, 1.0))
    assert tr.previous_node() == 1 and tr.progress == pytest.approx(5.0, abs=0.11)
    # Progress never goes back.
    tr.update((3.0, 0.0))
    assert tr.progress >= 4.9
    assert tr.remaining == pytest.approx(7.0 - tr.progress)
    with pytest.raises(ConfigError):
        GuideTracker(rp, lookahead=0.0)
    with pytest.raises(ConfigError):
        regional_path(m, [])
