"""Numba kernels for shortest paths on a CSR graph: Dijkstra and A* on a 4-ary heap.

The kernels never allocate: the caller owns the work arrays and reuses them
between queries. A node's entries in ``g`` / ``pred_arc`` are valid only when
``stamp[node] >= 2 * qid`` (``2 * qid`` open, ``2 * qid + 1`` settled), so a
query touches only the nodes it explores instead of resetting ``O(n)`` arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from toponav.planning._heap import heap_pop, heap_push

FOUND = 1
NOT_FOUND = 0
HEAP_FULL = -2


@njit(cache=True)
def csr_search(
    indptr, indices, weights, xs, ys, hscale, source, target, g, pred_arc, stamp, qid, heap_keys, heap_vals
):
    """Shortest path from ``source`` to ``target`` (A* when ``hscale > 0``).

    Parameters
    ----------
    indptr, indices, weights
        CSR adjacency: arcs of node ``u`` are ``indptr[u]:indptr[u + 1]``.
    xs, ys
        Node positions, for the heuristic ``hscale * |p - p_target|``.
    target
        Goal node, or -1 to settle every reachable node (single-source Dijkstra).
    g, pred_arc, stamp
        Work arrays ``(n,)``: cost so far, arc that reached the node, stamp.
    qid
        This query's id (> every earlier id used with the same ``stamp``).
    heap_keys, heap_vals
        Heap storage; its length bounds the number of pushes.

    Returns
    -------
    status, settled
        ``FOUND`` / ``NOT_FOUND`` / ``HEAP_FULL``, and the number of settled nodes.
    """
    open_mark = 2 * qid
    closed_mark = open_mark + 1
    use_h = hscale > 0.0 and target >= 0
    gx = 0.0
    gy = 0.0
    if target >= 0:
        gx = xs[target]
        gy = ys[target]
    cap = heap_keys.shape[0]
    g[source] = 0.0
    pred_arc[source] = -1
    stamp[source] = open_mark
    h0 = 0.0
    if use_h:
        h0 = hscale * np.sqrt((xs[source] - gx) ** 2 + (ys[source] - gy) ** 2)
    size = heap_push(heap_keys, heap_vals, 0, h0, source)
    settled = 0
    while size > 0:
        u = heap_vals[0]
        size = heap_pop(heap_keys, heap_vals, size)
        if stamp[u] == closed_mark:
            continue
        stamp[u] = closed_mark
        settled += 1
        if u == target:
            return FOUND, settled
        gu = g[u]
        for a in range(indptr[u], indptr[u + 1]):
            v = indices[a]
            nd = gu + weights[a]
            if stamp[v] >= open_mark and nd >= g[v]:
                continue
            # A settled node is re-opened only if the heuristic was inconsistent (float rounding).
            g[v] = nd
            pred_arc[v] = a
            stamp[v] = open_mark
            if size >= cap:
                return HEAP_FULL, settled
            key = nd
            if use_h:
                key += hscale * np.sqrt((xs[v] - gx) ** 2 + (ys[v] - gy) ** 2)
            size = heap_push(heap_keys, heap_vals, size, key, v)
    if target < 0:
        return FOUND, settled
    return NOT_FOUND, settled


@njit(cache=True)
def trace_arcs(pred_arc, arc_tail, target):
    """Arcs ``(K,)`` from the source to ``target``, following ``pred_arc`` back."""
    k = 0
    v = target
    while pred_arc[v] >= 0:
        k += 1
        v = arc_tail[pred_arc[v]]
    out = np.empty(k, dtype=np.int64)
    v = target
    for i in range(k - 1, -1, -1):
        a = pred_arc[v]
        out[i] = a
        v = arc_tail[a]
    return out


@njit(cache=True)
def arc_tails(indptr, out):
    """``out[a]`` = the node whose arc ``a`` is (``np.repeat(arange(n), diff(indptr))``)."""
    for u in range(indptr.shape[0] - 1):
        for a in range(indptr[u], indptr[u + 1]):
            out[a] = u
    return out


@njit(cache=True)
def min_weight_per_length(indptr, indices, weights, xs, ys):
    """Smallest ``weights[a] / |p_tail - p_head|`` over the arcs of positive length; ``inf`` if none."""
    best = np.inf
    for u in range(indptr.shape[0] - 1):
        xu = xs[u]
        yu = ys[u]
        for a in range(indptr[u], indptr[u + 1]):
            v = indices[a]
            d = math.hypot(xu - xs[v], yu - ys[v])
            if d > 0.0:
                r = weights[a] / d
                if r < best:
                    best = r
    return best


@njit(cache=True)
def csr_from_edges(n, sources, targets, weights, directed, indptr, indices, arc_weights, arc_edge):
    """Counting sort of an edge list into CSR arrays (stable: arcs of a node keep the edge order).

    With ``directed`` False every edge ``e = (s, t)`` gives the arcs ``s -> t``
    and ``t -> s``; the arcs of a node come in the order of the list
    ``[edges as given] + [edges reversed]``, as a stable sort of that list by
    tail would give. ``indptr`` is ``(n + 1,)``; the other outputs hold one
    entry per arc.
    """
    m = sources.shape[0]
    for i in range(n + 1):
        indptr[i] = 0
    for e in range(m):
        indptr[sources[e] + 1] += 1
        if not directed:
            indptr[targets[e] + 1] += 1
    for i in range(n):
        indptr[i + 1] += indptr[i]
    fill = indptr[:-1].copy()
    for e in range(m):
        u = sources[e]
        k = fill[u]
        fill[u] = k + 1
        indices[k] = targets[e]
        arc_weights[k] = weights[e]
        arc_edge[k] = e
    if not directed:
        for e in range(m):
            u = targets[e]
            k = fill[u]
            fill[u] = k + 1
            indices[k] = sources[e]
            arc_weights[k] = weights[e]
            arc_edge[k] = e
