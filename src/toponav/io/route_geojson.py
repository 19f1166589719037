"""Nav2 Route Server graphs (GeoJSON) to and from :class:`~toponav.topology.graph.TopoMap`.

The Nav2 Route Server reads a route graph as a GeoJSON ``FeatureCollection``:
nodes are ``Point`` features with an integer ``id`` (and a ``frame``),
edges are ``MultiLineString`` features with their own ``id`` and the
``startid`` / ``endid`` of their nodes, optionally a ``cost`` and whether
edge scorers may ``overridable`` it; anything else lives under
``metadata`` (``name``, the semantic ``class``, ``speed_limit``, ...).
Every Nav2 edge is one-way.

Export (:func:`topomap_to_geojson`): nodes keep their ids when they all are
integers (a graph read from Nav2: route requests name node ids), else get
``0 .. n-1`` in map order; edges are numbered after them; an undirected edge becomes two features, one per
direction, with its polyline as the geometry (reversed for the return
direction), its cost as ``cost`` (``overridable: true``, so Nav2's
``DistanceScorer`` may score it itself). A node's place name goes to
``metadata.name`` and its kind to ``metadata.class``; everything else the
TopoMap holds (ids, poses' headings, radii, lengths, attributes) goes to
``metadata.toponav``, so that reading the file back gives the same map.

Import (:func:`topomap_from_geojson`) also takes graphs drawn for Nav2 by
hand or by other tools: node ids become strings, ``metadata.name`` a place
name (when no other node has it), ``metadata.class`` the kind; an edge
whose reverse exists with the same cost makes one undirected edge, and a
graph with any one-way edge (or a reverse of another cost) becomes a
directed map. Nav2 fields without a TopoMap counterpart are kept under
``attrs["nav2"]``; edge ids are not kept (they are renumbered on export).
Errors name the file, the feature and the field.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_text
from toponav.core.textdoc import load_json
from toponav.topology.graph import TopoMap, polyline_length

CRS = {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}
_SAME = 1e-6  # [m] an edge geometry end this close to its node starts there


def topomap_to_geojson(topomap: TopoMap, name: str = "graph") -> dict:
    """The map as a Nav2 route graph (a GeoJSON ``FeatureCollection`` dict)."""
    ids = _nav2_node_ids(topomap)
    features: list[dict] = []
    for n in topomap.nodes:
        meta: dict[str, Any] = {}
        if n.name is not None:
            meta["name"] = n.name
        meta["class"] = n.kind
        meta["toponav"] = {"id": n.id, "yaw": float(n.pose[2]), "radius": float(n.radius), "attrs": n.attrs}
        features.append(
            {
                "type": "Feature",
                "properties": {"id": ids[n.id], "frame": topomap.frame, "metadata": meta},
                "geometry": {"type": "Point", "coordinates": [float(n.pose[0]), float(n.pose[1])]},
            }
        )
    k = max(ids.values(), default=-1) + 1
    for e in topomap.edges:
        directions = [(e.source, e.target, e.path, False)]
        if not topomap.directed:
            directions.append((e.target, e.source, e.path[::-1], True))
        for u, v, path, reverse in directions:
            features.append(
                {
                    "type": "Feature",
                    "properties": {
                        "id": k,
                        "startid": ids[u],
                        "endid": ids[v],
                        "cost": float(e.cost),
                        "overridable": True,
                        "metadata": {"toponav": {"length": float(e.length), "attrs": e.attrs, "reverse": reverse}},
                    },
                    "geometry": {"type": "MultiLineString", "coordinates": [path.tolist()]},
                }
            )
            k += 1
    return {
        "type": "FeatureCollection",
        "name": name,
        "crs": CRS,
        "toponav": {"directed": topomap.directed, "frame": topomap.frame, "attrs": topomap.attrs},
        "features": features,
    }


def _nav2_node_ids(topomap: TopoMap) -> dict[str, int]:
    """Node id -> Nav2 id: the ids themselves when all are non-negative integers (a graph read from
    Nav2 keeps its ids, which route requests name), else 0 .. n-1 in map order."""
    nodes = topomap.nodes
    if nodes and all(n.id.isdigit() and str(int(n.id)) == n.id for n in nodes):
        return {n.id: int(n.id) for n in nodes}
    return {n.id: i for i, n in enumerate(nodes)}


def save_route_geojson(topomap: TopoMap, path: str | Path, name: str | None = None) -> None:
    """Write ``topomap`` as a Nav2 route graph to ``path``, atomically."""
    p = Path(path)
    data = topomap_to_geojson(topomap, name or p.stem)
    atomic_write_text(p, json.dumps(data, indent=1, allow_nan=False) + "\n")


def load_route_geojson(path: str | Path) -> TopoMap:
    """Read a Nav2 route graph file.

    Raises
    ------
    MapFormatError
        When the file cannot be read or is not a route graph, naming the
        file, the feature and the field.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise MapFormatError(f"{p}: cannot read the route graph: {err}") from None
    try:
        data = load_json(text, str(p), MapFormatError)
    except json.JSONDecodeError as err:
        raise MapFormatError(f"{p}: not valid JSON: {err}") from None
    return topomap_from_geojson(data, source=str(p))


