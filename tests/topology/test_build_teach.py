"""Graphs from teach runs: nodes by policy, edges holding frames, routes merged by name."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError, UnknownPlace
from toponav.core.teach import PLACE, TeachEvent, TeachRun
from toponav.planning.route import plan_route
from toponav.topology.build_teach import EveryDistance, EveryStep, NamedPlaces, build_teach_graph


def _run(names_at, n=41, step=0.1, turn_at=None):
    x = np.arange(n) * step
    th = np.zeros(n)
    if turn_at is not None:
        th[turn_at:] = 0.5
    odom = np.column_stack([x, np.zeros(n), th])
    events = tuple(TeachEvent(f, f * 0.2, PLACE, name) for f, name in names_at)
    return TeachRun(t=np.arange(n) * 0.2, odom=odom, images=[np.zeros((4, 8, 3), np.uint8)] * n, events=events)


def test_named_places_graph():
    g = build_teach_graph([_run([(0, "a"), (20, "b"), (40, "c")])])
    tm = g.topomap
    assert len(tm) == 3 and tm.number_of_edges == 2 and set(g.places()) == {"a", "b", "c"}
    run_i, frames, rev = g.frames(g.node_of("b"), g.node_of("a"))
    assert run_i == 0 and rev and frames[0] == 20 and frames[-1] == 0
    e = tm.edge(g.node_of("a"), g.node_of("b"))
    assert e.attrs["duration"] == pytest.approx(4.0) and e.length == pytest.approx(2.0)
    with pytest.raises(UnknownPlace, match="taught: a, b, c"):
        g.node_of("z")


def test_routes_merge_by_name_across_runs():
    r1 = _run([(0, "a"), (20, "b")])
    r2 = _run([(0, "b"), (20, "c"), (40, "a")])
    g = build_teach_graph([r1, r2])
    tm = g.topomap
    assert len(tm) == 3 and tm.number_of_edges == 3
    a, c = g.node_of("a"), g.node_of("c")
    route = plan_route(tm, a, c, cost="time", heuristic=False)
    assert route.nodes == [a, c]  # the direct taught edge c-a (4 s) beats a-b-c (8 s)
    assert g.frames(a, c)[0] == 1  # its frames are the second run's


def test_other_policies_and_repeat_traversals():
    run = _run([(0, "a"), (20, "b"), (40, "a")], turn_at=30)
    g = build_teach_graph([run])
    e = g.topomap.edge(g.node_of("a"), g.node_of("b"))
    assert len(e.attrs["traversals"]) == 2 and e.attrs["first"] == 0  # the first traversal holds the frames
    dist = build_teach_graph([run], EveryDistance(spacing=1.0))
    assert len(dist.topomap) == 4  # a (named at 0 m and 4 m: one node), 1 m, b (2 m), 3 m
    merged = build_teach_graph([run], EveryDistance(spacing=0.5, merge=lambda r, i, j: True))
    assert len(merged.topomap) < len(build_teach_graph([run], EveryDistance(spacing=0.5)).topomap)
    steps = build_teach_graph([run], EveryStep())
    assert len(steps.topomap) >= 8  # every 0.5 m, plus the 0.5 rad turn
    with pytest.raises(ConfigError, match="needs two"):
        build_teach_graph([_run([(0, "a")])], NamedPlaces())
