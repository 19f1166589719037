"""Route queries on grid-like road graphs against networkx, igraph and rustworkx.

Each graph (:func:`~toponav.eval.perf.maps.road_graph`) is built once per
library, outside the timing; a query is one point-to-point shortest path
between two random nodes of the largest component, path included. Each
library runs its fastest point-to-point search: toponav A* on its CSR graph
(:class:`~toponav.planning.route.CSRGraph`), networkx bidirectional
Dijkstra, igraph ``get_shortest_path`` (Dijkstra) and rustworkx
``dijkstra_shortest_paths`` with a target (both stop at the target). The
figure is the median over the pairs; every peer's path cost is checked
against toponav's. Building toponav's CSR graph from the edge arrays is
reported beside rustworkx's graph construction from the same edge list.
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


def _median_query(fn, pairs) -> tuple[float, list[float]]:
    times = []
    costs = []
    for a, b in pairs:
        t0 = time.perf_counter()
        c = fn(int(a), int(b))
        times.append(time.perf_counter() - t0)
        costs.append(c)
    return float(np.median(times)), costs


def _path_cost(w: dict, nodes) -> float:
    return float(sum(w[(min(u, v), max(u, v))] for u, v in zip(nodes[:-1], nodes[1:])))


def _peers(n, s, t, w):
    """``name -> (build, query)``: ``query(a, b) -> cost`` on the built graph."""
    out = {}
    nx = optional_import("networkx")
    if nx is not None:

        def build_nx():
            g = nx.Graph()
            g.add_nodes_from(range(n))
            g.add_weighted_edges_from(zip(s.tolist(), t.tolist(), w.tolist()))
            return lambda a, b: nx.bidirectional_dijkstra(g, a, b)[0]

        out["networkx"] = build_nx
    else:
        out["networkx"] = None
    ig = optional_import("igraph")
    if ig is not None:

        def build_ig():
            g = ig.Graph(n=n, edges=np.column_stack([s, t]).tolist())
            g.es["weight"] = w.tolist()
            wl = np.asarray(w)

            def q(a, b):
                e = g.get_shortest_path(a, b, weights="weight", output="epath")
                return float(wl[e].sum())

            return q

        out["igraph"] = build_ig
    else:
        out["igraph"] = None
    rx = optional_import("rustworkx")
    if rx is not None:

        def build_rx():
            g = rx.PyGraph(multigraph=False)
            g.add_nodes_from(range(n))
            g.add_edges_from(list(zip(s.tolist(), t.tolist(), w.tolist())))
            lookup = {(min(u, v), max(u, v)): c for u, v, c in zip(s.tolist(), t.tolist(), w.tolist())}

            def q(a, b):
                p = rx.dijkstra_shortest_paths(g, a, target=b, weight_fn=float)
                return _path_cost(lookup, list(p[b])) if a != b else 0.0

            return q

        out["rustworkx"] = build_rx
    else:
        out["rustworkx"] = None
    return out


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
            t_ours, c_ours = _median_query(lambda a, b: g.shortest_path(a, b)[0], pairs)
        ms = t_ours * 1e3
        peers = _peers(n, s, t, w)
        for name in ("networkx", "igraph", "rustworkx"):
            build = peers[name]
            bench = f"route query, road grid {n} nodes ({label}), median of {len(pairs)} pairs"
            if build is None:
                out.append(compare(bench, "ms", ms, name, None, higher_is_better=False, min_speedup=1.0, goal="faster"))
                continue
            k = len(pairs)
            if name == "networkx" and n >= 1_000_000:
                k = min(k, profile.networkx_max_pairs_large)
            progress(f"route: {name}, {n} nodes, {k} pairs")
            try:
                q = build()
                q(int(pairs[0, 0]), int(pairs[0, 1]))
                t_p, c_p = _median_query(q, pairs[:k])
            except Exception as exc:
                out.append(
                    compare(
                        bench,
                        "ms",
                        ms,
                        name,
                        None,
                        higher_is_better=False,
                        min_speedup=1.0,
                        goal="faster",
                        note=peer_failed(exc),
                    )
                )
                continue
            same = all(abs(a - b) <= 1e-9 * max(1.0, a) for a, b in zip(c_ours[:k], c_p))
            note = "same path costs" if same else "PATH COSTS DIFFER"
            if k < len(pairs):
                note += f"; {name} timed on the first {k} pairs only"
            out.append(
                compare(
                    bench,
                    "ms",
                    ms,
                    name,
                    t_p * 1e3,
                    higher_is_better=False,
                    min_speedup=1.0,
                    goal="faster",
                    note=note,
                    also=same,
                )
            )
        if n >= 1_000_000:
            out.append(
                absolute(
                    f"route query, road grid {n} nodes ({label}), median of {len(pairs)} pairs",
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
