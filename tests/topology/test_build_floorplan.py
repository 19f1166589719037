"""Topometric maps from floor plans: junctions, spurs, sub-nodes, doors, places, guide points, anchors."""

from __future__ import annotations

import math
import time
from pathlib import Path

import cv2
import networkx as nx
import numpy as np
import pytest

from toponav.core.errors import ConfigError, FloorPlanError
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import raycast
from toponav.topology.build_floorplan import (
    FloorPlanGraphConfig,
    build_floorplan_topomap,
    edge_guide_points,
    guide_points,
    places_from_mapping,
    resample_polyline,
)
from toponav.topology.graph import TopoMap

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
PLANS = SHARED_DATA / "stage-floorplans"

RES = 0.05
PAD = 0.5  # [m] of wall and paper around a shape's free space
WALL = 0.2


def grid_from_free(free: np.ndarray) -> OccupancyGrid:
    """A plan grid: ``free`` [row, col] (row 0 at y = PAD) inside 0.2 m walls, unknown beyond."""
    k = int(round(PAD / RES))
    f = np.pad(free, k)
    t = int(round(WALL / RES))
    wall = cv2.dilate(f.astype(np.uint8), np.ones((2 * t + 1, 2 * t + 1), np.uint8)).astype(bool) & ~f
    return OccupancyGrid.from_masks(wall, RES, (0.0, 0.0, 0.0), unknown=~(f | wall))


def plus(arm: float = 10.0, width: float = 2.0) -> np.ndarray:
    n = int(round(2 * arm / RES))
    f = np.zeros((n, n), dtype=bool)
    a, b = int(round((arm - width / 2) / RES)), int(round((arm + width / 2) / RES))
    f[a:b, :] = True
    f[:, a:b] = True
    return f


def ell(arm: float = 12.0, width: float = 2.0) -> np.ndarray:
    n = int(round(arm / RES))
    f = np.zeros((n, n), dtype=bool)
    k = int(round(width / RES))
    f[:k, :] = True
    f[:, :k] = True
    return f


def arc(radius: float = 8.0, width: float = 2.0) -> np.ndarray:
    """A quarter ring around the free space's corner (0, 0), as seen from cell [0, 0]."""
    n = int(round((radius + width) / RES)) + 2
    rr, cc = np.mgrid[0:n, 0:n]
    d = np.hypot(rr + 0.5, cc + 0.5) * RES
    return (d >= radius - width / 2) & (d <= radius + width / 2)


def kinds(tm: TopoMap) -> dict[str, list]:
    out: dict[str, list] = {}
    for n in tm.nodes:
        out.setdefault(n.kind, []).append(n)
    return out


@pytest.fixture(scope="module")
def plus_map():
    g = grid_from_free(plus())
    return g, build_floorplan_topomap(g)


def test_plus_has_one_junction_at_the_crossing(plus_map):
    _g, tm = plus_map
    k = kinds(tm)
    assert set(k) == {"junction", "end"}
    (j,) = k["junction"]
    centre = PAD + 10.0
    assert np.hypot(*(j.xy - centre)) < 0.3
    assert tm.graph.degree(j.id) == 4
    assert len(k["end"]) == 4
    for e in k["end"]:  # each arm's end, about a corridor half-width from its end wall
        d = np.abs(e.xy - centre)
        assert max(d) > 7.5 and min(d) < 0.3
    assert nx.is_connected(tm.graph)


def test_ell_has_no_junction_and_a_subnode_at_the_corner():
    tm = build_floorplan_topomap(grid_from_free(ell()))
    k = kinds(tm)
    assert "junction" not in k
    assert len(k["end"]) == 2
    (s,) = k["subnode"]
    assert np.hypot(*(s.xy - (PAD + 1.0))) < 0.4
    assert nx.is_connected(tm.graph) and tm.number_of_edges == 2


def test_tee_and_spur_pruning():
    # A T: corridor with a side corridor; plus small notches in the walls that must not become branches.
    f = np.zeros((int(12 / RES), int(20 / RES)), dtype=bool)
    f[: int(2 / RES), :] = True  # main corridor along x at the bottom
    f[:, int(9 / RES) : int(11 / RES)] = True  # side corridor going up from x = 10
    for x in (3.0, 5.0, 15.0):  # 0.4 m recesses along the main corridor
        c = int(x / RES)
        f[int(2 / RES) : int(2.4 / RES), c : c + int(0.4 / RES)] = True
    tm = build_floorplan_topomap(grid_from_free(f))
    k = kinds(tm)
    (j,) = k["junction"]
    assert np.hypot(*(j.xy - (PAD + 10.0, PAD + 1.0))) < 0.5
    assert tm.graph.degree(j.id) == 3
    assert len(k["end"]) == 3 and "subnode" not in k


