"""Graph relaxation against known answers, and against gtsam on the same cost."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.pose_graph import PoseGraph
from toponav.core.se2 import relative
from toponav.localization.relaxation import RelaxConfig, cost, gtsam_available, lago_initial, relax

I3 = np.eye(3)


def _graph(poses, edges, truth=None, info=None):
    truth = poses if truth is None else truth
    i = [a for a, b in edges]
    j = [b for a, b in edges]
    z = np.array([relative(truth[a], truth[b]) for a, b in edges])
    return PoseGraph(np.array(poses, float), i, j, z, np.array([I3 if info is None else info] * len(edges)))


def test_conflicting_closure_has_the_least_squares_answer():
    # odometry 1 m + 1 m along x, a closure saying node 2 is 1.8 m from node 0, equal weights:
    # minimise (x1 - 1)^2 + (x2 - x1 - 1)^2 + (x2 - 1.8)^2 -> x1 = 2.8/3, x2 = 5.6/3
    z = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.8, 0, 0]])
    g = PoseGraph(np.array([[0, 0, 0], [1.1, 0.2, 0.1], [2.3, -0.1, 0.0]], float), [0, 1, 0], [1, 2, 2], z, [I3] * 3)
    for initial in ("given", "lago"):
        r = relax(g, RelaxConfig(backend="scipy", initial=initial))
        assert r.poses[1] == pytest.approx([2.8 / 3, 0, 0], abs=1e-6)
        assert r.poses[2] == pytest.approx([5.6 / 3, 0, 0], abs=1e-6)
        assert r.cost == pytest.approx(0.5 * 3 * (0.2 / 3) ** 2, rel=1e-6)
        assert r.cost < r.initial_cost


def test_a_square_loop_is_recovered_from_a_drifted_start():
    rng = np.random.default_rng(0)
    truth = []
    for k in range(16):  # a 4 x 4 m square, four poses a side, turning left at the corners
        side, t = divmod(k, 4)
        th = side * math.pi / 2
        corner = [(0, 0), (4, 0), (4, 4), (0, 4)][side]
        truth.append([corner[0] + t * math.cos(th), corner[1] + t * math.sin(th), th])
    truth = np.array(truth)
    truth[:, 2] = (truth[:, 2] + np.pi) % (2 * np.pi) - np.pi
    edges = [(k, k + 1) for k in range(15)] + [(15, 0), (2, 10)]
    drift = truth.copy()
    drift[1:] += np.cumsum(rng.normal(0, [0.05, 0.05, 0.03], (15, 3)), axis=0)
    g = _graph(drift, edges, truth)
    assert cost(g, truth) == pytest.approx(0.0, abs=1e-18)
    r = relax(g, RelaxConfig(backend="scipy"))
    assert r.cost < 1e-12
    assert np.abs(r.poses[:, :2] - truth[:, :2]).max() < 1e-5
    # LAGO alone already lands near the answer (the measurements are exact)
    assert np.abs(lago_initial(g)[:, :2] - truth[:, :2]).max() < 1e-6


@pytest.mark.skipif(not gtsam_available(), reason="gtsam is not installed")
def test_scipy_and_gtsam_agree_on_a_noisy_graph():
    from toponav.localization.relaxation import gtsam_cost

    rng = np.random.default_rng(1)
    n = 40
    truth = np.column_stack([np.cos(np.arange(n) * 0.3) * 5, np.sin(np.arange(n) * 0.3) * 5, np.arange(n) * 0.3])
    truth[:, 2] = (truth[:, 2] + np.pi) % (2 * np.pi) - np.pi
    edges = [(k, k + 1) for k in range(n - 1)] + [(0, 21), (5, 26), (10, 31)]
    g0 = _graph(truth, edges)
    z = g0.measurements + rng.normal(0, [0.05, 0.05, 0.01], g0.measurements.shape)
    info = np.diag([400.0, 400.0, 1e4])
    g = PoseGraph(truth + rng.normal(0, 0.3, truth.shape), g0.i, g0.j, z, [info] * len(edges))
    a = relax(g, RelaxConfig(backend="scipy"))
    b = relax(g, RelaxConfig(backend="gtsam"))
    assert a.cost == pytest.approx(b.cost, rel=1e-6)
    assert gtsam_cost(g, a.poses) == pytest.approx(a.cost, rel=1e-9)  # one cost, two implementations


def test_bad_graphs_and_configs_are_refused():
    with pytest.raises(ConfigError, match="outside"):
        PoseGraph(np.zeros((2, 3)), [0], [2], np.zeros((1, 3)), [I3])
    with pytest.raises(ConfigError, match="positive definite"):
        PoseGraph(np.zeros((2, 3)), [0], [1], np.zeros((1, 3)), [np.zeros((3, 3))])
    with pytest.raises(ConfigError, match="backend"):
        RelaxConfig(backend="ceres")
    with pytest.raises(ConfigError, match="initial"):
        RelaxConfig(initial="zero")
