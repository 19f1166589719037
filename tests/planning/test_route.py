import networkx as nx
import numpy as np
import pytest

from toponav.core.errors import ConfigError, NoRoute, UnknownName
from toponav.planning.route import EDGE_COSTS, CSRGraph, plan_route
from toponav.topology.graph import TopoMap


def random_map(
    seed: int, n: int = 60, p_edge: float = 0.08, curvy: bool = True, directed: bool = False
) -> TopoMap:
    rng = np.random.default_rng(seed)
    m = TopoMap(directed=directed)
    pts = rng.uniform(0.0, 20.0, size=(n, 2))
    for i, p in enumerate(pts):
        m.add_node(f"n{i}", (p[0], p[1], 0.0))
    for i in range(n):
        for j in range(n):
            if i == j or (not directed and j < i) or rng.random() > p_edge:
                continue
            a, b = pts[i], pts[j]
            if curvy and rng.random() < 0.5:
                # A bent polyline: longer than the straight segment.
                mid = 0.5 * (a + b) + rng.normal(0.0, 1.0, 2)
                m.add_edge(f"n{i}", f"n{j}", path=np.stack([a, mid, b]), cost=float(rng.uniform(0.1, 5.0)))
            else:
                m.add_edge(f"n{i}", f"n{j}", cost=float(rng.uniform(0.1, 5.0)))
    return m


def nx_length(m: TopoMap, s: str, t: str, weight: str) -> float | None:
    try:
        return nx.shortest_path_length(m.graph, s, t, weight=weight)
    except nx.NetworkXNoPath:
        return None


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("heuristic", [True, False])
@pytest.mark.parametrize("cost", ["length", "cost"])
def test_optimal_against_networkx(seed, heuristic, cost):
    m = random_map(seed)
    rng = np.random.default_rng(100 + seed)
    ids = m.node_ids
    checked = 0
    for _ in range(40):
        s, t = rng.choice(ids, 2, replace=False)
        ref = nx_length(m, s, t, cost)
        if ref is None:
            with pytest.raises(NoRoute):
                plan_route(m, s, t, cost=cost, heuristic=heuristic)
            continue
        r = plan_route(m, s, t, cost=cost, heuristic=heuristic)
        assert r.cost == pytest.approx(ref, rel=1e-12, abs=1e-12)
        assert r.nodes[0] == s and r.nodes[-1] == t
        # The route is a real walk whose edge costs add up to the reported cost.
        total = sum(m.graph.edges[u, v][cost] for u, v in zip(r.nodes, r.nodes[1:]))
        assert total == pytest.approx(r.cost, rel=1e-12)
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("seed", [5, 6])
def test_directed_optimal(seed):
    m = random_map(seed, n=40, p_edge=0.1, directed=True)
    rng = np.random.default_rng(seed)
    for _ in range(30):
        s, t = rng.choice(m.node_ids, 2, replace=False)
        ref = nx_length(m, s, t, "length")
        for h in (True, False):
            if ref is None:
                with pytest.raises(NoRoute):
                    plan_route(m, s, t, heuristic=h)
            else:
                assert plan_route(m, s, t, heuristic=h).cost == pytest.approx(ref, rel=1e-12)


def test_astar_settles_fewer_nodes_on_a_grid_graph():
    m = TopoMap()
    k = 30
    for i in range(k):
        for j in range(k):
            m.add_node(f"{i},{j}", (float(i), float(j), 0.0))
    for i in range(k):
        for j in range(k):
            if i + 1 < k:
                m.add_edge(f"{i},{j}", f"{i + 1},{j}")
            if j + 1 < k:
                m.add_edge(f"{i},{j}", f"{i},{j + 1}")
    csr = CSRGraph.from_topomap(m)
    assert csr.hscale == pytest.approx(1.0)
    r_a = plan_route(m, "0,15", "29,15", heuristic=True)
    settled_a = csr.last_settled
    r_d = plan_route(m, "0,15", "29,15", heuristic=False)
    settled_d = csr.last_settled
    assert r_a.cost == pytest.approx(29.0) and r_d.cost == pytest.approx(29.0)
    assert settled_a < settled_d / 4


def test_no_route_on_disconnected_graph_names_nodes():
    m = TopoMap()
    for i, p in enumerate([(0, 0), (1, 0), (5, 5), (6, 5)]):
        m.add_node(f"n{i}", (*p, 0.0))
    m.add_edge("n0", "n1")
    m.add_edge("n2", "n3")
    for h in (True, False):
        with pytest.raises(NoRoute, match="'n0'.*'n3'"):
            plan_route(m, "n0", "n3", heuristic=h)
    assert plan_route(m, "n2", "n3").nodes == ["n2", "n3"]