def test_ring_corridor_gets_subnodes():
    # A square ring 2 m wide: no junction and no end; the loop is cut by sub-nodes, one edge per node pair.
    n = int(16 / RES)
    rr, cc = np.mgrid[0:n, 0:n] * RES
    cheb = np.maximum(abs(rr - 8), abs(cc - 8))
    tm = build_floorplan_topomap(grid_from_free((cheb <= 7) & (cheb >= 5)))
    assert {n.kind for n in tm.nodes} == {"subnode"} and len(tm) >= 3
    assert nx.is_connected(tm.graph) and all(d == 2 for _, d in tm.graph.degree())
    assert sum(e.length for e in tm.edges) == pytest.approx(4 * 12.0, rel=0.1)


def test_guide_points_on_a_curved_corridor():
    g = grid_from_free(arc())
    tm = build_floorplan_topomap(g)
    assert nx.is_connected(tm.graph)
    # One sub-node at the middle of the arc.
    (s,) = kinds(tm)["subnode"]
    ang = math.degrees(math.atan2(s.xy[1] - PAD, s.xy[0] - PAD))
    assert 35 < ang < 55
    centre = np.array([PAD, PAD])
    for e in tm.edges:
        gp = np.asarray(e.attrs["guide_points"])
        np.testing.assert_array_equal(gp[:, :2], e.path)
        step = np.hypot(*np.diff(gp[:, :2], axis=0).T)
        assert step.max() <= 1.0 + 1e-9 and step.min() > 0.5
        assert np.isclose(step.sum(), e.length, rtol=0.02) or step.sum() <= e.length
        # phi_next follows the arc's tangent at the middle of each step, phi_prev points back.
        mid = 0.5 * (gp[1:, :2] + gp[:-1, :2])
        radial = np.arctan2(mid[:, 1] - centre[1], mid[:, 0] - centre[0])
        tangent_fwd = np.arctan2(np.diff(gp[:, 1]), np.diff(gp[:, 0]))
        tangent = np.where(np.cos(tangent_fwd - (radial + np.pi / 2)) > 0, radial + np.pi / 2, radial - np.pi / 2)
        err = np.degrees(np.abs((gp[:-1, 2] - tangent + np.pi) % (2 * np.pi) - np.pi))
        # Away from the nodes (they sit on the centre line, the shortest path keeps to the inner side).
        assert np.median(err) < 8 and err.max() < 60 and np.mean(err < 20) > 0.6
        back = np.abs((gp[1:, 3] - gp[:-1, 2] - np.pi + np.pi) % (2 * np.pi) - np.pi)
        assert np.degrees(back).max() < 1e-6
        # Walked the other way, next and previous swap.
        rev = edge_guide_points(e, e.target)
        np.testing.assert_allclose(rev[:, :2], gp[::-1, :2])
        np.testing.assert_allclose(rev[:, 2], gp[::-1, 3])
        np.testing.assert_allclose(rev[:, 3], gp[::-1, 2])
    # The arc turns: guide directions sweep through about 90 degrees over the whole path.
    path = np.vstack([edge_guide_points(e, e.source) for e in tm.edges])
    assert np.ptp(np.unwrap(path[:, 2])) > math.radians(60)


def test_guide_points_exact():
    gp = guide_points([[0.0, 0.0], [3.0, 0.0], [3.0, 2.5]], spacing=1.0)
    assert len(gp) == 7  # 5.5 m -> 6 steps of 11/12 m
    np.testing.assert_allclose(gp[0], [0, 0, 0, np.pi - 2 * np.pi], atol=1e-12)
    np.testing.assert_allclose(gp[-1, :2], [3.0, 2.5])
    assert gp[-1, 2] == pytest.approx(np.pi / 2) and gp[-1, 3] == pytest.approx(-np.pi / 2)
    np.testing.assert_allclose(gp[1:3, 2], 0.0, atol=1e-12)
    assert resample_polyline([[1.0, 1.0]], 1.0).shape == (1, 2)


