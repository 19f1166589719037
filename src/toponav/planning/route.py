"""Route search over a :class:`~toponav.topology.graph.TopoMap`.

The map is compiled once per (map version, edge cost) into a :class:`CSRGraph`
(``indptr``, ``indices``, ``weights``) searched by a numba Dijkstra or A* (4-ary
heap). The A* heuristic is ``k * |p - p_goal|`` with ``k`` the largest factor
for which ``k * |p_u - p_v| <= w(u, v)`` on every arc, so it is admissible and
consistent for any non-negative edge cost (``k >= 1`` for ``length`` when
every edge is at least as long as the straight line between its nodes).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from toponav.core.errors import ConfigError, NoRoute, UnknownName
from toponav.core.registry import Registry
from toponav.planning import _route_kernels as K
from toponav.topology.graph import Edge, TopoMap

EdgeCost = Callable[[Edge], float]

EDGE_COSTS: Registry[EdgeCost] = Registry("edge cost")

DEFAULT_SPEED = 1.0
"""Speed [m/s] the ``time`` cost assumes on edges with neither ``duration`` nor ``speed``."""


@EDGE_COSTS.register("length")
def length_cost(edge: Edge) -> float:
    """Edge length [m]."""
    return edge.length


@EDGE_COSTS.register("cost")
def stored_cost(edge: Edge) -> float:
    """The edge's own ``cost`` (its length unless set)."""
    return edge.cost


@EDGE_COSTS.register("time")
def time_cost(edge: Edge) -> float:
    """Traversal time [s]: ``attrs["duration"]`` if present, else ``length / attrs["speed"]``.

    Edges with neither are taken at :data:`DEFAULT_SPEED`.
    """
    if "duration" in edge.attrs:
        return float(edge.attrs["duration"])
    speed = float(edge.attrs.get("speed", DEFAULT_SPEED))
    if not speed > 0.0:
        raise ConfigError(f"edge {edge.source!r} - {edge.target!r}: speed must be positive, got {speed!r}")
    return edge.length / speed


def _cost_fn(cost: str | EdgeCost) -> EdgeCost:
    if callable(cost):
        return cost
    return EDGE_COSTS.get(cost)


