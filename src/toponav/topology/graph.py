"""The topological map model: nodes with poses, edges with polylines, named places.

A :class:`TopoMap` wraps a :class:`networkx.Graph` (or ``DiGraph``) whose nodes
carry :class:`Node` objects and whose edges carry :class:`Edge` objects. Every
position is in the ``map`` frame (the prior map: plan, sketch or teach-run
odometry), in metres.

Serialised form (JSON, ``format: toponav.topomap``, ``version: 1``)::

    {"format": "toponav.topomap", "version": 1, "frame": "map", "directed": false,
     "nodes": [{"id": "n0", "name": "lab", "pose": [x, y, theta], "kind": "node",
                "radius": 0.0, ...attrs}],
     "edges": [{"source": "n0", "target": "n1", "length": 3.2, "cost": 3.2,
                "path": [[x, y], ...], ...attrs}],
     "attrs": {...}}

Python floats are written with their shortest exact repr, so a save/load round
trip gives back the same numbers bit for bit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Hashable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np

from toponav.core.errors import ConfigError, MapFormatError, UnknownName, UnknownPlace
from toponav.core.fileio import atomic_write_text
from toponav.core.textdoc import load_json

FORMAT = "toponav.topomap"
VERSION = 1

NODE_KEYS = frozenset({"id", "name", "pose", "kind", "radius"})
EDGE_KEYS = frozenset({"source", "target", "length", "cost", "path"})


def _as_pose(pose) -> np.ndarray:
    p = np.array(pose, dtype=np.float64).reshape(-1)
    if p.shape == (2,):
        p = np.append(p, 0.0)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ConfigError(f"a node pose must be three finite numbers (x, y, theta), got {pose!r}")
    if not -math.pi <= p[2] < math.pi:
        # Wrap only when needed: (a + pi) % 2pi - pi is not the identity on [-pi, pi) in floats.
        p[2] = (p[2] + math.pi) % (2.0 * math.pi) - math.pi
    p.setflags(write=False)
    return p


def _as_path(path) -> np.ndarray:
    p = np.array(path, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
        raise ConfigError(
            f"an edge path must be an (M, 2) array of finite points, M >= 1, got shape {p.shape}"
        )
    p.setflags(write=False)
    return p


def polyline_length(path) -> float:
    """Length [m] of a polyline ``(M, 2)``."""
    p = np.asarray(path, dtype=np.float64)
    if len(p) < 2:
        return 0.0
    if len(p) == 2:
        return math.hypot(p[1, 0] - p[0, 0], p[1, 1] - p[0, 1])
    d = np.diff(p, axis=0)
    return float(np.sum(np.hypot(d[:, 0], d[:, 1])))


@dataclass(frozen=True, eq=False)
class Node:
    """A node of the topological map.

    Parameters
    ----------
    id
        Unique identifier.
    pose
        ``(3,)`` pose ``(x, y, theta)`` in the ``map`` frame [m, m, rad].
    name
        Place name a user can ask for (``"kitchen"``), or None.
    kind
        Free tag: ``"node"``, ``"junction"``, ``"door"``, ``"place"``, ...
    radius
        Radius [m] of the node's region (0 for a point node).
    attrs
        Extra JSON-compatible attributes; keys must differ from the fields above.
    """

    id: str
    pose: np.ndarray
    name: str | None = None
    kind: str = "node"
    radius: float = 0.0
    attrs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise ConfigError(f"a node id must be a non-empty string, got {self.id!r}")
        if self.name is not None and (not isinstance(self.name, str) or not self.name):
            raise ConfigError(f"node {self.id!r}: name must be a non-empty string or None, got {self.name!r}")
        if not isinstance(self.kind, str):
            raise ConfigError(f"node {self.id!r}: kind must be a string, got {self.kind!r}")
        radius = float(self.radius)
        if not (radius >= 0.0 and math.isfinite(radius)):
            raise ConfigError(f"node {self.id!r}: radius must be >= 0, got {self.radius!r}")
        clash = NODE_KEYS.intersection(self.attrs)
        if clash:
            raise ConfigError(f"node {self.id!r}: attrs may not use the reserved keys {sorted(clash)}")
        object.__setattr__(self, "pose", _as_pose(self.pose))
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "attrs", dict(self.attrs))

    @property
    def xy(self) -> np.ndarray:
        """``(2,)`` position [m] in the ``map`` frame."""
        return self.pose[:2]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Node):
            return NotImplemented
        return (
            self.id == other.id
            and np.array_equal(self.pose, other.pose)
            and self.name == other.name
            and self.kind == other.kind
            and self.radius == other.radius
            and _same_attrs(self.attrs, other.attrs)
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Edge:
    """An edge of the topological map.

    Parameters
    ----------
    source, target
        Node ids; ``path`` runs from ``source`` to ``target``.
    length
        Length [m] of the edge along ``path``.
    cost
        Traversal cost (non-negative); None means ``length``.
    path
        ``(M, 2)`` polyline [m] in the ``map`` frame, from the source's position
        to the target's, endpoints included. Required when the edge is built
        by hand; :meth:`TopoMap.add_edge` fills in the straight segment.
    attrs
        Extra JSON-compatible attributes (``speed`` [m/s], ``duration`` [s], ...).
    """

    source: str
    target: str
    length: float
    cost: float | None = None
    path: np.ndarray | None = None
    attrs: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.source == self.target:
            raise ConfigError(f"edge {self.source!r} -> {self.target!r}: self-loops are not allowed")
        length = float(self.length)
        if not (length >= 0.0 and math.isfinite(length)):
            raise ConfigError(
                f"edge {self.source!r} -> {self.target!r}: length must be >= 0, got {self.length!r}"
            )
        cost = length if self.cost is None else float(self.cost)
        if not (cost >= 0.0 and math.isfinite(cost)):
            raise ConfigError(
                f"edge {self.source!r} -> {self.target!r}: cost must be >= 0, got {self.cost!r}"
            )
        if self.path is None:
            raise ConfigError(f"edge {self.source!r} -> {self.target!r}: a path (M, 2) is required")
        clash = EDGE_KEYS.intersection(self.attrs)
        if clash:
            raise ConfigError(
                f"edge {self.source!r} -> {self.target!r}:"
                f" attrs may not use the reserved keys {sorted(clash)}"
            )
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "cost", cost)
        object.__setattr__(self, "path", _as_path(self.path))
        object.__setattr__(self, "attrs", dict(self.attrs))

    def other(self, node_id: str) -> str:
        """The endpoint that is not ``node_id``."""
        if node_id == self.source:
            return self.target
        if node_id == self.target:
            return self.source
        raise UnknownName(f"node {node_id!r} is not an endpoint of edge {self.source!r} - {self.target!r}")

    def path_from(self, node_id: str) -> np.ndarray:
        """``(M, 2)`` polyline [m] oriented to start at ``node_id``'s end."""
        if node_id == self.source:
            return self.path
        if node_id == self.target:
            return self.path[::-1]
        raise UnknownName(f"node {node_id!r} is not an endpoint of edge {self.source!r} - {self.target!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Edge):
            return NotImplemented
        return (
            self.source == other.source
            and self.target == other.target
            and self.length == other.length
            and self.cost == other.cost
            and np.array_equal(self.path, other.path)
            and _same_attrs(self.attrs, other.attrs)
        )

    __hash__ = None  # type: ignore[assignment]


def _json_value(v: Any, where: str = "attrs") -> Any:
    """``v`` as plain JSON types: numpy arrays to lists, numpy scalars to Python numbers."""
    if isinstance(v, np.ndarray):
        return _json_value(v.tolist(), where)
    if isinstance(v, np.generic):
        return _json_value(v.item(), where)
    if isinstance(v, bool) or v is None or isinstance(v, str | int):
        return v
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"{where}: {v!r} cannot be written as JSON (finite numbers only)")
        return v
    if isinstance(v, Mapping):
        out = {}
        for k, x in v.items():
            if not isinstance(k, str):
                raise ConfigError(f"{where}: keys must be strings, got {k!r}")
            out[k] = _json_value(x, f"{where}.{k}")
        return out
    if isinstance(v, list | tuple):
        return [_json_value(x, f"{where}[{i}]") for i, x in enumerate(v)]
    raise ConfigError(f"{where}: {type(v).__name__} value {v!r} is not JSON-compatible")


