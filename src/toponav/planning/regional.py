"""The regional level of planning: nominal paths between consecutive route nodes.

A logical route (node ids from :func:`toponav.planning.route.plan_route`)
becomes a :class:`RegionalPath`: the direction guide points of each edge,
oriented along the route and joined, with the index at which each node of
the route sits. :class:`GuideTracker` follows the robot's progress along
it and names the next guide point and the previous node (the discrete part
of the hybrid state).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.topology.build_floorplan import edge_guide_points, guide_points
from toponav.topology.graph import TopoMap


@dataclass(frozen=True, eq=False)
class RegionalPath:
    """Guide points along a logical route.

    Attributes
    ----------
    nodes
        Route node ids, start to goal.
    guide
        ``(M, 4)`` guide points ``x, y, phi_next, phi_prev`` (map frame) from the
        start node to the goal (nodes included).
    node_index
        ``(len(nodes),)`` index in ``guide`` of each node.
    s
        ``(M,)`` arc length [m] of each guide point from the start.
    """

    nodes: list[str]
    guide: np.ndarray
    node_index: np.ndarray
    s: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])


def nominal_path(topomap: TopoMap, prev_node: str, next_node: str) -> np.ndarray:
    """Regional nominal path: the guide points ``(M, 4)`` of the edge ``prev_node`` -> ``next_node``."""
    return edge_guide_points(topomap.edge(prev_node, next_node), prev_node)


def regional_path(topomap: TopoMap, nodes: list[str], goal_xy=None, spacing: float = 1.0) -> RegionalPath:
    """Join the nominal paths of a route.

    Parameters
    ----------
    topomap
        A map whose edges carry ``guide_points``.
    nodes
        Route node ids (consecutive ones joined by an edge).
    goal_xy
        ``(2,)`` [m]: when given and away from the last node, a straight last
        leg to it, with guide points every ``spacing``.
    """
    if not nodes:
        raise ConfigError("a route needs at least one node")
    parts: list[np.ndarray] = []
    index = [0]
    for u, v in zip(nodes[:-1], nodes[1:]):
        g = nominal_path(topomap, u, v)
        if parts:
            g = g[1:]
        parts.append(g)
        index.append(sum(len(p) for p in parts) - 1)
    if not parts:
        xy = topomap.node(nodes[0]).xy
        parts.append(np.array([[xy[0], xy[1], 0.0, -np.pi]]))
    guide = np.concatenate(parts, axis=0)
    if goal_xy is not None:
        goal = np.asarray(goal_xy, dtype=np.float64).reshape(2)
        if float(np.hypot(*(goal - guide[-1, :2]))) > 0.05:
            leg = guide_points(np.stack([guide[-1, :2], goal]), spacing)
            guide = guide.copy()
            if len(guide) > 1 or len(nodes) > 1:
                guide[-1, 2] = leg[0, 2]
            else:
                guide[-1, 2:] = leg[0, 2:]
            guide = np.concatenate([guide, leg[1:]], axis=0)
    d = np.hypot(*np.diff(guide[:, :2], axis=0).T) if len(guide) > 1 else np.zeros(0)
    s = np.concatenate([[0.0], np.cumsum(d)])
    return RegionalPath(list(nodes), guide, np.asarray(index, dtype=np.int64), s)


class GuideTracker:
    """Progress of the robot along a :class:`RegionalPath`.

    Parameters
    ----------
    path
        The guide points to follow.
    lookahead
        The next guide point is the first one at least this far [m] ahead of
        the robot's projection on the path.
    window
        The projection searches this far [m] around the current progress (a
        path that passes near itself is not skipped).
    """

    def __init__(self, path: RegionalPath, lookahead: float = 1.0, window: float = 3.0) -> None:
        if not (lookahead > 0 and window > 0):
            raise ConfigError(f"lookahead and window must be positive, got {lookahead!r}, {window!r}")
        self.path = path
        self.lookahead = float(lookahead)
        self.window = float(window)
        self.progress = 0.0

    def update(self, xy) -> int:
        """Project ``xy`` ``(2,)`` on the path and return the index of the next guide point."""
        p = np.asarray(xy, dtype=np.float64).reshape(2)
        g, s = self.path.guide[:, :2], self.path.s
        if len(g) > 1:
            a, b = g[:-1], g[1:]
            ab = b - a
            L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
            t = np.clip(np.einsum("ij,ij->i", p - a, ab) / L2, 0.0, 1.0)
            proj = a + t[:, None] * ab
            sp = s[:-1] + t * np.sqrt(L2)
            d = np.hypot(*(proj - p).T)
            ok = (sp >= self.progress - self.window) & (sp <= self.progress + self.window)
            if ok.any():
                d = np.where(ok, d, np.inf)
                k = int(np.argmin(d))
                self.progress = max(self.progress, float(sp[k]))
        return self.next_index()

    def next_index(self) -> int:
        """Index of the next guide point for the current progress."""
        ahead = np.flatnonzero(self.path.s >= self.progress + self.lookahead)
        return int(ahead[0]) if len(ahead) else len(self.path.s) - 1

    def previous_node(self) -> int:
        """Index in the route of the last node the robot has passed."""
        passed = np.flatnonzero(self.path.s[self.path.node_index] <= self.progress + 1e-9)
        return int(passed[-1]) if len(passed) else 0

    @property
    def remaining(self) -> float:
        """Path length [m] left to the end."""
        return max(0.0, self.path.length - self.progress)
