"""Bulk CSR construction: the counting sort gives the arrays of a stable sort by tail."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.planning.route import CSRGraph


def _reference(n, s, t, w, directed):
    eid = np.arange(len(s))
    if not directed:
        s, t, w, eid = np.r_[s, t], np.r_[t, s], np.r_[w, w], np.r_[eid, eid]
    order = np.argsort(s, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(s, minlength=n), out=indptr[1:])
    return indptr, t[order], w[order], eid[order]


@pytest.mark.parametrize("directed", [False, True])
def test_from_arrays_equals_a_stable_sort(directed):
    rng = np.random.default_rng(1)
    n = 60  # some nodes isolated, some edges repeated, one self-loop
    s = rng.integers(0, 45, 300)
    t = rng.integers(0, 45, 300)
    s[:5] = t[:5] = 7
    s[10:20], t[10:20] = 3, 4
    w = rng.uniform(0.0, 5.0, 300)
    g = CSRGraph.from_arrays(n, s, t, w, rng.uniform(0, 10, (n, 2)), directed=directed)
    indptr, idx, ww, eid = _reference(n, s, t, w, directed)
    np.testing.assert_array_equal(g.indptr, indptr)
    np.testing.assert_array_equal(g.indices, idx)
    np.testing.assert_array_equal(g.weights, ww)
    np.testing.assert_array_equal(g.arc_edge, eid)
    np.testing.assert_array_equal(g.arc_tail, np.repeat(np.arange(n), np.diff(indptr)))


def test_heuristic_scale_is_the_smallest_weight_per_length():
    rng = np.random.default_rng(2)
    n = 40
    xy = rng.uniform(0, 10, (n, 2))
    xy[5] = xy[6]  # a zero-length edge does not count
    s = np.r_[rng.integers(0, n, 100), 5]
    t = np.r_[rng.integers(0, n, 100), 6]
    d = np.hypot(*(xy[s] - xy[t]).T)
    w = d * rng.uniform(1.0, 2.0, s.size)
    w[-1] = 0.0
    g = CSRGraph.from_arrays(n, s, t, w, xy)
    pos = d > 0
    assert g.hscale == pytest.approx(float(np.min(w[pos] / d[pos])) * (1 - 1e-9), rel=1e-15)
    empty = CSRGraph.from_arrays(3, [], [], [], np.zeros((3, 2)))
    assert empty.hscale == 0.0 and empty.m == 0