def _fail(source: str, where: str, what: str) -> MapFormatError:
    return MapFormatError(f"{source}: {where}: {what}")


def _num(v: Any, source: str, where: str, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (nonneg and v < 0):
        raise _fail(source, where, f"expected a finite number{' >= 0' if nonneg else ''}, got {v!r}")
    return float(v)


def _int_id(v: Any, source: str, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or not float(v).is_integer():
        raise _fail(source, where, f"expected an integer id, got {v!r}")
    return int(v)


def _coords(geom: Any, source: str, where: str) -> np.ndarray | None:
    """``(M, 2)`` points of a (Multi)LineString, the parts joined; None without a geometry."""
    if geom is None:
        return None
    if not isinstance(geom, Mapping):
        raise _fail(source, f"{where}.geometry", f"expected an object, got {type(geom).__name__}")
    kind, c = geom.get("type"), geom.get("coordinates")
    if kind == "LineString":
        parts = [c]
    elif kind == "MultiLineString":
        parts = c if isinstance(c, list) else None
    else:
        raise _fail(source, f"{where}.geometry.type", f"expected LineString or MultiLineString, got {kind!r}")
    pts: list[list[float]] = []
    for j, part in enumerate(parts or []):
        if not isinstance(part, list):
            raise _fail(source, f"{where}.geometry.coordinates[{j}]", "expected a list of [x, y] points")
        for q, xy in enumerate(part):
            at = f"{where}.geometry.coordinates[{j}][{q}]"
            if not isinstance(xy, list) or len(xy) < 2:
                raise _fail(source, at, f"expected [x, y], got {xy!r}")
            pt = [_num(xy[0], source, at), _num(xy[1], source, at)]
            if not pts or pt != pts[-1]:
                pts.append(pt)
    if parts is None or not pts:
        raise _fail(source, f"{where}.geometry.coordinates", "expected at least one point")
    return np.asarray(pts, dtype=np.float64)


def _edge_path(geom_pts: np.ndarray | None, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The edge polyline from node ``a`` to node ``b``, its ends on the nodes."""
    if geom_pts is None:
        return np.array([a, b])
    pts = geom_pts
    if np.hypot(*(pts[-1] - a)) + np.hypot(*(pts[0] - b)) < np.hypot(*(pts[0] - a)) + np.hypot(*(pts[-1] - b)):
        pts = pts[::-1]
    if np.hypot(*(pts[0] - a)) > _SAME:
        pts = np.vstack([a, pts])
    if np.hypot(*(pts[-1] - b)) > _SAME:
        pts = np.vstack([pts, b])
    return pts if len(pts) >= 2 else np.array([a, b])


def topomap_from_geojson(data: Any, source: str = "<geojson>") -> TopoMap:
    """A :class:`TopoMap` from a Nav2 route graph (a parsed GeoJSON dict)."""
    if not isinstance(data, Mapping) or data.get("type") != "FeatureCollection":
        got = data.get("type") if isinstance(data, Mapping) else type(data).__name__
        raise _fail(source, "type", f"expected a GeoJSON FeatureCollection, got {got!r}")
    feats = data.get("features")
    if not isinstance(feats, list):
        raise _fail(source, "features", "expected a list")
    own = data.get("toponav") if isinstance(data.get("toponav"), Mapping) else {}
    nodes: dict[int, dict] = {}
    edges: list[dict] = []
    for i, f in enumerate(feats):
        where = f"features[{i}]"
        if not isinstance(f, Mapping) or not isinstance(f.get("properties"), Mapping):
            raise _fail(source, f"{where}.properties", "expected a Feature with properties")
        props = f["properties"]
        geom = f.get("geometry")
        is_node = isinstance(geom, Mapping) and geom.get("type") == "Point"
        if is_node:
            fid = _int_id(props.get("id"), source, f"{where}.properties.id")
            c = geom.get("coordinates")
            if not isinstance(c, list) or len(c) < 2:
                raise _fail(source, f"{where}.geometry.coordinates", f"expected [x, y], got {c!r}")
            xy = np.array([_num(c[0], source, f"{where}.geometry.coordinates"),
                           _num(c[1], source, f"{where}.geometry.coordinates")])  # fmt: skip
            if fid in nodes:
                raise _fail(source, f"{where}.properties.id", f"node id {fid} is used twice")
            nodes[fid] = {"xy": xy, "props": props, "where": where}
        elif "startid" in props or "endid" in props:
            edges.append(
                {
                    "id": props.get("id"),
                    "u": _int_id(props.get("startid"), source, f"{where}.properties.startid"),
                    "v": _int_id(props.get("endid"), source, f"{where}.properties.endid"),
                    "cost": None if props.get("cost") is None
                    else _num(props["cost"], source, f"{where}.properties.cost", nonneg=True),
                    "pts": _coords(geom, source, where),
                    "props": props,
                    "where": where,
                }
            )  # fmt: skip
        else:
            raise _fail(source, where, "expected a Point node or an edge with startid / endid")
    if not nodes:
        raise _fail(source, "features", "no node (Point feature) in the graph")

    def meta_of(props: Mapping, where: str) -> dict:
        m = props.get("metadata", {})
        if m is None:
            return {}
        if not isinstance(m, Mapping):
            raise _fail(source, f"{where}.properties.metadata", f"expected an object, got {type(m).__name__}")
        return dict(m)

    frames = Counter(str(n["props"].get("frame", "map")) for n in nodes.values())
    frame = str(own.get("frame", frames.most_common(1)[0][0]))
    for n in nodes.values():
        name = meta_of(n["props"], n["where"]).get("name")
        if name is not None and not isinstance(name, str | int | float):
            raise _fail(source, f"{n['where']}.properties.metadata.name", f"expected a name, got {type(name).__name__}")
    names = Counter(meta_of(n["props"], n["where"]).get("name") for n in nodes.values())
    for e in edges:
        for end in ("u", "v"):
            if e[end] not in nodes:
                key = "startid" if end == "u" else "endid"
                raise _fail(source, f"{e['where']}.properties.{key}", f"no node with id {e[end]}")
        if e["u"] == e["v"]:
            raise _fail(source, f"{e['where']}.properties", f"edge from node {e['u']} to itself")
    by_arc: dict[tuple[int, int], dict] = {}
    for e in edges:
        if (e["u"], e["v"]) in by_arc:
            first = by_arc[(e["u"], e["v"])]["where"]
            raise _fail(source, e["where"], f"a second edge from node {e['u']} to node {e['v']} (first: {first})")
        by_arc[(e["u"], e["v"])] = e
    # Directed when any edge lacks a reverse twin of the same cost, or the file says so.
    one_way = any((e["v"], e["u"]) not in by_arc or by_arc[(e["v"], e["u"])]["cost"] != e["cost"] for e in edges)
    directed = one_way or own.get("directed") is True
    own_attrs = own.get("attrs", {})
    if not isinstance(own_attrs, Mapping):
        raise _fail(source, "toponav.attrs", f"expected an object, got {type(own_attrs).__name__}")
    m = TopoMap(directed=directed, frame=frame, attrs=dict(own_attrs))

    def mine_of(meta: dict, where: str) -> dict:
        mine = meta.pop("toponav", None)
        if mine is None:
            return {}
        if not isinstance(mine, Mapping):
            raise _fail(source, f"{where}.properties.metadata.toponav", f"expected an object, got {mine!r}")
        if not isinstance(mine.get("attrs", {}), Mapping):
            raise _fail(source, f"{where}.properties.metadata.toponav.attrs", "expected an object")
        return dict(mine)

    node_id: dict[int, str] = {}
    for fid, n in nodes.items():
        where = n["where"]
        meta = meta_of(n["props"], where)
        mine = mine_of(meta, where)
        name = meta.pop("name", None)
        kind = meta.pop("class", "node")
        extra = {k: v for k, v in n["props"].items() if k not in ("id", "frame", "metadata")}
        nav2 = {k: v for k, v in (("metadata", meta), *extra.items()) if v is not None and v != {}}
        nid = str(mine.get("id", fid))
        yaw, radius, attrs = mine.get("yaw", 0.0), mine.get("radius", 0.0), dict(mine.get("attrs", {}))
        if nav2:
            attrs["nav2"] = nav2
        if name is not None and (not isinstance(name, str) or names[name] > 1):
            attrs.setdefault("nav2", {}).setdefault("metadata", {})["name"] = name
            name = None
        if nid in node_id.values():
            raise _fail(source, f"{where}.properties.metadata.toponav.id", f"node id {nid!r} is used twice")
        node_id[fid] = nid
        pose = [n["xy"][0], n["xy"][1], _num(yaw, source, f"{where}.properties.metadata.toponav.yaw")]
        radius = _num(radius, source, f"{where}.properties.metadata.toponav.radius", nonneg=True)
        try:
            m.add_node(nid, pose, name=name, kind=str(kind), radius=radius, **attrs)
        except (ConfigError, TypeError, ValueError) as err:
            raise _fail(source, where, str(err)) from None
    # The return direction toponav writes for an undirected edge comes after its forward one.
    for e in edges:
        e["meta"] = meta_of(e["props"], e["where"])
        e["mine"] = mine_of(e["meta"], e["where"])
    for e in sorted(edges, key=lambda e: bool(e["mine"].get("reverse"))):
        where, meta, mine = e["where"], e["meta"], e["mine"]
        u, v = node_id[e["u"]], node_id[e["v"]]
        if not directed and m.has_edge(u, v):
            continue  # the twin of an edge already added
        a, b = m.node(u).xy, m.node(v).xy
        path = _edge_path(e["pts"], a, b)
        length = _num(mine.get("length", polyline_length(path)), source, f"{where} length", nonneg=True)
        attrs = dict(mine.get("attrs", {}))
        extra = {k: v for k, v in e["props"].items() if k not in ("id", "startid", "endid", "cost", "metadata")}
        if mine:
            extra.pop("overridable", None)
        nav2 = {k: v for k, v in (("metadata", meta), *extra.items()) if v is not None and v != {}}
        if nav2:
            attrs["nav2"] = nav2
        try:
            m.add_edge(u, v, length=length, cost=e["cost"], path=path, **attrs)
        except (ConfigError, TypeError, ValueError) as err:
            raise _fail(source, where, str(err)) from None
    return m