class CSRGraph:
    """A graph in compressed sparse row form, with a reusable search workspace.

    Parameters
    ----------
    indptr
        ``(n + 1,)`` int64: the arcs leaving node ``u`` are ``indptr[u]:indptr[u + 1]``.
    indices
        ``(m,)`` int32 arc heads.
    weights
        ``(m,)`` float64 non-negative arc weights.
    xy
        ``(n, 2)`` node positions [m] for the A* heuristic, or None (no heuristic).
    arc_edge
        ``(m,)`` int64 index of the map edge each arc comes from (-1: none).
    ids
        Node ids, by index; None for a graph built from arrays without ids.
    edges
        The map edges that ``arc_edge`` indexes.

    Notes
    -----
    Queries reuse work arrays held by the graph and are serialised by a lock,
    so one graph is safe to share between threads but answers one query at a
    time.
    """

    def __init__(
        self,
        indptr: np.ndarray,
        indices: np.ndarray,
        weights: np.ndarray,
        xy: np.ndarray | None = None,
        *,
        arc_edge: np.ndarray | None = None,
        ids: Sequence[str] | None = None,
        edges: Sequence[Edge] = (),
    ) -> None:
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int64)
        self.indices = np.ascontiguousarray(indices, dtype=np.int32)
        self.weights = np.ascontiguousarray(weights, dtype=np.float64)
        n = len(self.indptr) - 1
        m = len(self.indices)
        if n < 0 or self.indptr[0] != 0 or self.indptr[-1] != m or np.any(np.diff(self.indptr) < 0):
            raise ConfigError("CSR indptr must start at 0, be non-decreasing and end at len(indices)")
        if self.weights.shape != (m,):
            raise ConfigError(f"CSR weights must have shape ({m},), got {self.weights.shape}")
        if m and (self.indices.min() < 0 or self.indices.max() >= n):
            raise ConfigError(f"CSR indices must lie in [0, {n})")
        if m and not (np.all(self.weights >= 0.0) and np.all(np.isfinite(self.weights))):
            raise ConfigError("CSR weights must be finite and non-negative")
        self.n = n
        self.m = m
        self.arc_tail = K.arc_tails(self.indptr, np.empty(m, dtype=np.int32))
        if xy is None:
            self.xs = np.zeros(n)
            self.ys = np.zeros(n)
            self.hscale = 0.0
        else:
            p = np.asarray(xy, dtype=np.float64)
            if p.shape != (n, 2):
                raise ConfigError(f"CSR node positions must have shape ({n}, 2), got {p.shape}")
            self.xs = np.ascontiguousarray(p[:, 0])
            self.ys = np.ascontiguousarray(p[:, 1])
            self.hscale = self._heuristic_scale()
        self.arc_edge = (
            np.full(m, -1, dtype=np.int64)
            if arc_edge is None
            else np.ascontiguousarray(arc_edge, dtype=np.int64)
        )
        self.ids = list(ids) if ids is not None else None
        self.index = {nid: i for i, nid in enumerate(self.ids)} if self.ids is not None else None
        self.edges = list(edges)
        self._lock = threading.Lock()
        self._g = np.empty(n, dtype=np.float64)
        self._pred = np.empty(n, dtype=np.int64)
        self._stamp = np.zeros(n, dtype=np.int64)
        self._qid = 0
        self._heap_keys = np.empty(m + 1, dtype=np.float64)
        self._heap_vals = np.empty(m + 1, dtype=np.int32)
        self.last_settled = 0
        """Nodes settled by the last query (a measure of search effort)."""

    def _heuristic_scale(self) -> float:
        if self.m == 0:
            return 0.0
        k = float(K.min_weight_per_length(self.indptr, self.indices, self.weights, self.xs, self.ys))
        # A little slack absorbs float rounding in the triangle inequality.
        return k * (1.0 - 1e-9) if np.isfinite(k) else 0.0

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        n: int,
        sources,
        targets,
        weights,
        xy=None,
        *,
        directed: bool = False,
        ids: Sequence[str] | None = None,
    ) -> CSRGraph:
        """Build from an edge list.

        Parameters
        ----------
        n
            Number of nodes.
        sources, targets
            ``(E,)`` endpoint indices.
        weights
            ``(E,)`` non-negative weights.
        xy
            ``(n, 2)`` positions [m] for the A* heuristic, or None.
        directed
            When False every edge gives two arcs.
        """
        s = np.asarray(sources, dtype=np.int64).reshape(-1)
        t = np.asarray(targets, dtype=np.int64).reshape(-1)
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if not (len(s) == len(t) == len(w)):
            raise ConfigError("sources, targets and weights must have the same length")
        if len(s) and (min(s.min(), t.min()) < 0 or max(s.max(), t.max()) >= n):
            raise ConfigError(f"edge endpoints must lie in [0, {n})")
        m = len(s) if directed else 2 * len(s)
        indptr = np.empty(n + 1, dtype=np.int64)
        indices = np.empty(m, dtype=np.int32)
        arc_w = np.empty(m, dtype=np.float64)
        arc_edge = np.empty(m, dtype=np.int64)
        # One O(E) counting sort (a stable sort of the arcs by tail), no temporaries.
        K.csr_from_edges(int(n), s, t, w, bool(directed), indptr, indices, arc_w, arc_edge)
        return cls(indptr, indices, arc_w, xy, arc_edge=arc_edge, ids=ids)

    @classmethod
    def from_topomap(cls, topomap: TopoMap, cost: str | EdgeCost = "length") -> CSRGraph:
        """The search graph of ``topomap`` under ``cost``, built once per map version and cost.

        Parameters
        ----------
        cost
            A name in :data:`EDGE_COSTS` or a function ``Edge -> float`` (>= 0).
        """
        fn = _cost_fn(cost)
        return topomap.derived(("csr", cost), lambda m: cls._build(m, fn))

    @classmethod
    def _build(cls, topomap: TopoMap, fn: EdgeCost) -> CSRGraph:
        ids = topomap.node_ids
        index = {nid: i for i, nid in enumerate(ids)}
        edges = topomap.edges
        ne = len(edges)
        s = np.empty(ne, dtype=np.int64)
        t = np.empty(ne, dtype=np.int64)
        w = np.empty(ne, dtype=np.float64)
        for i, e in enumerate(edges):
            s[i] = index[e.source]
            t[i] = index[e.target]
            c = float(fn(e))
            if not (c >= 0.0 and np.isfinite(c)):
                raise ConfigError(
                    f"edge {e.source!r} - {e.target!r}: cost must be finite and >= 0, got {c!r}"
                )
            w[i] = c
        xy = topomap.positions() if ids else np.zeros((0, 2))
        g = cls.from_arrays(len(ids), s, t, w, xy, directed=topomap.directed, ids=ids)
        g.edges = edges
        return g

    # -- queries ----------------------------------------------------------------------
    def _next_qid(self) -> int:
        self._qid += 1
        return self._qid

    def _run(self, source: int, target: int, hscale: float) -> int:
        while True:
            qid = self._next_qid()
            status, settled = K.csr_search(
                self.indptr, self.indices, self.weights, self.xs, self.ys, hscale, source, target,
                self._g, self._pred, self._stamp, qid, self._heap_keys, self._heap_vals,
            )  # fmt: skip
            self.last_settled = int(settled)
            if status != K.HEAP_FULL:
                return int(status)
            grow = 2 * len(self._heap_keys)
            self._heap_keys = np.empty(grow, dtype=np.float64)
            self._heap_vals = np.empty(grow, dtype=np.int32)

    def _check(self, i: int) -> int:
        i = int(i)
        if not 0 <= i < self.n:
            raise UnknownName(f"node index {i} is outside [0, {self.n})")
        return i

    def shortest_path(self, source: int, target: int, heuristic: bool = True) -> tuple[float, np.ndarray]:
        """Cheapest path between node indices.

        Parameters
        ----------
        heuristic
            A* with the euclidean heuristic when True (and positions are
            known), plain Dijkstra otherwise; both return an optimal path.

        Returns
        -------
        cost, arcs
            Total weight and ``(K,)`` arc indices from ``source`` to ``target``
            (empty when they coincide).

        Raises
        ------
        NoRoute
            When ``target`` is unreachable from ``source``.
        """
        source, target = self._check(source), self._check(target)
        with self._lock:
            status = self._run(source, target, self.hscale if heuristic else 0.0)
            if status != K.FOUND:
                raise NoRoute(f"no route from node {source} to node {target}")
            cost = float(self._g[target])
            arcs = K.trace_arcs(self._pred, self.arc_tail, target)
        return cost, arcs

    def distances(self, source: int) -> np.ndarray:
        """``(n,)`` cheapest cost from ``source`` to every node (inf: unreachable)."""
        source = self._check(source)
        with self._lock:
            self._run(source, -1, 0.0)
            reached = self._stamp >= 2 * self._qid
            return np.where(reached, self._g, np.inf)

    def arc_nodes(self, source: int, arcs: np.ndarray) -> np.ndarray:
        """Node indices ``(K + 1,)`` visited by a path of ``arcs`` from ``source``."""
        return np.concatenate([[source], self.indices[arcs]]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class Route:
    """A route through a topological map.

    Parameters
    ----------
    nodes
        Node ids from start to goal, both included.
    cost
        Total cost under the cost the route was planned with.
    path
        ``(M, 2)`` polyline [m] in the ``map`` frame: the edges' paths,
        oriented from start to goal and joined.
    edges
        The traversed edges, as stored in the map (see :meth:`Edge.path_from`).
    length
        Total length [m] of the traversed edges.
    """

    nodes: list[str]
    cost: float
    path: np.ndarray
    edges: list[Edge] = field(default_factory=list)
    length: float = 0.0


def _join(paths: list[np.ndarray]) -> np.ndarray:
    parts = [paths[0]]
    for p in paths[1:]:
        # Consecutive edges meet at a node: drop the repeated junction point.
        if len(p) and np.allclose(p[0], parts[-1][-1], rtol=0.0, atol=1e-9):
            p = p[1:]
        parts.append(p)
    return np.concatenate(parts, axis=0)


def plan_route(
    topomap: TopoMap,
    start_id: str,
    goal_id: str,
    cost: str | EdgeCost = "length",
    heuristic: bool = True,
) -> Route:
    """Cheapest route between two nodes of ``topomap``.

    Parameters
    ----------
    start_id, goal_id
        Node ids (use :meth:`TopoMap.place` to resolve a place name).
    cost
        Edge cost: a name in :data:`EDGE_COSTS` (``length``, ``cost``,
        ``time``) or a function ``Edge -> float``.
    heuristic
        A* (True) or Dijkstra (False); the result is optimal either way.

    Raises
    ------
    UnknownName
        When a node id or the cost name is unknown.
    NoRoute
        When the goal cannot be reached from the start.
    """
    csr = CSRGraph.from_topomap(topomap, cost)
    assert csr.index is not None
    try:
        s = csr.index[start_id]
    except KeyError:
        raise UnknownName(f"no start node {start_id!r} in the map ({len(topomap)} nodes)") from None
    try:
        t = csr.index[goal_id]
    except KeyError:
        raise UnknownName(f"no goal node {goal_id!r} in the map ({len(topomap)} nodes)") from None
    try:
        total, arcs = csr.shortest_path(s, t, heuristic=heuristic)
    except NoRoute:
        raise NoRoute(
            f"no route from node {start_id!r} to node {goal_id!r}: they are not connected"
        ) from None
    if len(arcs) == 0:
        return Route([start_id], 0.0, topomap.node(start_id).xy[None, :].copy(), [], 0.0)
    ids = csr.ids
    assert ids is not None
    tails = csr.arc_tail[arcs]
    heads = csr.indices[arcs]
    edges = [csr.edges[i] for i in csr.arc_edge[arcs]]
    paths = [e.path_from(ids[u]) for e, u in zip(edges, tails)]
    nodes = [ids[int(tails[0])]] + [ids[int(v)] for v in heads]
    return Route(nodes, total, _join(paths), edges, float(sum(e.length for e in edges)))