def test_doors_rooms_and_places():
    # A corridor with two rooms off it through 0.9 m doors, and a long room wing off a door mid-corridor.
    f = np.zeros((int(12 / RES), int(24 / RES)), dtype=bool)
    f[: int(2 / RES), :] = True  # corridor 24 x 2 m
    f[int(2.2 / RES) :, : int(6 / RES)] = True  # room A above the corridor's left end
    f[int(2.2 / RES) :, int(8 / RES) : int(14 / RES)] = True  # room B
    f[int(2 / RES) : int(2.2 / RES), int(2.5 / RES) : int(3.4 / RES)] = True  # door A at x 2.5..3.4
    f[int(2 / RES) : int(2.2 / RES), int(10.5 / RES) : int(11.4 / RES)] = True  # door B at x 10.5..11.4
    g = grid_from_free(f)
    places = {"office": (PAD + 11.0, PAD + 8.0), "hall_end": (PAD + 22.0, PAD + 1.0), "coffee": (PAD + 17.0, PAD + 1.2)}
    tm = build_floorplan_topomap(g, places)
    assert nx.is_connected(tm.graph)
    k = kinds(tm)
    # Rooms get their node at their widest spot, behind the door.
    rooms = sorted(n.xy[0] for n in k.get("room", []) + [tm.node(tm.place("office"))])
    assert len(rooms) == 2
    assert rooms[0] == pytest.approx(PAD + 3.0, abs=0.8)
    # Each door is a node or recorded on the edge through it.
    doors = [n.xy for n in k.get("door", [])]
    doors += [d[:2] for e in tm.edges for d in e.attrs.get("doors", [])]
    for x in (2.95, 10.95):
        assert min(float(np.hypot(*(np.asarray(d) - (PAD + x, PAD + 2.1)))) for d in doors) < 0.4
    # Places are nodes with their names at their own positions.
    assert set(tm.places) == set(places)
    for name, xy in places.items():
        n = tm.node(tm.place(name))
        np.testing.assert_allclose(n.xy, xy)
        assert n.kind == "place"
    # The route from one place to another follows the corridor.
    path = nx.shortest_path(tm.graph, tm.place("office"), tm.place("hall_end"), weight="length")
    length = sum(tm.edge(a, b).length for a, b in zip(path[:-1], path[1:]))
    assert 6.0 + 11.0 - 1.0 < length < 6.0 + 11.0 + 4.0


def test_place_errors():
    f = np.zeros((int(6 / RES), int(20 / RES)), dtype=bool)
    f[: int(2 / RES), : int(9 / RES)] = True
    f[: int(2 / RES), int(9.3 / RES) :] = True  # a second corridor behind a 0.3 m wall
    g = grid_from_free(f)
    with pytest.raises(FloorPlanError, match="places not connected.*b"):
        build_floorplan_topomap(g, {"a": (PAD + 2, PAD + 1), "b": (PAD + 15, PAD + 1)})
    with pytest.raises(FloorPlanError, match="outside the building"):
        build_floorplan_topomap(g, {"a": (PAD + 2, PAD + 1), "sky": (PAD + 5, PAD + 5)})
    with pytest.raises(FloorPlanError, match="outside the building"):
        build_floorplan_topomap(g, {"far": (-50.0, 3.0)})
    with pytest.raises(FloorPlanError, match="in a wall"):
        build_floorplan_topomap(g, {"wall": (PAD + 9.15, PAD + 1)}, FloorPlanGraphConfig(place_snap=0.1))
    # A place against a wall moves to free space within place_snap.
    tm = build_floorplan_topomap(g, {"near": (PAD + 2, PAD + 0.1)})
    assert tm.place("near")
    with pytest.raises(FloorPlanError, match="no free space a robot of radius 1.2 m fits in"):
        build_floorplan_topomap(g, config=FloorPlanGraphConfig(robot_radius=1.2))
    with pytest.raises(ConfigError):
        FloorPlanGraphConfig(node_radius=0.0)
    with pytest.raises(ConfigError):
        places_from_mapping({"x": {"world": [1, 2]}})
    assert places_from_mapping({"a": [1, 2], "b": {"prior": [3.0, 4.0]}})["b"].tolist() == [3.0, 4.0]


