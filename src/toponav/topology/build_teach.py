"""Graphs from teach runs: nodes at chosen frames, edges holding the frame sequences between them.

One builder serves the three visual methods; they differ only in where the
nodes go (a :class:`NodePolicy`):

- :class:`NamedPlaces` - a node where the teacher typed a place name (the
  visual path-control paper's place graph);
- :class:`EveryDistance` - a node every ``spacing`` metres of odometry, the
  named places included, adjacent nodes merged when a caller's similarity
  test says they look alike (the image-MCL paper: every 2 m, merged up to 6 m
  apart);
- :class:`EveryStep` - a node whenever the odometry has moved ``distance``
  (0.5 m) or turned ``angle`` (10 deg) since the last one (the
  qualitative-localization paper).

Nodes that carry the same place name are one node, across every run given
(routes merged by name). An edge joins two consecutive nodes of a run and
holds that stretch of frames (``attrs``: ``run``, ``first``, ``last`` frame
indices, in teach order from the edge's ``source``; ``duration`` [s], the
teach time, which route search uses as the cost); the first traversal makes
the edge, later ones are listed under ``traversals``. Node poses and edge
paths are the odometry of their run (the ``map`` frame of a teach prior is
the first run's odometry; other runs' unnamed nodes keep their own
odometry).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.teach import TeachRun
from toponav.topology.graph import TopoMap, polyline_length


@dataclass(frozen=True)
class NodeChoice:
    """A frame a policy makes a node of, with its place name (None for an unnamed node)."""

    frame: int
    name: str | None = None


class NodePolicy:
    """Where a teach run's nodes go: :meth:`choose` returns frames in increasing order."""

    def choose(self, run: TeachRun) -> list[NodeChoice]:  # pragma: no cover - interface
        raise NotImplementedError


def _named(run: TeachRun) -> list[NodeChoice]:
    return [NodeChoice(e.frame, e.value) for e in run.places()]


def _union(named: list[NodeChoice], other: list[int]) -> list[NodeChoice]:
    """Named choices plus unnamed frames, sorted; an unnamed frame on a named one is dropped."""
    taken = {c.frame for c in named}
    out = named + [NodeChoice(f) for f in other if f not in taken]
    return sorted(out, key=lambda c: (c.frame, c.name is None))


@dataclass(frozen=True)
class NamedPlaces(NodePolicy):
    """A node at every typed place name (the place graph of visual path control)."""

    def choose(self, run: TeachRun) -> list[NodeChoice]:
        return _named(run)


@dataclass(frozen=True)
class EveryDistance(NodePolicy):
    """A node every ``spacing`` [m] of odometry travel, plus the named places.

    ``merge`` (optional) decides whether two frames look alike; a node that
    looks like the previous kept node, within ``merge_within`` [m] of it, is
    dropped (its frames join the edge around it).
    """

    spacing: float = 2.0
    merge_within: float = 6.0
    merge: Callable[[TeachRun, int, int], bool] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not self.spacing > 0 or not self.merge_within >= 0:
            raise ConfigError(
                f"node spacing must be > 0 and merge_within >= 0, got {self.spacing}, {self.merge_within}"
            )

    def choose(self, run: TeachRun) -> list[NodeChoice]:
        s = run.odometry_travel()
        marks = np.arange(0.0, s[-1] + 1e-9, self.spacing)
        frames = sorted(set(np.searchsorted(s, marks).clip(0, len(run) - 1).tolist()))
        choices = _union(_named(run), frames)
        if self.merge is None:
            return choices
        kept = [choices[0]]
        for c in choices[1:]:
            prev = kept[-1]
            near = float(np.hypot(*(run.odom[c.frame, :2] - run.odom[prev.frame, :2]))) <= self.merge_within
            if c.name is None and near and self.merge(run, prev.frame, c.frame):
                continue
            kept.append(c)
        return kept


@dataclass(frozen=True)
class EveryStep(NodePolicy):
    """A node whenever the odometry moved ``distance`` [m] or turned ``angle`` [rad] since the last node."""

    distance: float = 0.5
    angle: float = float(np.deg2rad(10.0))

    def __post_init__(self) -> None:
        if not self.distance > 0 or not self.angle > 0:
            raise ConfigError(f"node distance and angle must be positive, got {self.distance}, {self.angle}")

    def choose(self, run: TeachRun) -> list[NodeChoice]:
        frames = [0]
        ref = run.odom[0]
        for i in range(1, len(run)):
            p = run.odom[i]
            dth = abs((p[2] - ref[2] + np.pi) % (2 * np.pi) - np.pi)
            if float(np.hypot(*(p[:2] - ref[:2]))) >= self.distance or dth >= self.angle:
                frames.append(i)
                ref = p
        if frames[-1] != len(run) - 1:
            frames.append(len(run) - 1)
        return _union(_named(run), frames)


