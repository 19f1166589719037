"""Topometric maps from floor plans (Algorithm 1 of cognitive navigation using a floor plan).

:func:`build_floorplan_topomap` turns a clean plan grid (see
:func:`toponav.maps.floorplan.import_floorplan`) into a sparse
:class:`~toponav.topology.graph.TopoMap`:

1. **Free space for the robot**: cells at least ``robot_radius`` from any
   wall or unknown cell, on a working grid of about ``work_cell``; the
   connected part holding the places (the largest part without places).
2. **Skeleton graph**: the skeleton of that free space, cut into nodes
   (ends, junctions where it branches) and branches.
3. **Spur pruning**: a branch to an end is a spur when the end lies within
   ``spur_ratio`` times the junction's clearance plus ``spur_margin``
   (``|p_end - p_junction| + c_end <= spur_ratio * c_junction + spur_margin``):
   room corners, wall notches, the corners of a corridor's dead end.
   Pruning repeats until nothing changes; nodes left with two branches
   dissolve into one branch.
4. **Junction merging**: junctions joined by a branch shorter than
   ``merge_distance`` become one node at their mean position.
5. **Doors**: along a branch, a narrowing no wider than ``door_width_max``
   with free space at least ``door_contrast`` times wider on both sides
   within ``door_look`` is a room entrance (or a corridor door): a
   ``door`` node.
6. **Places**: each named place becomes a node, on the branch nearest to
   it when it lies within ``place_on_edge`` of it, or joined by a short edge
   to the branch otherwise.
7. **Sub-nodes**: a branch whose path strays ``subnode_deviation`` or
   more from the straight line between its ends gets a ``subnode`` at its
   farthest point (the corner of an L, the middle of an arc), recursively,
   as long as that leaves ``subnode_min_gap`` to the nodes on both sides;
   branches longer than ``max_edge_length`` are split evenly. Closed loops
   and parallel branches get sub-nodes too, so that every pair of nodes has
   one edge.
8. **Nominal paths**: for each edge the shortest path on the plan between
   its two nodes (Dijkstra on the inflated cost grid, kept near the edge's
   branch so that it follows that corridor), down-sampled to direction
   guide points every ``guide_spacing`` (1 m in the paper).
9. **Node data**: radius ``node_radius`` (3.5 m in the paper); anchor
   points: salient wall corners within the radius that the node sees, with
   their pose (the bisector of the free angle at the corner, pointing into
   the free space); a lidar signature raycast on the plan.

Node kinds: ``junction``, ``end`` (a dead end), ``room`` (a dead end behind
a door, moved to the widest spot of the room), ``door``, ``subnode``,
``place``, ``branch`` (where a place's edge meets a corridor).

Serialised attributes (TopoMap JSON):

- node: ``clearance`` [m], ``anchors``: ``[{"pose": [x, y, theta], "convex": bool}, ...]``,
  ``signature``: ``(beams,)`` ranges [m] from the node, beam ``i`` at map heading
  ``-pi + 2 pi i / beams``;
- edge: ``guide_points``: ``[[x, y, phi_next, phi_prev], ...]`` from ``source`` to
  ``target`` (``phi_k`` is the map-frame direction [rad] from the point to
  its next / previous one; the first point's ``phi_prev`` and the last one's
  ``phi_next`` continue the path's line), ``clearance_min`` [m], and
  ``doors``: ``[[x, y, width], ...]`` [m] of the doors the edge passes
  that are not nodes themselves (too close to one);
- map: ``builder``, ``robot_radius``, ``node_radius``, ``guide_spacing``,
  ``signature`` (``beams``, ``angle_min``, ``angle_increment``, ``max_range``),
  ``plan`` (the grid's resolution, origin, shape and import figures),
  ``stats``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np
from skimage.graph import MCP_Geometric
from skimage.morphology import skeletonize

from toponav.core.errors import ConfigError, FloorPlanError
from toponav.maps.distance import distance_field
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.raycast import Raycaster
from toponav.topology import _skeleton_kernels as K
from toponav.topology.graph import Edge, TopoMap, polyline_length

SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class FloorPlanGraphConfig:
    """Parameters of :func:`build_floorplan_topomap` (lengths in metres, angles in degrees).

    Parameters
    ----------
    robot_radius
        Radius of the robot: free space closer than this to a wall is not used.
    node_radius
        Radius ``r`` of a node's region (3.5 m in the paper).
    guide_spacing
        Distance between direction guide points on a nominal path (1 m in the paper).
    work_cell
        Cell size of the working grid for the skeleton and the paths; a
        finer plan grid is pooled by an integer factor (a cell is blocked
        when any of its plan cells is).
    spur_ratio, spur_margin
        Spur pruning test, see the module docstring.
    merge_distance
        Junctions joined by a branch shorter than this merge.
    doors
        Put ``door`` nodes at room entrances and corridor doors.
    door_width_max
        Widest opening that counts as a door.
    door_contrast
        The free space on both sides of a door is at least this many times wider.
    door_look
        How far along the branch on each side of a door the wider space must be reached.
    node_min_gap
        A door or sub-node is not put closer than this to another node.
    subnode_deviation
        A branch whose path strays this far from the straight line between
        its ends gets a sub-node at its farthest point (a corner, the middle
        of an arc), recursively.
    subnode_min_gap
        Sub-nodes keep at least this far from the nodes on both sides (along the branch).
    max_edge_length
        Branches longer than this are split evenly by sub-nodes.
    place_snap
        A place in a wall, or too close to one for the robot, moves to free space within this.
    place_on_edge
        A place this close to a branch becomes a node on it; farther away it
        gets its own edge to the branch.
    anchors_max
        Anchor points kept per node (the nearest visible corners).
    anchor_window
        Radius of the neighbourhood in which a corner's free angle is measured.
    anchor_quality
        Corner detector threshold, relative to the strongest corner.
    signature_beams, signature_max_range
        The synthesised lidar signature: number of beams over 360 degrees and
        their range.
    min_nav_fraction
        The robot must fit in at least this share of the plan's free space
        (less means the scale is wrong).
    inflation_radius, cost_scaling, cost_weight
        Cost of the nominal path search: a cell with clearance ``d`` in
        ``[robot_radius, robot_radius + inflation_radius]`` costs
        ``1 + cost_weight * exp(-cost_scaling * (d - robot_radius))``, as in
        :func:`toponav.planning.inflate`.
    """

    robot_radius: float = 0.25
    node_radius: float = 3.5
    guide_spacing: float = 1.0
    work_cell: float = 0.1
    spur_ratio: float = 1.5
    spur_margin: float = 0.5
    merge_distance: float = 1.5
    doors: bool = True
    door_width_max: float = 1.5
    door_contrast: float = 1.5
    door_look: float = 2.0
    node_min_gap: float = 2.0
    subnode_deviation: float = 1.5
    subnode_min_gap: float = 5.0
    max_edge_length: float = 30.0
    place_snap: float = 0.5
    place_on_edge: float = 1.0
    anchors_max: int = 8
    anchor_window: float = 0.4
    anchor_quality: float = 0.05
    signature_beams: int = 360
    signature_max_range: float = 10.0
    min_nav_fraction: float = 0.05
    inflation_radius: float = 0.4
    cost_scaling: float = 3.0
    cost_weight: float = 3.0

    def __post_init__(self) -> None:
        positive = (
            "robot_radius", "node_radius", "guide_spacing", "work_cell", "spur_ratio", "merge_distance",
            "door_width_max", "door_contrast", "door_look", "subnode_deviation", "subnode_min_gap",
            "max_edge_length", "place_on_edge", "anchor_window", "anchor_quality", "signature_max_range",
            "cost_scaling",
        )  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        for name in (
            "spur_margin", "node_min_gap", "place_snap", "inflation_radius", "cost_weight", "min_nav_fraction",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be >= 0, got {v!r}")
        if self.door_contrast <= 1.0:
            raise ConfigError(f"door_contrast must exceed 1, got {self.door_contrast!r}")
        if self.max_edge_length < 2 * self.subnode_min_gap:
            raise ConfigError(
                f"max_edge_length ({self.max_edge_length}) must be at least twice subnode_min_gap"
                f" ({self.subnode_min_gap})"
            )
        for name in ("anchors_max", "signature_beams"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= (0 if name == "anchors_max" else 4)):
                raise ConfigError(f"{name} must be an integer >= {0 if name == 'anchors_max' else 4}, got {v!r}")


# -- small geometry helpers --------------------------------------------------------------------


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def resample_polyline(path, spacing: float) -> np.ndarray:
    """Points ``(M, 2)`` along a polyline ``(K, 2)`` [m], evenly spaced at most ``spacing`` apart.

    Both ends are kept; ``M = ceil(length / spacing) + 1`` (at least 2 for a
    path longer than zero).
    """
    p = np.asarray(path, dtype=np.float64)
    if len(p) == 0:
        raise ConfigError("cannot resample an empty polyline")
    seg = np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)
    keep = np.concatenate([[True], seg > 0])
    p = p[keep]
    if len(p) == 1:
        return p.copy()
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    n = max(1, int(math.ceil(s[-1] / spacing - 1e-9)))
    t = np.linspace(0.0, s[-1], n + 1)
    out = np.stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])], axis=-1)
    out[0], out[-1] = p[0], p[-1]
    return out


def guide_points(path, spacing: float = 1.0) -> np.ndarray:
    """Direction guide points of a nominal path.

    Parameters
    ----------
    path
        ``(K, 2)`` polyline [m] in the map frame, from the start node to the end node.
    spacing
        Largest distance between guide points [m] (1 m in the paper).

    Returns
    -------
    numpy.ndarray
        ``(M, 4)``: ``x, y, phi_next, phi_prev`` per guide point: its position
        [m] and the map-frame directions [rad] towards the next and the
        previous guide point. The first point's ``phi_prev`` points straight
        back (``phi_next + pi``), the last point's ``phi_next`` straight on.
    """
    g = resample_polyline(path, spacing)
    m = len(g)
    out = np.zeros((m, 4))
    out[:, :2] = g
    if m == 1:
        out[0, 3] = -np.pi
        return out
    d = np.diff(g, axis=0)
    fwd = np.arctan2(d[:, 1], d[:, 0])
    out[:-1, 2] = fwd
    out[1:, 3] = _wrap(fwd + np.pi)
    out[-1, 2] = fwd[-1]
    out[0, 3] = _wrap(fwd[0] + np.pi)
    return out


def edge_guide_points(edge: Edge, from_node: str) -> np.ndarray:
    """The guide points ``(M, 4)`` of ``edge`` ordered from ``from_node`` (see :func:`guide_points`)."""
    g = edge.attrs.get("guide_points")
    if g is None:
        raise ConfigError(f"edge {edge.source!r} - {edge.target!r} carries no guide points")
    g = np.asarray(g, dtype=np.float64)
    if from_node == edge.source:
        return g.copy()
    if from_node == edge.target:
        r = g[::-1].copy()
        r[:, 2], r[:, 3] = g[::-1, 3], g[::-1, 2]
        return r
    raise ConfigError(f"node {from_node!r} is not an end of edge {edge.source!r} - {edge.target!r}")


def places_from_mapping(doc: Mapping) -> dict[str, np.ndarray]:
    """Place positions from a mapping ``{name: [x, y]}`` or ``{name: {prior: [x, y]}}`` (plan frame, metres).

    Raises
    ------
    ConfigError
        On a malformed entry, naming it.
    """
    if not isinstance(doc, Mapping):
        raise ConfigError(f"places must be a mapping name -> [x, y], got {type(doc).__name__}")
    out: dict[str, np.ndarray] = {}
    for name, v in doc.items():
        if not isinstance(name, str) or not name:
            raise ConfigError(f"place names must be non-empty strings, got {name!r}")
        if isinstance(v, Mapping):
            if "prior" not in v:
                raise ConfigError(f"place {name!r}: expected [x, y] or {{prior: [x, y]}}, got {dict(v)!r}")
            v = v["prior"]
        try:
            xy = np.array(v, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(f"place {name!r}: expected [x, y] in metres, got {v!r}") from None
        if xy.shape not in ((2,), (3,)) or not np.all(np.isfinite(xy)):
            raise ConfigError(f"place {name!r}: expected [x, y] in metres, got {v!r}")
        out[name] = xy[:2]
    return out


# -- the working graph -----------------------------------------------------------------------


@dataclass
class _N:
    rc: np.ndarray  # (2,) float cell (row, col) on the working grid
    kind: str
    clearance: float
    name: str | None = None
    xy: np.ndarray | None = None  # exact map position (places), else the cell centre


@dataclass
class _E:
    u: int
    v: int
    cells: np.ndarray  # (K, 2) int64 from u to v


@dataclass
class _G:
    nodes: dict[int, _N] = field(default_factory=dict)
    edges: dict[int, _E] = field(default_factory=dict)
    adj: dict[int, set[int]] = field(default_factory=dict)
    doors: list[tuple[int, int, float]] = field(default_factory=list)  # (row, col, width [m])
    _nid: int = 0
    _eid: int = 0

    def add_node(self, n: _N) -> int:
        i = self._nid
        self._nid += 1
        self.nodes[i] = n
        self.adj[i] = set()
        return i

    def add_edge(self, u: int, v: int, cells: np.ndarray) -> int:
        i = self._eid
        self._eid += 1
        self.edges[i] = _E(u, v, np.asarray(cells, dtype=np.int64))
        self.adj[u].add(i)
        self.adj[v].add(i)
        return i

    def remove_edge(self, e: int) -> None:
        ed = self.edges.pop(e)
        self.adj[ed.u].discard(e)
        self.adj[ed.v].discard(e)

    def remove_node(self, n: int) -> None:
        for e in list(self.adj[n]):
            self.remove_edge(e)
        del self.adj[n]
        del self.nodes[n]

    def degree(self, n: int) -> int:
        return sum(2 if self.edges[e].u == self.edges[e].v else 1 for e in self.adj[n])

    def cells_from(self, e: int, n: int) -> np.ndarray:
        ed = self.edges[e]
        return ed.cells if ed.u == n else ed.cells[::-1]

    def other(self, e: int, n: int) -> int:
        ed = self.edges[e]
        return ed.v if ed.u == n else ed.u

    def split(self, e: int, index: int, node: _N) -> tuple[int, int, int]:
        """Split edge ``e`` at pixel ``index`` of its path with a new node.

        Returns the new node's id and the ids of the two halves (``u -> node``, ``node -> v``).
        """
        ed = self.edges[e]
        k = self.add_node(node)
        a, b = ed.cells[: index + 1], ed.cells[index:]
        self.remove_edge(e)
        e1 = self.add_edge(ed.u, k, a)
        e2 = self.add_edge(k, ed.v, b)
        return k, e1, e2


def _step_lengths(cells: np.ndarray) -> np.ndarray:
    if len(cells) < 2:
        return np.zeros(0)
    d = np.abs(np.diff(cells, axis=0))
    return np.where((d[:, 0] > 0) & (d[:, 1] > 0), SQRT2, 1.0) * np.maximum(d.max(axis=1), 1)


def _arc(cells: np.ndarray) -> np.ndarray:
    """Cumulative length [cells] along a pixel path ``(K, 2)``."""
    return np.concatenate([[0.0], np.cumsum(_step_lengths(cells))])


class _Builder:
    def __init__(self, grid: OccupancyGrid, cfg: FloorPlanGraphConfig) -> None:
        self.grid = grid
        self.cfg = cfg
        res = grid.resolution
        k = max(1, int(round(cfg.work_cell / res)))
        self.k = k
        blocked = grid.blocked
        if k > 1:
            h, w = blocked.shape
            H, W = -(-h // k), -(-w // k)
            pad = np.ones((H * k, W * k), dtype=bool)
            pad[:h, :w] = blocked
            blocked = pad.reshape(H, k, W, k).any(axis=(1, 3))
        self.blocked = blocked
        self.cell = res * k
        self.geo = GridGeometry(self.cell, grid.geometry.origin, blocked.shape)
        if blocked.all():
            self.clear = np.zeros(blocked.shape)
        else:
            self.clear = np.maximum(distance_field(blocked, self.cell) - 0.5 * self.cell, 0.0)
            self.clear[blocked] = 0.0
        self.nav = (~blocked) & (self.clear >= cfg.robot_radius)
        self.comp = self.nav

    # -- geometry on the working grid ----------------------------------------------------
    def xy(self, rc) -> np.ndarray:
        return self.geo.cell_to_world(np.asarray(rc, dtype=np.float64))

    def node_xy(self, n: _N) -> np.ndarray:
        return n.xy if n.xy is not None else self.xy(n.rc)

    def m(self, cells: float) -> float:
        return cells * self.cell

    def c(self, metres: float) -> float:
        return metres / self.cell


def build_floorplan_topomap(
    grid: OccupancyGrid,
    places: Mapping[str, object] | None = None,
    config: FloorPlanGraphConfig | None = None,
) -> TopoMap:
    """The topometric map of a floor plan grid.

    Parameters
    ----------
    grid
        The plan as an occupancy grid in the plan (``map``) frame: free
        inside the building, walls occupied, outside unknown (what
        :func:`toponav.maps.floorplan.import_floorplan` gives).
    places
        Named places ``{name: (x, y)}`` [m] in the map frame.
    config
        Parameters (the paper's defaults: node radius 3.5 m, guide points every 1 m).

    Returns
    -------
    TopoMap
        Undirected; nodes and edges carry the attributes listed in the module
        docstring; places are the nodes named after them.

    Raises
    ------
    FloorPlanError
        No free space the robot fits in; a place outside the building or in
        a wall; places that no path for the robot connects.
    """
    cfg = config or FloorPlanGraphConfig()
    pl = {str(k): np.asarray(v, dtype=np.float64).reshape(-1)[:2] for k, v in (places or {}).items()}
    b = _Builder(grid, cfg)
    if not b.nav.any():
        widest = float(b.clear.max()) if b.clear.size else 0.0
        raise FloorPlanError(
            f"the plan has no free space a robot of radius {cfg.robot_radius:g} m fits in (the widest free"
            f" space is {2 * widest:.2f} m across); check the plan's scale"
        )
    free_area = float((~b.blocked).sum())
    if float(b.nav.sum()) < cfg.min_nav_fraction * free_area:
        raise FloorPlanError(
            f"a robot of radius {cfg.robot_radius:g} m fits in only {100 * b.nav.sum() / free_area:.1f} % of the"
            f" plan's free space (the widest is {2 * float(b.clear.max()):.2f} m across); check the plan's scale"
        )
    place_cells = _snap_places(b, pl)
    comp = _main_component(b, place_cells)
    b.comp = comp
    g = _skeleton(b, comp)
    _prune(b, g)
    _merge_junctions(b, g)
    _contract(b, g)
    _add_doors(b, g)
    _add_places(b, g, comp, pl, place_cells)
    _fix_multi(b, g)
    _add_subnodes(b, g)
    return _to_topomap(b, g)


# -- 1. free space, places ---------------------------------------------------------------------


def _snap_places(b: _Builder, places: dict[str, np.ndarray]) -> dict[str, tuple[int, int]]:
    out: dict[str, tuple[int, int]] = {}
    fine = b.grid.geometry
    for name, xy in places.items():
        if not np.all(np.isfinite(xy)):
            raise FloorPlanError(f"place {name!r}: position {xy.tolist()} is not finite")
        rc_f = fine.world_to_cell(xy)
        if not fine.contains(rc_f) or b.grid.unknown[rc_f[0], rc_f[1]]:
            raise FloorPlanError(f"place {name!r} at ({xy[0]:.2f}, {xy[1]:.2f}) m is outside the building on the plan")
        rc = b.geo.world_to_cell(xy)
        r, c = int(rc[0]), int(rc[1])
        if b.geo.contains(rc) and b.nav[r, c]:
            out[name] = (r, c)
            continue
        k = int(math.ceil(b.c(b.cfg.place_snap))) + 1
        r0, r1 = max(r - k, 0), min(r + k + 1, b.geo.rows)
        c0, c1 = max(c - k, 0), min(c + k + 1, b.geo.cols)
        cand = np.argwhere(b.nav[r0:r1, c0:c1]) + (r0, c0)
        if len(cand):
            d = np.hypot(*(b.xy(cand) - xy).T)
            i = int(np.argmin(d))
            if d[i] <= b.cfg.place_snap:
                out[name] = (int(cand[i, 0]), int(cand[i, 1]))
                continue
        raise FloorPlanError(
            f"place {name!r} at ({xy[0]:.2f}, {xy[1]:.2f}) m is in a wall or where a robot of radius"
            f" {b.cfg.robot_radius:g} m does not fit, with no such space within {b.cfg.place_snap:g} m"
        )
    return out


def _main_component(b: _Builder, place_cells: dict[str, tuple[int, int]]) -> np.ndarray:
    n, lab, st, _ = cv2.connectedComponentsWithStats(b.nav.astype(np.uint8), connectivity=8)
    area = st[:, cv2.CC_STAT_AREA].astype(np.int64)
    area[0] = -1
    if place_cells:
        which = {name: int(lab[rc]) for name, rc in place_cells.items()}
        count = np.bincount(list(which.values()), minlength=n)
        best = int(np.lexsort((area, count))[-1])
        apart = sorted(p for p, c in which.items() if c != best)
        if apart:
            together = sorted(p for p, c in which.items() if c == best)
            raise FloorPlanError(
                f"places not connected: no path for a robot of radius {b.cfg.robot_radius:g} m leads from"
                f" {', '.join(together)} to {', '.join(apart)} on the plan"
            )
    else:
        best = int(np.argmax(area))
    return lab == best


# -- 2. skeleton graph -------------------------------------------------------------------------


def _skeleton(b: _Builder, comp: np.ndarray) -> _G:
    rr, cc = np.nonzero(comp)
    r0, r1 = max(rr.min() - 1, 0), min(rr.max() + 2, comp.shape[0])
    c0, c1 = max(cc.min() - 1, 0), min(cc.max() + 2, comp.shape[1])
    sk = skeletonize(comp[r0:r1, c0:c1]).astype(np.uint8)
    g = _G()
    if not sk.any():  # a component too small to thin: one node at its widest cell
        i = int(np.argmax(np.where(comp, b.clear, -1.0)))
        rc = np.array(np.unravel_index(i, comp.shape), dtype=np.float64)
        g.add_node(_N(rc, "end", float(b.clear[int(rc[0]), int(rc[1])])))
        return g
    label, n_nodes, eu, ev, off, pr, pc = K.skeleton_graph(sk)
    ids = {}
    lr, lc = np.nonzero(label >= 0)
    lv = label[lr, lc]
    order = np.argsort(lv, kind="stable")
    lr, lc, lv = lr[order], lc[order], lv[order]
    starts = np.searchsorted(lv, np.arange(n_nodes + 1))
    for i in range(n_nodes):
        rs, cs = lr[starts[i] : starts[i + 1]] + r0, lc[starts[i] : starts[i + 1]] + c0
        j = int(np.argmax(b.clear[rs, cs]))
        rc = np.array([rs[j], cs[j]], dtype=np.float64)
        ids[i] = g.add_node(_N(rc, "node", float(b.clear[rs[j], cs[j]])))
    for e in range(len(eu)):
        if ev[e] < 0:
            continue
        cells = np.stack([pr[off[e] : off[e + 1]] + r0, pc[off[e] : off[e + 1]] + c0], axis=-1)
        if eu[e] == ev[e] and len(cells) <= 4:
            continue  # a pixel-sized loop at a thick junction
        g.add_edge(ids[int(eu[e])], ids[int(ev[e])], cells)
    # Keep the node pixels' own positions at the path ends.
    for ed in g.edges.values():
        ed.cells = np.vstack(
            [g.nodes[ed.u].rc.astype(np.int64)[None], ed.cells, g.nodes[ed.v].rc.astype(np.int64)[None]]
        )
        ed.cells = _dedupe(ed.cells)
    _kinds(g)
    return g


def _dedupe(cells: np.ndarray) -> np.ndarray:
    if len(cells) < 2:
        return cells
    keep = np.ones(len(cells), dtype=bool)
    keep[1:] = np.any(cells[1:] != cells[:-1], axis=1)
    return cells[keep]


def _kinds(g: _G) -> None:
    for i, n in g.nodes.items():
        if n.kind in ("place", "door", "subnode", "branch", "room"):
            continue
        d = g.degree(i)
        n.kind = "junction" if d >= 3 else ("end" if d <= 1 else "node")


# -- 3. pruning and contraction ----------------------------------------------------------------


def _contract(b: _Builder, g: _G) -> bool:
    """Dissolve plain degree-2 nodes into one branch; True when anything changed."""
    changed = False
    for i in list(g.nodes):
        n = g.nodes.get(i)
        if n is None or n.kind in ("place", "door", "subnode", "branch", "room"):
            continue
        es = list(g.adj[i])
        if len(es) != 2 or g.degree(i) != 2:
            continue
        e1, e2 = es
        a, c = g.other(e1, i), g.other(e2, i)
        p1 = g.cells_from(e1, i)[::-1]  # a -> i
        p2 = g.cells_from(e2, i)  # i -> c
        cells = _dedupe(np.vstack([p1, p2]))
        g.remove_node(i)
        if a == i or c == i:
            continue
        g.add_edge(a, c, cells)
        changed = True
    _kinds(g)
    return changed


def _prune(b: _Builder, g: _G) -> None:
    cfg = b.cfg
    while True:
        _kinds(g)
        spurs = []
        for e, ed in g.edges.items():
            du, dv = g.degree(ed.u), g.degree(ed.v)
            if ed.u == ed.v:
                continue
            if du == 1 and dv >= 3:
                end, j = ed.u, ed.v
            elif dv == 1 and du >= 3:
                end, j = ed.v, ed.u
            else:
                continue
            ne, nj = g.nodes[end], g.nodes[j]
            d = b.m(float(np.hypot(*(ne.rc - nj.rc))))
            if d + ne.clearance <= cfg.spur_ratio * nj.clearance + cfg.spur_margin:
                spurs.append((d, e, end, j))
        if not spurs:
            break
        # Remove at each junction all spurs but keep it a junction of >= 1 branch.
        spurs.sort()
        left = {}
        for _d, e, end, j in spurs:
            if e not in g.edges:
                continue
            deg = left.setdefault(j, g.degree(j))
            if deg <= 1:
                continue
            g.remove_node(end)
            left[j] = deg - 1
        _contract(b, g)


def _merge_junctions(b: _Builder, g: _G) -> None:
    cfg = b.cfg
    _kinds(g)
    parent = {i: i for i in g.nodes}

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    short = []
    for e, ed in g.edges.items():
        if ed.u == ed.v:
            continue
        if g.nodes[ed.u].kind == "junction" and g.nodes[ed.v].kind == "junction":
            if b.m(_arc(ed.cells)[-1]) <= cfg.merge_distance:
                short.append(e)
                parent[find(ed.u)] = find(ed.v)
    if not short:
        return
    groups: dict[int, list[int]] = {}
    for i in g.nodes:
        groups.setdefault(find(i), []).append(i)
    for members in groups.values():
        if len(members) < 2:
            continue
        rc = np.mean([g.nodes[i].rc for i in members], axis=0)
        cell = np.rint(rc).astype(np.int64)
        if not b.nav[cell[0], cell[1]]:  # the mean fell off the free space: take the widest member
            best = max(members, key=lambda i: g.nodes[i].clearance)
            rc = g.nodes[best].rc.copy()
            cell = np.rint(rc).astype(np.int64)
        k = g.add_node(_N(rc, "junction", float(b.clear[cell[0], cell[1]])))
        mset = set(members)
        for i in members:
            for e in list(g.adj[i]):
                if e not in g.edges:
                    continue
                ed = g.edges[e]
                u = k if ed.u in mset else ed.u
                v = k if ed.v in mset else ed.v
                cells = ed.cells
                g.remove_edge(e)
                if u == k and v == k and b.m(_arc(cells)[-1]) <= cfg.merge_distance:
                    continue
                g.add_edge(u, v, cells)
        for i in members:
            g.remove_node(i)
    _kinds(g)


def _split_at(b: _Builder, g: _G, e: int, indices, kind: str) -> list[int]:
    """Split edge ``e`` at the pixel ``indices`` of its path with new nodes of ``kind``; returns their ids."""
    out = []
    cur = e
    # From the far end, so that the smaller indices stay on the first half.
    for idx in sorted(set(int(i) for i in indices), reverse=True):
        ed = g.edges[cur]
        if not 0 < idx < len(ed.cells) - 1:
            continue
        r, c = (int(v) for v in ed.cells[idx])
        k, cur, _ = g.split(cur, idx, _N(np.array([r, c], dtype=np.float64), kind, float(b.clear[r, c])))
        out.append(k)
    return out


# -- 5. doors ---------------------------------------------------------------------------------


def _door_indices(b: _Builder, cells: np.ndarray) -> list[int]:
    """Indices along a pixel path of its doors: narrowings with wider space on both sides."""
    cfg = b.cfg
    if len(cells) < 5:
        return []
    c = b.clear[cells[:, 0], cells[:, 1]]
    s = b.m(1.0) * _arc(cells)
    half = 0.5 * cfg.door_width_max
    look = cfg.door_look
    found: list[int] = []
    taken = np.zeros(len(c), dtype=bool)
    for i in np.argsort(c, kind="stable"):
        if c[i] > half:
            break
        if taken[i]:
            continue
        before = c[(s >= s[i] - look) & (s < s[i])]
        after = c[(s > s[i]) & (s <= s[i] + look)]
        if len(before) == 0 or len(after) == 0:
            continue
        need = cfg.door_contrast * max(c[i], 0.5 * b.cell)
        if before.max() < need or after.max() < need:
            continue
        lo = hi = int(i)
        while lo > 0 and c[lo - 1] <= c[i] + 0.5 * b.cell:
            lo -= 1
        while hi < len(c) - 1 and c[hi + 1] <= c[i] + 0.5 * b.cell:
            hi += 1
        taken[max(0, lo - 1) : hi + 2] = True
        mid = (lo + hi) // 2
        if all(abs(s[mid] - s[j]) >= cfg.node_min_gap for j in found):
            found.append(mid)
    return sorted(found)


def _add_doors(b: _Builder, g: _G) -> None:
    """Door nodes at narrowings away from other nodes; every door is also recorded in ``g.doors``."""
    cfg = b.cfg
    for e in list(g.edges):
        ed = g.edges.get(e)
        if ed is None:
            continue
        idx = _door_indices(b, ed.cells)
        if not idx:
            continue
        s = b.m(1.0) * _arc(ed.cells)
        for i in idx:
            r, c = (int(v) for v in ed.cells[i])
            g.doors.append((r, c, 2.0 * float(b.clear[r, c])))
        far = [i for i in idx if s[i] >= cfg.node_min_gap and s[-1] - s[i] >= cfg.node_min_gap]
        if cfg.doors and far:
            _split_at(b, g, e, far, "door")
    _center_rooms(b, g)


def _center_rooms(b: _Builder, g: _G) -> None:
    """Move each dead end behind a door to the widest place of its room (kind ``room``)."""
    door_cells = {(r, c) for r, c, _w in g.doors}
    for i in list(g.nodes):
        n = g.nodes[i]
        if n.kind != "end" or g.degree(i) != 1:
            continue
        (e,) = g.adj[i]
        cells = g.cells_from(e, i)  # from the end inwards
        other = g.other(e, i)
        stop = len(cells) - 1
        hits = [k for k, rc in enumerate(map(tuple, cells.tolist())) if rc in door_cells]
        if hits:
            stop = hits[0]
        elif g.nodes[other].kind != "door":
            continue
        if stop < 2:
            continue
        c = b.clear[cells[:stop, 0], cells[:stop, 1]]
        top = np.flatnonzero(c >= c.max() - b.cell)
        k = int(top[len(top) // 2])
        n.kind = "room"
        if k == 0:
            continue
        n.rc = cells[k].astype(np.float64)
        n.clearance = float(c[k])
        rest = cells[k:]
        g.remove_edge(e)
        g.add_edge(i, other, rest)


# -- 6. places --------------------------------------------------------------------------------


def _add_places(b: _Builder, g: _G, comp: np.ndarray, places: dict, place_cells: dict) -> None:
    if not places:
        return
    cfg = b.cfg
    for name in sorted(places):
        xy = places[name]
        rc = place_cells[name]
        owner = np.full(b.geo.shape, -1, dtype=np.int64)
        index = np.full(b.geo.shape, -1, dtype=np.int64)
        for e, ed in g.edges.items():
            owner[ed.cells[:, 0], ed.cells[:, 1]] = e
            index[ed.cells[:, 0], ed.cells[:, 1]] = np.arange(len(ed.cells))
        targets = np.argwhere(owner >= 0)
        node_cells = {i: tuple(np.rint(n.rc).astype(int)) for i, n in g.nodes.items()}
        if len(targets) == 0:
            # A graph of one node: join the place to it.
            only = next(iter(g.nodes))
            path = _geodesic(b, comp, rc, [node_cells[only]])
            k = g.add_node(_N(np.array(rc, dtype=np.float64), "place", float(b.clear[rc]), name, xy.copy()))
            g.add_edge(k, only, path)
            continue
        path = _geodesic(b, comp, rc, [tuple(t) for t in targets])
        hit = tuple(path[-1])
        e = int(owner[hit])
        idx = int(index[hit])
        ed = g.edges[e]
        s = b.m(1.0) * _arc(ed.cells)
        d_place = b.m(_arc(path)[-1])
        near_u = s[idx] < cfg.node_min_gap
        near_v = s[-1] - s[idx] < cfg.node_min_gap

        def place_node(rc=rc, name=name, xy=xy) -> _N:
            return _N(np.array(rc, dtype=np.float64), "place", float(b.clear[rc]), name, xy.copy())

        if near_u or near_v:
            anchor = ed.u if (near_u and (not near_v or s[idx] <= s[-1] - s[idx])) else ed.v
            an = g.nodes[anchor]
            along = s[idx] if anchor == ed.u else s[-1] - s[idx]
            if (
                an.kind in ("end", "room") and an.name is None and g.degree(anchor) == 1
                and d_place + along <= cfg.node_min_gap
            ):  # fmt: skip
                # A dead end by the place: the place takes its role, at the place's own position.
                other = g.other(e, anchor)
                oc = g.cells_from(e, other)
                j = idx if ed.u == other else len(ed.cells) - 1 - idx
                cells = _dedupe(np.vstack([oc[: j + 1], path[::-1]]))
                g.remove_edge(e)
                an.kind, an.name, an.xy = "place", name, xy.copy()
                an.rc = np.array(rc, dtype=np.float64)
                an.clearance = float(b.clear[rc])
                g.add_edge(other, anchor, cells)
                continue
            k = g.add_node(place_node())
            g.add_edge(k, anchor, _dedupe(np.vstack([path, _cells_to(b, ed, anchor, idx)])))
        elif d_place <= cfg.place_on_edge:
            g.split(e, idx, place_node())
        else:
            branch = g.split(e, idx, _N(ed.cells[idx].astype(np.float64), "branch", float(b.clear[hit])))[0]
            k = g.add_node(place_node())
            g.add_edge(k, branch, path)


def _cells_to(b: _Builder, ed: _E, node: int, idx: int) -> np.ndarray:
    """Cells of edge ``ed`` from index ``idx`` to its end at ``node``."""
    return ed.cells[idx::-1] if node == ed.u else ed.cells[idx:]


def _geodesic(b: _Builder, comp: np.ndarray, start, targets) -> np.ndarray:
    """Cells ``(K, 2)`` of the shortest path in ``comp`` from ``start`` to the nearest of ``targets``."""
    cost = np.where(comp, 1.0, np.inf)
    mcp = MCP_Geometric(cost)
    cum = mcp.find_costs([tuple(start)], targets, find_all_ends=False)[0]
    t = np.asarray(targets)
    vals = cum[t[:, 0], t[:, 1]]
    j = int(np.argmin(vals))
    if not np.isfinite(vals[j]):
        raise FloorPlanError(f"no free path from cell {tuple(start)} to the map's corridors")
    return np.asarray(mcp.traceback(tuple(t[j])), dtype=np.int64)


# -- 7. sub-nodes -----------------------------------------------------------------------------


def _add_subnodes(b: _Builder, g: _G) -> None:
    cfg = b.cfg
    gap = cfg.subnode_min_gap
    for e in list(g.edges):
        ed = g.edges.get(e)
        if ed is None or ed.u == ed.v:
            continue
        cells = ed.cells
        s = b.m(1.0) * _arc(cells)
        total = s[-1]
        if total < 2 * gap:
            continue
        cuts: list[int] = []
        cuts = _bend_cuts(cells, s, b.cell, cfg.subnode_deviation, gap)
        # Long stretches: even splits between the cuts so far.
        bounds = [0, *cuts, len(cells) - 1]
        extra = []
        for a, c in zip(bounds[:-1], bounds[1:]):
            L = s[c] - s[a]
            n = int(math.ceil(L / cfg.max_edge_length - 1e-9))
            for q in range(1, n):
                target = s[a] + L * q / n
                extra.append(int(np.searchsorted(s, target)))
        cuts = sorted(set(cuts + extra))
        if not cuts:
            continue
        _split_at(b, g, e, cuts, "subnode")


def _bend_cuts(cells: np.ndarray, s: np.ndarray, cell: float, deviation: float, gap: float) -> list[int]:
    """Indices along a pixel path ``(K, 2)`` where sub-nodes mark its bends.

    Recursively, as in Douglas-Peucker: the point of a stretch farthest from
    the chord between the stretch's ends is a cut when it lies at least
    ``deviation`` [m] off the chord, with at least ``gap`` [m] (along the
    path, ``s``) to both ends; a corner of an L-shaped corridor and the middle
    of an arc are such points.
    """
    p = cells.astype(np.float64) * cell
    cuts: list[int] = []
    stack = [(0, len(cells) - 1)]
    while stack:
        i, j = stack.pop()
        if s[j] - s[i] < 2 * gap or j - i < 2:
            continue
        a, d = p[i], p[j] - p[i]
        q = p[i + 1 : j] - a
        n = math.hypot(d[0], d[1])
        off = np.abs(q[:, 0] * d[1] - q[:, 1] * d[0]) / n if n > 0 else np.hypot(q[:, 0], q[:, 1])
        ok = (s[i + 1 : j] - s[i] >= gap) & (s[j] - s[i + 1 : j] >= gap)
        if not ok.any():
            continue
        k_all = int(np.argmax(off))
        if off[k_all] < deviation:
            continue
        k = k_all if ok[k_all] else int(np.flatnonzero(ok)[np.argmax(off[ok])])
        if off[k] < deviation:
            continue
        k += i + 1
        cuts.append(k)
        stack.extend([(i, k), (k, j)])
    return sorted(cuts)


def _fix_multi(b: _Builder, g: _G) -> None:
    """Self-loops and parallel edges get sub-nodes, so that every node pair has one edge."""
    for e in list(g.edges):
        ed = g.edges.get(e)
        if ed is None or ed.u != ed.v:
            continue
        n = len(ed.cells)
        if n < 6:
            g.remove_edge(e)
            continue
        _split_at(b, g, e, [n // 3, (2 * n) // 3], "subnode")
    seen: dict[tuple[int, int], int] = {}
    for e in sorted(g.edges, key=lambda x: len(g.edges[x].cells)):
        ed = g.edges.get(e)
        if ed is None:
            continue
        key = (min(ed.u, ed.v), max(ed.u, ed.v))
        if key not in seen:
            seen[key] = e
            continue
        mid = len(ed.cells) // 2
        if mid == 0 or mid == len(ed.cells) - 1:
            g.remove_edge(e)
            continue
        _split_at(b, g, e, [mid], "subnode")


# -- 8, 9. nominal paths, anchors, signatures, the TopoMap ------------------------------------


def _cost_grid(b: _Builder) -> np.ndarray:
    cfg = b.cfg
    d = b.clear
    cost = np.ones(d.shape)
    near = d <= cfg.robot_radius + cfg.inflation_radius
    cost[near] += cfg.cost_weight * np.exp(-cfg.cost_scaling * (d[near] - cfg.robot_radius))
    cost[~b.nav] = np.inf
    return cost


def _nominal_path(b: _Builder, g: _G, cost: np.ndarray, e: int) -> np.ndarray:
    """Map-frame polyline ``(K, 2)`` of the shortest path from the edge's u to its v near its branch."""
    ed = g.edges[e]
    nu, nv = g.nodes[ed.u], g.nodes[ed.v]
    cells = ed.cells
    cu = np.rint(nu.rc).astype(np.int64)
    cv = np.rint(nv.rc).astype(np.int64)
    band = float(b.clear[cells[:, 0], cells[:, 1]].max()) / b.cell + 2.0
    m = int(math.ceil(band)) + 1
    allc = np.vstack([cells, cu[None], cv[None]])
    r0, c0 = np.maximum(allc.min(axis=0) - m, 0)
    r1, c1 = np.minimum(allc.max(axis=0) + m + 1, b.geo.shape)
    seed = np.zeros((r1 - r0, c1 - c0), dtype=np.uint8)
    pts = (allc - (r0, c0))[:, ::-1].astype(np.int32)
    cv2.polylines(seed, [pts[: len(cells)].reshape(-1, 1, 2)], False, 1)
    cv2.line(seed, tuple(int(v) for v in pts[-2]), tuple(int(v) for v in pts[0]), 1)
    cv2.line(seed, tuple(int(v) for v in pts[len(cells) - 1]), tuple(int(v) for v in pts[-1]), 1)
    near = cv2.distanceTransform((1 - seed).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) <= band
    sub = np.where(near, cost[r0:r1, c0:c1], np.inf)
    s = tuple(int(v) for v in cu - (r0, c0))
    t = tuple(int(v) for v in cv - (r0, c0))
    for p in (s, t):
        if not np.isfinite(sub[p]):
            sub[p] = 1e3  # a node off the robot's free space (a place in a doorway): let the path leave it
    mcp = MCP_Geometric(sub)
    cum, _ = mcp.find_costs([s], [t], find_all_ends=False)
    if not np.isfinite(cum[t]):
        route = cells
    else:
        route = np.asarray(mcp.traceback(t), dtype=np.int64) + (r0, c0)
    xy = b.xy(route)
    xy[0] = b.node_xy(nu)
    xy[-1] = b.node_xy(nv)
    if len(xy) == 1:
        xy = np.vstack([xy, xy])
    return xy


def _corners(b: _Builder) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Salient corners of the plan's free space: positions ``(N, 2)`` [m], bisector headings ``(N,)``, convex ``(N,)``.

    Corners are found on the free-space mask (Shi-Tomasi), so only the wall
    faces a lidar sees count. A corner's heading is the mean direction of the
    free cells around it (the bisector of its free angle, pointing into the
    free space); it is convex (a wall corner jutting into the room) when more
    than half of its neighbourhood is free; corners of a straight wall
    (about half free) are not salient and are dropped.
    """
    cfg = b.cfg
    grid = b.grid
    res = grid.resolution
    free = grid.free
    if not free.any() or free.all():
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool)
    block = max(3, int(round(0.25 / res)) | 1)
    found = cv2.goodFeaturesToTrack(
        free.astype(np.float32), maxCorners=0, qualityLevel=cfg.anchor_quality,
        minDistance=max(2.0, 0.3 / res), blockSize=block, useHarrisDetector=False,
    )  # fmt: skip
    if found is None:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool)
    xy_px = found.reshape(-1, 2)  # (col, row), pixel centres at integers
    rows = np.rint(xy_px[:, 1]).astype(np.int64)
    cols = np.rint(xy_px[:, 0]).astype(np.int64)

    def window(offsets_r, offsets_c, mask):
        R = rows[:, None] + offsets_r[None]
        C = cols[:, None] + offsets_c[None]
        inside = (R >= 0) & (R < grid.shape[0]) & (C >= 0) & (C < grid.shape[1])
        v = np.zeros(R.shape, dtype=bool)
        v[inside] = mask[R[inside], C[inside]]
        return v

    # Snap each corner onto its vertex: of the blocked cells beside free ones (the wall face) nearby,
    # the one whose 8 neighbours are the most unlike a straight face's 3 free ones.
    nfree = cv2.filter2D(free.astype(np.float32), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    face = ~free & (nfree > 0)
    oddness = np.where(face, np.abs(np.rint(nfree) - 3.0) + 1.0, 0.0)
    sr, sc = np.mgrid[-3:4, -3:4]
    order = np.argsort(sr.ravel() ** 2 + sc.ravel() ** 2, kind="stable")
    sr, sc = sr.ravel()[order], sc.ravel()[order]
    R = np.clip(rows[:, None] + sr[None], 0, grid.shape[0] - 1)
    C = np.clip(cols[:, None] + sc[None], 0, grid.shape[1] - 1)
    score = oddness[R, C]
    first = np.argmax(score, axis=1)  # the nearest of the oddest
    ok = score.max(axis=1) > 0
    rows = rows + np.where(ok, sr[first], 0)
    cols = cols + np.where(ok, sc[first], 0)
    # The free angle around the corner, on a ring (robust to where on the corner the point sits).
    w = max(3, int(round(cfg.anchor_window / res)))
    dr, dc = np.mgrid[-w : w + 1, -w : w + 1]
    rho2 = dr**2 + dc**2
    ring = (rho2 <= w * w) & (rho2 >= (w / 3.0) ** 2)
    dr, dc = dr[ring], dc[ring]
    f = window(dr, dc, free)
    nf = f.sum(axis=1)
    frac = nf / len(dr)
    salient = ok & (np.abs(frac - 0.5) >= 0.12)
    mean_r = (f * dr[None]).sum(axis=1) / np.maximum(nf, 1)
    mean_c = (f * dc[None]).sum(axis=1) / np.maximum(nf, 1)
    pos = grid.geometry.cell_to_world(np.stack([rows, cols], axis=-1).astype(np.float64))
    # Headings in the grid frame (columns along x, rows along y), then into the map frame.
    theta = _wrap(np.arctan2(mean_r, mean_c) + grid.geometry.origin[2])
    keep = salient & (nf > 0) & ((mean_r != 0) | (mean_c != 0))
    return pos[keep], theta[keep], (frac > 0.5)[keep]


def _coverage(b: _Builder, paths, points) -> float:
    """Share of the robot's free space (the part the map covers) within ``node_radius`` of an edge or node."""
    seed = np.zeros(b.geo.shape, dtype=np.uint8)
    for p in paths:
        rc = np.rint(b.geo.world_to_cell_float(p) - 0.5).astype(np.int32)
        cv2.polylines(seed, [rc[:, ::-1].reshape(-1, 1, 2)], False, 1)
    for xy in points:
        r, c = (int(v) for v in np.floor(b.geo.world_to_cell_float(xy)))
        if b.geo.contains(np.array([r, c])):
            seed[r, c] = 1
    if not seed.any():
        return 0.0
    d = cv2.distanceTransform(1 - seed, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * b.cell
    comp = b.comp
    return float((d[comp] <= b.cfg.node_radius).mean())


def _to_topomap(b: _Builder, g: _G) -> TopoMap:
    cfg = b.cfg
    _kinds(g)
    for n in g.nodes.values():
        if n.kind == "node":  # the one node of a closed loop: it marks a place on the corridor like a sub-node
            n.kind = "subnode"
    cost = _cost_grid(b)
    # Stable ids: nodes by position (row, then column).
    order = sorted(g.nodes, key=lambda i: (round(float(g.nodes[i].rc[0]), 3), round(float(g.nodes[i].rc[1]), 3), i))
    ident = {i: f"n{j}" for j, i in enumerate(order)}
    xy = np.array([b.node_xy(g.nodes[i]) for i in order]).reshape(-1, 2)
    ray = Raycaster(b.grid)
    beams = -np.pi + 2.0 * np.pi * np.arange(cfg.signature_beams) / cfg.signature_beams
    poses = np.column_stack([xy, np.zeros(len(xy))])
    sig = ray.cast_poses(poses, beams, cfg.signature_max_range) if len(xy) else np.zeros((0, len(beams)))
    c_xy, c_th, c_convex = _corners(b)
    tm = TopoMap(attrs={})
    for j, i in enumerate(order):
        n = g.nodes[i]
        anchors = []
        if len(c_xy):
            d = np.hypot(*(c_xy - xy[j]).T)
            near = np.flatnonzero(d <= cfg.node_radius)
            if len(near):
                near = near[np.argsort(d[near], kind="stable")]
                ang = np.arctan2(c_xy[near, 1] - xy[j, 1], c_xy[near, 0] - xy[j, 0])
                rng = ray.cast(xy[j], ang, cfg.node_radius + 1.0)
                seen = rng >= d[near] - max(0.25, 3 * b.grid.resolution)
                for q in near[seen][: cfg.anchors_max]:
                    anchors.append(
                        {
                            "pose": [float(c_xy[q, 0]), float(c_xy[q, 1]), float(c_th[q])],
                            "convex": bool(c_convex[q]),
                        }
                    )
        tm.add_node(
            ident[i],
            (float(xy[j, 0]), float(xy[j, 1]), 0.0),
            name=n.name,
            kind=n.kind,
            radius=cfg.node_radius,
            clearance=round(float(n.clearance), 4),
            anchors=anchors,
            signature=[round(float(v), 3) for v in sig[j]],
        )
    lengths = []
    door_at = {(r, c): (r, c, w) for r, c, w in g.doors}
    for e in sorted(g.edges, key=lambda x: (ident[g.edges[x].u], ident[g.edges[x].v])):
        ed = g.edges[e]
        u, v = ident[ed.u], ident[ed.v]
        path = _nominal_path(b, g, cost, e)
        if u > v:  # store from the smaller id, like TopoMap keys undirected edges
            u, v, path = v, u, path[::-1]
        gp = guide_points(path, cfg.guide_spacing)
        length = polyline_length(path)
        lengths.append(length)
        cells = ed.cells
        extra = {}
        on = [door_at[rc] for rc in map(tuple, cells.tolist()) if rc in door_at]
        if on:
            extra["doors"] = [[float(v) for v in b.xy(d[:2])] + [round(d[2], 4)] for d in on]
        tm.add_edge(
            u,
            v,
            length=length,
            path=gp[:, :2],
            guide_points=[[float(x) for x in row] for row in gp],
            clearance_min=round(float(b.clear[cells[:, 0], cells[:, 1]].min()), 4),
            **extra,
        )
    kinds: dict[str, int] = {}
    for n in tm.nodes:
        kinds[n.kind] = kinds.get(n.kind, 0) + 1
    total = float(sum(lengths))
    # The corridor network: the edges between nodes that lead on (degree >= 2), not into dead ends.
    deg = dict(tm.graph.degree())
    corridor = [e for e in tm.edges if deg[e.source] >= 2 and deg[e.target] >= 2]
    corridor_len = float(sum(e.length for e in corridor))
    on_corridor = {x for e in corridor for x in (e.source, e.target)}
    between = [i for i in on_corridor if tm.node(i).kind != "junction"]
    away = [n for n in tm.nodes if n.kind != "junction"]
    coverage = _coverage(b, [e.path for e in tm.edges], [n.xy for n in tm.nodes])
    geo = b.grid.geometry
    tm.attrs.update(
        {
            "builder": "floorplan",
            "robot_radius": cfg.robot_radius,
            "node_radius": cfg.node_radius,
            "guide_spacing": cfg.guide_spacing,
            "signature": {
                "beams": cfg.signature_beams,
                "angle_min": -math.pi,
                "angle_increment": 2.0 * math.pi / cfg.signature_beams,
                "max_range": cfg.signature_max_range,
            },
            "plan": {
                "resolution": geo.resolution,
                "origin": list(geo.origin),
                "shape": list(geo.shape),
                **{k: v for k, v in b.grid.meta.items() if k != "config"},
            },
            "config": asdict(cfg),
            "stats": {
                "nodes": len(tm),
                "edges": tm.number_of_edges,
                "kinds": kinds,
                "edge_length_total": total,
                "corridor_length": corridor_len,
                "corridor_nodes_not_junction": len(between),
                "metres_per_corridor_node_not_junction": corridor_len / len(between) if between else None,
                "nodes_not_junction": len(away),
                "metres_per_node_not_junction": total / len(away) if away else None,
                "coverage": coverage,
                "work_cell": b.cell,
            },
        }
    )
    return tm
