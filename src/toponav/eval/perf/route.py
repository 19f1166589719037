"""Route queries on grid-like road graphs against networkx, igraph and rustworkx, algorithm for algorithm.

Each graph (:func:`~toponav.eval.perf.maps.road_graph`) is built once per
library, outside the timing; a query is one point-to-point shortest path
between two random nodes of the largest component, path included. Two sets
of rows, each search against the same search:

- **A***, with the same admissible heuristic on every side (the euclidean
  distance between the nodes' positions times the smallest weight per metre
  of the graph, the one toponav derives): toponav's
  :class:`~toponav.planning.route.CSRGraph` ``shortest_path``, networkx
  ``astar_path``, igraph ``get_shortest_path_astar`` and rustworkx
  ``astar_shortest_path`` (the peers' heuristics are Python callables: that is
  their API).
- **Dijkstra** (``shortest_path(heuristic=False)``), against networkx
  ``bidirectional_dijkstra`` (its fastest point-to-point Dijkstra), igraph
  ``get_shortest_path`` and rustworkx ``dijkstra_shortest_paths`` with a
  target (both stop there).

The timed query returns the path; summing a peer's path cost is done after
the timing. Every path cost, toponav's A* and Dijkstra included, is checked
against toponav's Dijkstra. The slow peers (every A*, networkx's Dijkstra)
run on the first ``networkx_max_pairs_large`` pairs only at 10^6 nodes, and
their rows give toponav's median over the same pairs.
Building toponav's CSR graph from the edge arrays is reported beside
rustworkx's graph construction from the same edge list.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import (
    Profile,
    Result,
    absolute,
    compare,
    median_time,
    optional_import,
    peer_failed,
    threads,
)
from toponav.eval.perf.maps import largest_component, road_graph
from toponav.planning.route import CSRGraph

GOAL_1M_MS = 50.0
PEERS = ("networkx", "igraph", "rustworkx")


def _median_query(fn, pairs) -> tuple[float, list, list[float]]:
    """Median wall time [s] of ``fn(a, b)`` over ``pairs``, what each call returned, each call's time."""
    times = []
    outs = []
    for a, b in pairs:
        t0 = time.perf_counter()
        r = fn(int(a), int(b))
        times.append(time.perf_counter() - t0)
        outs.append(r)
    return float(np.median(times)), outs, times


def _node_path_cost(w: dict, nodes) -> float:
    return float(sum(w[(min(u, v), max(u, v))] for u, v in zip(nodes[:-1], nodes[1:])))