NODE_POLICIES: dict[str, Callable[..., NodePolicy]] = {
    "named": NamedPlaces,
    "every_distance": EveryDistance,
    "every_step": EveryStep,
}
"""Node policies by name."""


@dataclass(frozen=True, eq=False)
class TeachGraph:
    """A :class:`TopoMap` built from teach runs, with the runs whose frames its edges hold.

    ``topomap`` nodes carry ``attrs`` ``run`` and ``frame``; edges ``run``,
    ``first``, ``last``, ``duration`` and ``traversals`` (see the module
    docstring). ``runs[r].features`` are the frames' key features when the
    caller attached them.
    """

    topomap: TopoMap
    runs: tuple[TeachRun, ...]

    def places(self) -> dict[str, np.ndarray]:
        """Place name -> ``(2,)`` position [m] in the ``map`` frame (the first run's odometry)."""
        return {n.name: n.xy.copy() for n in self.topomap.nodes if n.name}

    def node_of(self, name: str) -> str:
        """The node id of a place name."""
        try:
            return self.topomap.place(name)
        except UnknownPlace:
            raise UnknownPlace(f"unknown place {name!r}; taught: {', '.join(sorted(self.places()))}") from None

    def frames(self, u: str, v: str) -> tuple[int, np.ndarray, bool]:
        """``(run, frame indices in the order u -> v, reversed)`` of the edge between nodes ``u`` and ``v``.

        ``reversed`` is True when the teacher drove it the other way (v -> u),
        so that going u -> v means facing opposite to the taught frames.
        """
        e = self.topomap.edge(u, v)
        run, first, last = int(e.attrs["run"]), int(e.attrs["first"]), int(e.attrs["last"])
        idx = np.arange(first, last + 1)
        if e.source == u:
            return run, idx, False
        return run, idx[::-1].copy(), True


def build_teach_graph(runs: Sequence[TeachRun], policy: NodePolicy | None = None) -> TeachGraph:
    """The graph of ``runs`` under ``policy`` (default :class:`NamedPlaces`).

    Raises
    ------
    ConfigError
        No runs, or a policy that leaves fewer than two nodes.
    """
    if not runs:
        raise ConfigError("a teach graph needs at least one teach run")
    policy = policy or NamedPlaces()
    tm = TopoMap(frame="map", attrs={"source": "teach", "policy": type(policy).__name__, "runs": len(runs)})
    by_name: dict[str, str] = {}
    for r, run in enumerate(runs):
        choices = policy.choose(run)
        if len(choices) < 2:
            raise ConfigError(
                f"teach run {r}: {len(choices)} node(s) under {type(policy).__name__}; a graph needs two"
                " (a teach run with place names needs at least two names)"
            )
        ids: list[str] = []
        for c in choices:
            if c.name is not None and c.name in by_name:
                ids.append(by_name[c.name])
                continue
            nid = f"r{r}f{c.frame}" if c.name is None else f"p{len(by_name)}"
            tm.add_node(
                nid, run.odom[c.frame], name=c.name, kind="place" if c.name else "node", run=r, frame=int(c.frame)
            )
            if c.name is not None:
                by_name[c.name] = nid
            ids.append(nid)
        for (ca, a), (cb, b) in zip(zip(choices[:-1], ids[:-1]), zip(choices[1:], ids[1:])):
            if a == b or cb.frame <= ca.frame:
                continue
            trav = [r, int(ca.frame), int(cb.frame)]
            if tm.has_edge(a, b):
                e = tm.edge(a, b)
                e.attrs["traversals"].append(trav)  # the first traversal stays the edge's frames
                continue
            path = run.odom[ca.frame : cb.frame + 1, :2]
            tm.add_edge(
                a,
                b,
                length=polyline_length(path),
                path=path,
                run=r,
                first=int(ca.frame),
                last=int(cb.frame),
                duration=float(run.t[cb.frame] - run.t[ca.frame]),
                traversals=[trav],
            )
    return TeachGraph(tm, tuple(runs))


__all__ = [
    "NODE_POLICIES",
    "EveryDistance",
    "EveryStep",
    "NamedPlaces",
    "NodeChoice",
    "NodePolicy",
    "TeachGraph",
    "build_teach_graph",
]