def _same_attrs(a: dict, b: dict) -> bool:
    try:
        return _json_value(a) == _json_value(b)
    except ConfigError:
        return a == b


class TopoMap:
    """A topological map: nodes with poses, edges with polylines, named places.

    Parameters
    ----------
    directed
        Edges are one-way when True (a ``networkx.DiGraph`` underneath).
    frame
        Frame of every position (``"map"``).
    attrs
        Map-level JSON-compatible attributes (source file, scale, ...).

    Notes
    -----
    Nodes and edges are immutable; change them through :meth:`add_node` /
    :meth:`add_edge` with ``replace=True``. Every change drops the structures
    derived from the map (see :meth:`derived`). Mutating an ``attrs`` dict in
    place does not, so call :meth:`touch` after doing so.
    """

    def __init__(self, *, directed: bool = False, frame: str = "map", attrs: dict | None = None) -> None:
        self.directed = bool(directed)
        self.frame = str(frame)
        self.attrs: dict = dict(attrs or {})
        self._g: nx.Graph = nx.DiGraph() if self.directed else nx.Graph()
        self._edges: dict[tuple[str, str], Edge] = {}
        self._places: dict[str, str] = {}
        self._version = 0
        self._derived: dict[Hashable, Any] = {}

    # -- building ------------------------------------------------------------------
    def add_node(
        self,
        node: Node | str,
        pose=None,
        *,
        name: str | None = None,
        kind: str = "node",
        radius: float = 0.0,
        replace: bool = False,
        **attrs,
    ) -> Node:
        """Add a node, given as a :class:`Node` or as an id plus fields.

        Parameters
        ----------
        node
            A :class:`Node`, or the new node's id.
        pose
            ``(3,)`` ``(x, y, theta)`` or ``(2,)`` ``(x, y)`` [m] in the map frame
            (with an id only).
        replace
            Allow replacing an existing node with the same id (its edges stay).

        Raises
        ------
        ConfigError
            On a duplicate id (unless ``replace``) or a place name already used.
        """
        if not isinstance(node, Node):
            if pose is None:
                raise ConfigError(f"add_node({node!r}): a pose is required")
            node = Node(node, pose, name=name, kind=kind, radius=radius, attrs=attrs)
        old = self._g.nodes[node.id]["node"] if node.id in self._g else None
        if old is not None and not replace:
            raise ConfigError(f"node {node.id!r} already exists")
        if node.name is not None and self._places.get(node.name, node.id) != node.id:
            raise ConfigError(f"place name {node.name!r} is already used by node {self._places[node.name]!r}")
        if old is not None and old.name is not None:
            del self._places[old.name]
        if node.name is not None:
            self._places[node.name] = node.id
        self._g.add_node(node.id, node=node)
        self.touch()
        return node

    def _key(self, u: str, v: str) -> tuple[str, str]:
        if self.directed or u <= v:
            return (u, v)
        return (v, u)

    def add_edge(
        self,
        edge: Edge | str,
        target: str | None = None,
        *,
        length: float | None = None,
        cost: float | None = None,
        path=None,
        replace: bool = False,
        **attrs,
    ) -> Edge:
        """Add an edge, given as an :class:`Edge` or as ``(source, target)`` plus fields.

        Parameters
        ----------
        edge
            An :class:`Edge`, or the source node's id.
        target
            The target node's id (with a source id only).
        length
            [m]; defaults to the polyline length of ``path``, or to the euclidean
            distance between the two nodes when there is no path.
        cost
            Non-negative traversal cost; defaults to ``length``.
        path
            ``(M, 2)`` polyline [m] from source to target, endpoints included;
            defaults to the straight segment between the two nodes.
        replace
            Allow replacing an existing edge between the same nodes.

        Raises
        ------
        UnknownName
            When an endpoint is not a node of the map.
        ConfigError
            On a duplicate edge (unless ``replace``) or an invalid field.
        """
        if isinstance(edge, Edge):
            source, target = edge.source, edge.target
        else:
            source = edge
            if target is None:
                raise ConfigError(f"add_edge({source!r}): a target is required")
        for n in (source, target):
            if n not in self._g:
                raise UnknownName(f"edge {source!r} -> {target!r}: no node {n!r} in the map")
        if not isinstance(edge, Edge):
            edge = self._make_edge(source, target, length, cost, path, attrs)
        key = self._key(source, target)
        if key in self._edges and not replace:
            raise ConfigError(f"edge {source!r} - {target!r} already exists")
        self._edges.pop(key, None)  # a replaced edge moves to the end, like a new one
        self._edges[key] = edge
        self._g.add_edge(source, target, edge=edge, length=edge.length, cost=edge.cost)
        self.touch()
        return edge

    def _make_edge(self, source: str, target: str, length, cost, path, attrs: dict) -> Edge:
        if path is None:
            a, b = self.node(source).pose, self.node(target).pose
            path = np.array(((a[0], a[1]), (b[0], b[1])))
            if length is None:
                length = math.hypot(b[0] - a[0], b[1] - a[1])
        elif length is None:
            length = polyline_length(path)
        return Edge(source, target, length, cost, path, attrs)

    def remove_edge(self, u: str, v: str) -> None:
        """Remove the edge between ``u`` and ``v``; raises UnknownName if absent."""
        key = self._key(u, v)
        if key not in self._edges:
            raise UnknownName(f"no edge {u!r} - {v!r} in the map")
        e = self._edges.pop(key)
        self._g.remove_edge(e.source, e.target)
        self.touch()

    def remove_node(self, node_id: str) -> None:
        """Remove a node and every edge touching it; raises UnknownName if absent."""
        node = self.node(node_id)
        for key in [k for k in self._edges if node_id in k]:
            del self._edges[key]
        if node.name is not None:
            del self._places[node.name]
        self._g.remove_node(node_id)
        self.touch()

    # -- derived structures ----------------------------------------------------------
    @property
    def version(self) -> int:
        """Counter bumped by every change to the map."""
        return self._version

    def touch(self) -> None:
        """Mark the map changed: drops every derived structure."""
        self._version += 1
        if self._derived:
            self._derived.clear()

    def derived(self, key: Hashable, build: Callable[[TopoMap], Any]) -> Any:
        """A structure computed from the map (search graph, KD-tree), built once per map version.

        ``build(self)`` is called the first time ``key`` is asked for and again
        after any change to the map.
        """
        try:
            return self._derived[key]
        except KeyError:
            value = build(self)
            self._derived[key] = value
            return value

    # -- queries ---------------------------------------------------------------------
    @property
    def graph(self) -> nx.Graph:
        """The underlying networkx graph (do not modify it directly).

        Node data: ``node`` (:class:`Node`); edge data: ``edge`` (:class:`Edge`),
        ``length``, ``cost``.
        """
        return self._g

    def node(self, node_id: str) -> Node:
        """The node with id ``node_id``; raises UnknownName if absent."""
        try:
            return self._g.nodes[node_id]["node"]
        except KeyError:
            raise UnknownName(f"no node {node_id!r} in the map ({len(self._g)} nodes)") from None

    def edge(self, u: str, v: str) -> Edge:
        """The edge between ``u`` and ``v`` (either order when undirected), as stored.

        Its ``path`` runs from ``edge.source``; use :meth:`Edge.path_from` for a
        given direction. Raises UnknownName if there is none.
        """
        try:
            return self._edges[self._key(u, v)]
        except KeyError:
            raise UnknownName(f"no edge {u!r} -> {v!r} in the map") from None

    def has_node(self, node_id: str) -> bool:
        return node_id in self._g

    def has_edge(self, u: str, v: str) -> bool:
        return self._key(u, v) in self._edges

    def neighbors(self, node_id: str) -> list[str]:
        """Ids of the nodes reachable over one edge from ``node_id``."""
        self.node(node_id)
        return list(self._g.neighbors(node_id))

    @property
    def nodes(self) -> list[Node]:
        """Every node, in insertion order."""
        return [d["node"] for _, d in self._g.nodes(data=True)]

    @property
    def node_ids(self) -> list[str]:
        return list(self._g.nodes)

    @property
    def edges(self) -> list[Edge]:
        """Every edge, in insertion order."""
        return list(self._edges.values())

    def __len__(self) -> int:
        return self._g.number_of_nodes()

    def __contains__(self, node_id: object) -> bool:
        return node_id in self._g

    def __iter__(self) -> Iterator[str]:
        return iter(self._g.nodes)

    @property
    def number_of_edges(self) -> int:
        return len(self._edges)

    @property
    def places(self) -> dict[str, str]:
        """Place name -> node id, for every node with a name."""
        return dict(self._places)

    def place(self, name: str) -> str:
        """The id of the node named ``name``.

        Raises
        ------
        UnknownPlace
            With the list of known place names.
        """
        try:
            return self._places[name]
        except KeyError:
            known = ", ".join(sorted(self._places)) or "none"
            raise UnknownPlace(f"unknown place {name!r}; known places: {known}") from None

    def positions(self) -> np.ndarray:
        """``(N, 2)`` node positions [m], in :attr:`node_ids` order."""
        return self.derived("positions", _positions)

    def nearest_node(self, xy, kind: str | None = None) -> str:
        """Id of the node nearest to the map point ``xy`` ``(2,)`` [m].

        Parameters
        ----------
        kind
            Only consider nodes of this kind.

        Raises
        ------
        UnknownName
            When the map has no node (of that kind).
        """
        p = np.asarray(xy, dtype=np.float64).reshape(-1)[:2]
        ids, pos = self.derived(("nearest", kind), lambda m: _positions_of_kind(m, kind))
        if len(ids) == 0:
            if kind is None:
                raise UnknownName("the map has no nodes")
            kinds = ", ".join(sorted({n.kind for n in self.nodes})) or "none"
            raise UnknownName(f"the map has no node of kind {kind!r}; kinds: {kinds}")
        d2 = (pos[:, 0] - p[0]) ** 2 + (pos[:, 1] - p[1]) ** 2
        return ids[int(np.argmin(d2))]

    # -- serialisation ---------------------------------------------------------------
    def to_json(self) -> dict:
        """The map as a JSON-compatible dict (see the module docstring for the layout)."""
        nodes = []
        for n in self.nodes:
            d: dict[str, Any] = {
                "id": n.id,
                "name": n.name,
                "pose": [float(v) for v in n.pose],
                "kind": n.kind,
                "radius": n.radius,
            }
            d.update(_json_value(n.attrs, f"node {n.id!r} attrs"))
            nodes.append(d)
        edges = []
        for e in self._edges.values():
            d = {
                "source": e.source,
                "target": e.target,
                "length": e.length,
                "cost": e.cost,
                "path": e.path.tolist(),
            }
            d.update(_json_value(e.attrs, f"edge {e.source!r} - {e.target!r} attrs"))
            edges.append(d)
        return {
            "format": FORMAT,
            "version": VERSION,
            "frame": self.frame,
            "directed": self.directed,
            "nodes": nodes,
            "edges": edges,
            "attrs": _json_value(self.attrs, "map attrs"),
        }

    def to_json_str(self, indent: int | None = None) -> str:
        """:meth:`to_json` as a JSON string (standard JSON: no NaN)."""
        return json.dumps(self.to_json(), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, data: Mapping | str, source: str = "<json>") -> TopoMap:
        """Build a map from :meth:`to_json` output (a dict or a JSON string).

        Parameters
        ----------
        source
            Name used in error messages (the file it came from).

        Raises
        ------
        MapFormatError
            Naming ``source`` and the offending field.
        """
        if isinstance(data, str | bytes):
            try:
                text = data.decode("utf-8") if isinstance(data, bytes) else data
                data = load_json(text, source, MapFormatError)
            except UnicodeDecodeError as err:
                raise MapFormatError(f"{source}: not UTF-8 text: {err}") from None
            except json.JSONDecodeError as err:
                raise MapFormatError(f"{source}: not valid JSON: {err}") from None
        return _parse(data, source)

    def save(self, path: str | Path, indent: int | None = 1) -> None:
        """Write the map as JSON to ``path``, atomically (temporary file + ``os.replace``)."""
        atomic_write_text(path, self.to_json_str(indent=indent) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> TopoMap:
        """Read a map written by :meth:`save`.

        Raises
        ------
        MapFormatError
            When the file cannot be read or is not a valid TopoMap, naming the
            file and the field.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise MapFormatError(f"{path}: cannot read the TopoMap file: {err}") from None
        return cls.from_json(text, source=str(path))

    # -- comparison --------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TopoMap):
            return NotImplemented
        return self.to_json() == other.to_json()

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        kind = "directed" if self.directed else "undirected"
        return f"TopoMap({len(self)} nodes, {len(self._edges)} edges, {len(self._places)} places, {kind})"

    def copy(self) -> TopoMap:
        """An independent copy (nodes and edges are immutable, so they are shared)."""
        out = TopoMap(directed=self.directed, frame=self.frame, attrs=json.loads(json.dumps(self.attrs)))
        for n in self.nodes:
            out.add_node(n)
        for e in self._edges.values():
            out.add_edge(e)
        return out

    def with_edge(self, u: str, v: str, **changes) -> Edge:
        """Replace the edge ``u`` - ``v`` by a copy with ``changes`` (e.g. ``cost=...``)."""
        e = replace(self.edge(u, v), **changes)
        return self.add_edge(e, replace=True)


def _positions(m: TopoMap) -> np.ndarray:
    nodes = m.nodes
    if not nodes:
        return np.zeros((0, 2))
    return np.array([n.pose[:2] for n in nodes], dtype=np.float64)


def _positions_of_kind(m: TopoMap, kind: str | None) -> tuple[list[str], np.ndarray]:
    nodes = [n for n in m.nodes if kind is None or n.kind == kind]
    pos = np.array([n.pose[:2] for n in nodes], dtype=np.float64).reshape(-1, 2)
    return [n.id for n in nodes], pos


# -- parsing -------------------------------------------------------------------------------
def _fail(source: str, where: str, what: str) -> MapFormatError:
    return MapFormatError(f"{source}: {where}: {what}")


def _number(v: Any, source: str, where: str, *, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _fail(source, where, f"expected a finite number, got {v!r}")
    if nonneg and v < 0:
        raise _fail(source, where, f"expected a number >= 0, got {v!r}")
    return float(v)


def _parse(data: Any, source: str) -> TopoMap:
    if not isinstance(data, Mapping):
        raise _fail(source, "top level", f"expected a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise _fail(source, "format", f"expected {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise _fail(
            source, "version", f"unsupported version {data.get('version')!r} (this toponav reads {VERSION})"
        )
    frame = data.get("frame", "map")
    if not isinstance(frame, str):
        raise _fail(source, "frame", f"expected a frame name, got {frame!r}")
    directed = data.get("directed", False)
    if not isinstance(directed, bool):
        raise _fail(source, "directed", f"expected true or false, got {directed!r}")
    attrs = data.get("attrs", {})
    if not isinstance(attrs, Mapping):
        raise _fail(source, "attrs", f"expected an object, got {attrs!r}")
    m = TopoMap(directed=directed, frame=frame, attrs=dict(attrs))
    nodes = data.get("nodes")
    if not isinstance(nodes, list):
        raise _fail(source, "nodes", f"expected a list of nodes, got {type(nodes).__name__}")
    for i, nd in enumerate(nodes):
        where = f"nodes[{i}]"
        if not isinstance(nd, Mapping):
            raise _fail(source, where, "expected an object")
        nid = nd.get("id")
        if not isinstance(nid, str) or not nid:
            raise _fail(source, f"{where}.id", f"expected a non-empty string, got {nid!r}")
        pose = nd.get("pose")
        if not isinstance(pose, list) or len(pose) != 3:
            raise _fail(source, f"{where}.pose", f"expected [x, y, theta], got {pose!r}")
        pose = [_number(v, source, f"{where}.pose[{j}]") for j, v in enumerate(pose)]
        name = nd.get("name")
        if name is not None and (not isinstance(name, str) or not name):
            raise _fail(source, f"{where}.name", f"expected a non-empty string or null, got {name!r}")
        kind = nd.get("kind", "node")
        if not isinstance(kind, str):
            raise _fail(source, f"{where}.kind", f"expected a string, got {kind!r}")
        radius = _number(nd.get("radius", 0.0), source, f"{where}.radius", nonneg=True)
        extra = {k: v for k, v in nd.items() if k not in NODE_KEYS}
        try:
            m.add_node(Node(nid, pose, name=name, kind=kind, radius=radius, attrs=extra))
        except ConfigError as err:
            raise _fail(source, where, str(err)) from None
    edges = data.get("edges")
    if not isinstance(edges, list):
        raise _fail(source, "edges", f"expected a list of edges, got {type(edges).__name__}")
    for i, ed in enumerate(edges):
        where = f"edges[{i}]"
        if not isinstance(ed, Mapping):
            raise _fail(source, where, "expected an object")
        ends = []
        for key in ("source", "target"):
            nid = ed.get(key)
            if not isinstance(nid, str) or nid not in m:
                raise _fail(source, f"{where}.{key}", f"expected the id of a node in the map, got {nid!r}")
            ends.append(nid)
        path = ed.get("path")
        if path is not None:
            if (
                not isinstance(path, list)
                or not path
                or not all(isinstance(p, list) and len(p) == 2 for p in path)
            ):
                raise _fail(source, f"{where}.path", "expected a list of [x, y] points")
            path = [
                [_number(v, source, f"{where}.path[{j}][{k}]") for k, v in enumerate(p)]
                for j, p in enumerate(path)
            ]
        length = ed.get("length")
        if length is not None:
            length = _number(length, source, f"{where}.length", nonneg=True)
        cost = ed.get("cost")
        if cost is not None:
            cost = _number(cost, source, f"{where}.cost", nonneg=True)
        extra = {k: v for k, v in ed.items() if k not in EDGE_KEYS}
        try:
            m.add_edge(m._make_edge(ends[0], ends[1], length, cost, path, extra))
        except ConfigError as err:
            raise _fail(source, where, str(err)) from None
    return m