def test_unknown_node_and_cost():
    m = random_map(0, n=5)
    with pytest.raises(UnknownName, match="nope"):
        plan_route(m, "nope", "n1")
    with pytest.raises(UnknownName, match="n99"):
        plan_route(m, "n0", "n99")
    with pytest.raises(UnknownName, match="edge cost"):
        plan_route(m, "n0", "n1", cost="bogus")


def test_path_orientation_and_join():
    m = TopoMap()
    m.add_node("a", (0.0, 0.0, 0.0))
    m.add_node("b", (2.0, 0.0, 0.0))
    m.add_node("c", (2.0, 2.0, 0.0))
    # a-b stored from a; c-b stored from c (so it is traversed backwards): the route must flip it.
    m.add_edge("a", "b", path=[[0.0, 0.0], [1.0, -0.5], [2.0, 0.0]])
    m.add_edge("c", "b", path=[[2.0, 2.0], [2.5, 1.0], [2.0, 0.0]])
    r = plan_route(m, "a", "c")
    assert r.nodes == ["a", "b", "c"]
    expected = np.array([[0.0, 0.0], [1.0, -0.5], [2.0, 0.0], [2.5, 1.0], [2.0, 2.0]])
    np.testing.assert_array_equal(r.path, expected)
    r_back = plan_route(m, "c", "a")
    np.testing.assert_array_equal(r_back.path, expected[::-1])
    assert r.length == pytest.approx(m.edge("a", "b").length + m.edge("b", "c").length)
    # The polyline is continuous: its length equals the route length.
    seg = np.diff(r.path, axis=0)
    assert np.hypot(*seg.T).sum() == pytest.approx(r.length)


def test_trivial_route():
    m = random_map(1, n=4)
    r = plan_route(m, "n2", "n2")
    assert r.nodes == ["n2"] and r.cost == 0.0 and r.path.shape == (1, 2)


def test_time_cost_and_cache_invalidation():
    m = TopoMap()
    m.add_node("a", (0.0, 0.0, 0.0))
    m.add_node("b", (10.0, 0.0, 0.0))
    m.add_node("c", (5.0, 5.0, 0.0))
    m.add_edge("a", "b", speed=0.2)  # short but slow
    m.add_edge("a", "c", speed=2.0)
    m.add_edge("c", "b", duration=3.0)
    assert plan_route(m, "a", "b").nodes == ["a", "b"]
    r = plan_route(m, "a", "b", cost="time")
    assert r.nodes == ["a", "c", "b"]
    assert r.cost == pytest.approx(np.hypot(5, 5) / 2.0 + 3.0)
    assert sorted(EDGE_COSTS.names()) == ["cost", "length", "time"]
    csr1 = CSRGraph.from_topomap(m)
    assert CSRGraph.from_topomap(m) is csr1
    m.with_edge("a", "b", length=100.0)
    assert CSRGraph.from_topomap(m) is not csr1
    assert plan_route(m, "a", "b").nodes == ["a", "c", "b"]


def test_heuristic_admissible_when_costs_are_small():
    # Costs far below the euclidean distance: the heuristic must scale down, not mislead A*.
    m = random_map(7, n=50)
    for e in m.edges:
        m.with_edge(e.source, e.target, cost=0.01 * e.length)
    rng = np.random.default_rng(7)
    for _ in range(30):
        s, t = rng.choice(m.node_ids, 2, replace=False)
        ref = nx_length(m, s, t, "cost")
        if ref is not None:
            assert plan_route(m, s, t, cost="cost").cost == pytest.approx(ref, rel=1e-12)


def test_from_arrays_and_distances():
    rng = np.random.default_rng(3)
    n = 200
    s = rng.integers(0, n, 600)
    t = rng.integers(0, n, 600)
    keep = s != t
    s, t = s[keep], t[keep]
    w = rng.uniform(0.0, 3.0, len(s))
    g = CSRGraph.from_arrays(n, s, t, w)
    G = nx.Graph()
    G.add_nodes_from(range(n))
    for a, b, c in zip(s, t, w):
        if not G.has_edge(a, b) or G.edges[a, b]["weight"] > c:
            G.add_edge(int(a), int(b), weight=float(c))
    ref = nx.single_source_dijkstra_path_length(G, 0)
    d = g.distances(0)
    for v in range(n):
        if v in ref:
            assert d[v] == pytest.approx(ref[v], rel=1e-12, abs=1e-12)
        else:
            assert np.isinf(d[v])
    cost, arcs = g.shortest_path(0, int(max(ref, key=ref.get)))
    assert cost == pytest.approx(max(ref.values()))
    assert g.weights[arcs].sum() == pytest.approx(cost)
    with pytest.raises(ConfigError):
        CSRGraph.from_arrays(3, [0], [1], [-1.0])