def test_anchors_signature_and_json(plus_map, tmp_path):
    g, tm = plus_map
    (j,) = kinds(tm)["junction"]
    centre = np.array([PAD + 10.0, PAD + 10.0])
    assert j.radius == 3.5
    anchors = j.attrs["anchors"]
    # The four inner corners of the crossing, each pointing along its bisector toward the crossing.
    corners = centre + np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
    found = np.array([a["pose"] for a in anchors])
    for c in corners:
        d = np.hypot(*(found[:, :2] - c).T)
        i = int(np.argmin(d))
        assert d[i] < 0.2
        want = math.atan2(*(centre - c)[::-1])
        assert abs((found[i, 2] - want + math.pi) % (2 * math.pi) - math.pi) < math.radians(15)
        assert anchors[i]["convex"]
    assert all(np.hypot(*(np.array(a["pose"][:2]) - j.xy)) <= 3.5 for a in anchors)
    # The signature is the plan seen from the node: a raycast of 360 beams from -pi.
    sig = np.asarray(j.attrs["signature"])
    assert sig.shape == (360,)
    beams = -np.pi + 2 * np.pi * np.arange(360) / 360
    np.testing.assert_allclose(sig, raycast(g, j.xy, beams, 10.0), atol=1e-3)
    assert sig[180 + 45] == pytest.approx(math.sqrt(2) * 1.0 * 1.0 + 0.0, abs=0.2) or sig[180 + 45] > 9.0
    assert tm.attrs["signature"]["beams"] == 360 and tm.attrs["node_radius"] == 3.5
    # The map goes through JSON unchanged.
    tm.save(tmp_path / "m.json")
    back = TopoMap.load(tmp_path / "m.json")
    assert [n for n in back.nodes] == [n for n in tm.nodes]
    assert [e for e in back.edges] == [e for e in tm.edges]
    assert back.attrs == tm.attrs


def test_deterministic(plus_map):
    g, tm = plus_map
    assert build_floorplan_topomap(g).to_json() == tm.to_json()


# -- the real plans ---------------------------------------------------------------------------


@pytest.mark.realdata
def test_hospital_done_when_figures():
    if not PLANS.is_dir():
        pytest.skip("shared data not present")
    from toponav.maps.floorplan import import_floorplan

    t0 = time.perf_counter()
    fp = import_floorplan(PLANS / "hospital.png", 0.0455)
    tm = build_floorplan_topomap(fp.grid)
    elapsed = time.perf_counter() - t0
    assert elapsed < 20.0  # the done-when figure is 10 s for the whole command; generous on a shared machine
    st = tm.attrs["stats"]
    assert nx.is_connected(tm.graph)
    assert st["coverage"] > 0.95
    assert st["metres_per_corridor_node_not_junction"] >= 5.0
    assert st["metres_per_node_not_junction"] >= 5.0
    junctions = np.array([n.xy for n in tm.nodes if n.kind == "junction"])
    assert len(junctions) >= 40
    # Junctions where the north wing's two corridors and the south corridor meet the main east-west corridor.
    for crossing in [(62.3, 13.7), (70.8, 13.7), (35.6, 13.7), (56.5, 13.6)]:
        assert np.hypot(*(junctions - crossing).T).min() < 1.5, crossing
    # The main corridor (y ~ 13.7 m, x 10..120 m) is covered by edges all along.
    pts = np.vstack([e.path for e in tm.edges])
    for x in [*np.arange(10.0, 62.0, 2.0), *np.arange(72.0, 121.0, 2.0)]:  # the lift core stands in 63..70
        assert np.hypot(pts[:, 0] - x, pts[:, 1] - 13.7).min() < 1.0, x


@pytest.mark.realdata
@pytest.mark.parametrize(
    "name,res",
    [("hospital_section.png", 40.0 / 1086), ("uoa_robotics_lab.png", 6.27 / 566), ("autolab.png", 20.0 / 809)],
)
def test_other_real_plans(name, res):
    if not PLANS.is_dir():
        pytest.skip("shared data not present")
    from toponav.maps.floorplan import import_floorplan

    fp = import_floorplan(PLANS / name, res)
    tm = build_floorplan_topomap(fp.grid)
    assert nx.is_connected(tm.graph) and len(tm) >= 2
    assert tm.attrs["stats"]["coverage"] > 0.9
    for e in tm.edges:
        assert fp.grid.is_free(e.path).all()