def _peer_queries(name: str, n, s, t, w, xy, hscale):
    """``{"astar": (query, cost_of), "dijkstra": (query, cost_of)}`` on the peer's graph (built here):
    ``query(a, b)`` returns the peer's path, ``cost_of(path)`` its cost (not timed)."""
    lookup = {(min(u, v), max(u, v)): c for u, v, c in zip(s.tolist(), t.tolist(), w.tolist())}
    xs, ys = xy[:, 0].tolist(), xy[:, 1].tolist()

    def h(u: int, v: int) -> float:
        return hscale * ((xs[u] - xs[v]) ** 2 + (ys[u] - ys[v]) ** 2) ** 0.5

    def by_nodes(path) -> float:
        return _node_path_cost(lookup, list(path))

    if name == "networkx":
        nx = optional_import("networkx")
        g = nx.Graph()
        g.add_nodes_from(range(n))
        g.add_weighted_edges_from(zip(s.tolist(), t.tolist(), w.tolist()))
        return {
            "astar": (lambda a, b: nx.astar_path(g, a, b, heuristic=h, weight="weight"), by_nodes),
            "dijkstra": (lambda a, b: nx.bidirectional_dijkstra(g, a, b)[1], by_nodes),
        }
    if name == "igraph":
        ig = optional_import("igraph")
        g = ig.Graph(n=n, edges=np.column_stack([s, t]).tolist())
        g.es["weight"] = w.tolist()
        wl = np.asarray(w)

        def by_edges(epath) -> float:
            return float(wl[epath].sum())

        return {
            "astar": (
                lambda a, b: g.get_shortest_path_astar(
                    a, b, lambda _g, u, v: h(u, v), weights="weight", output="epath"
                ),
                by_edges,
            ),
            "dijkstra": (lambda a, b: g.get_shortest_path(a, b, weights="weight", output="epath"), by_edges),
        }
    rx = optional_import("rustworkx")
    g = rx.PyGraph(multigraph=False)
    g.add_nodes_from(range(n))
    g.add_edges_from(list(zip(s.tolist(), t.tolist(), w.tolist())))

    def rx_astar(a, b):
        return list(rx.astar_shortest_path(g, a, lambda d: d == b, float, lambda d: h(d, b)))

    def rx_dijkstra(a, b):
        return list(rx.dijkstra_shortest_paths(g, a, target=b, weight_fn=float)[b]) if a != b else [a]

    return {"astar": (rx_astar, by_nodes), "dijkstra": (rx_dijkstra, by_nodes)}


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    out: list[Result] = []
    rx = optional_import("rustworkx")
    for size in profile.route_sizes:
        n, s, t, w, xy = road_graph(size, seed=5)
        label = f"{n:.0e}".replace("e+0", "e") if n >= 10_000 else str(n)
        progress(f"route: toponav, {n} nodes")
        with threads(1):
            t_build = median_time(lambda: CSRGraph.from_arrays(n, s, t, w, xy), max(1, profile.repeats // 2), warmup=1)
            g = CSRGraph.from_arrays(n, s, t, w, xy)
            comp = largest_component(n, s, t)
            rng = np.random.default_rng(11)
            pairs = comp[rng.integers(0, comp.size, (profile.route_pairs, 2))]
            g.shortest_path(int(pairs[0, 0]), int(pairs[0, 1]))  # compile / warm up
            ours = {
                "astar": _median_query(lambda a, b: g.shortest_path(a, b)[0], pairs),
                "dijkstra": _median_query(lambda a, b: g.shortest_path(a, b, heuristic=False)[0], pairs),
            }
        ref = ours["dijkstra"][1]
        same_ours = all(abs(a - b) <= 1e-9 * max(1.0, b) for a, b in zip(ours["astar"][1], ref))
        hscale = g.hscale
        queries: dict[str, dict | None] = {}
        notes: dict[str, str] = {}
        for name in PEERS:
            if optional_import({"networkx": "networkx", "igraph": "igraph", "rustworkx": "rustworkx"}[name]) is None:
                queries[name] = None
                continue
            try:
                queries[name] = _peer_queries(name, n, s, t, w, xy, hscale)
            except Exception as exc:
                queries[name] = None
                notes[name] = peer_failed(exc)
        for algo, words in (("astar", "A*"), ("dijkstra", "Dijkstra")):
            t_ours, c_ours, each = ours[algo]
            ms = t_ours * 1e3
            bench = f"route query {words}, road grid {n} nodes ({label}), median of {len(pairs)} pairs"
            for name in PEERS:
                bidir = name == "networkx" and algo == "dijkstra"
                peer_name = f"{name} {words}" + (" (bidirectional)" if bidir else "")
                goal = f"faster than {name}'s {words}, same path costs"
                q = queries[name]
                if q is None:
                    out.append(
                        compare(bench, "ms", ms, peer_name, None, higher_is_better=False, min_speedup=1.0, goal=goal,
                                note=notes.get(name, ""))
                    )  # fmt: skip
                    continue
                k = len(pairs)
                slow = (algo == "astar" or name == "networkx") and n >= 1_000_000
                if slow:
                    k = min(k, profile.networkx_max_pairs_large)
                progress(f"route: {name} {words}, {n} nodes, {k} pairs")
                query, cost_of = q[algo]
                try:
                    query(int(pairs[0, 0]), int(pairs[0, 1]))
                    t_p, paths, _ = _median_query(query, pairs[:k])
                    c_p = [cost_of(p) for p in paths]
                except Exception as exc:
                    out.append(
                        compare(bench, "ms", ms, peer_name, None, higher_is_better=False, min_speedup=1.0, goal=goal,
                                note=peer_failed(exc))
                    )  # fmt: skip
                    continue
                same = same_ours and all(abs(a - b) <= 1e-9 * max(1.0, b) for a, b in zip(c_p, ref[:k]))
                note = "same path costs (toponav A*, Dijkstra and the peer)" if same else "PATH COSTS DIFFER"
                ms_k, bench_k = ms, bench
                if k < len(pairs):
                    # Both sides over the same pairs: toponav's median over the first k too.
                    ms_k = float(np.median(each[:k])) * 1e3
                    bench_k = f"route query {words}, road grid {n} nodes ({label}), median of the first {k} pairs"
                    note += f"; {name} too slow for all {len(pairs)} pairs"
                out.append(
                    compare(bench_k, "ms", ms_k, peer_name, t_p * 1e3, higher_is_better=False, min_speedup=1.0,
                            goal=goal, note=note, also=same)
                )  # fmt: skip
        if n >= 1_000_000:
            ms = ours["astar"][0] * 1e3
            out.append(
                absolute(
                    f"route query A*, road grid {n} nodes ({label}), median of {len(pairs)} pairs",
                    "ms",
                    ms,
                    f"<= {GOAL_1M_MS:g} ms",
                    ms <= GOAL_1M_MS,
                    note="Nav2 route server: 44 ms at 1e6 nodes (C++, published)",
                )
            )
        t_rx = None
        note = ""
        if rx is not None:
            try:
                lst = list(zip(s.tolist(), t.tolist(), w.tolist()))

                def build_rx(lst=lst):
                    G = rx.PyGraph(multigraph=False)
                    G.add_nodes_from(range(n))
                    G.add_edges_from(lst)

                t_rx = median_time(build_rx, max(1, profile.repeats // 2), warmup=0)
                note = "rustworkx from a Python edge list (its only bulk form)"
            except Exception as exc:
                note = peer_failed(exc)
        out.append(
            compare(
                f"CSR graph build from edge arrays, {n} nodes, {len(s)} edges",
                "ms",
                t_build * 1e3,
                "rustworkx PyGraph",
                None if t_rx is None else t_rx * 1e3,
                higher_is_better=False,
                note=note,
            )
        )
    return out
