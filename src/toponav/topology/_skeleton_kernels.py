"""Numba kernels of :mod:`toponav.topology.build_floorplan`: skeleton -> pixel graph.

A skeleton is a ``(rows, cols)`` uint8 mask one pixel thin (8-connected).
Its *node pixels* are the ones whose number of skeleton neighbours is not
two (ends: one, junctions: three or more, isolated dots: none); 8-connected
clusters of node pixels form one node each. Every run of two-neighbour
pixels between node pixels is a branch. A closed loop with no node pixel
gets a node at its first pixel in scan order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)


@njit(cache=True)
def _degree(skel, dr, dc):
    rows, cols = skel.shape
    deg = np.zeros((rows, cols), dtype=np.int8)
    for r in range(rows):
        for c in range(cols):
            if skel[r, c] == 0:
                continue
            n = 0
            for k in range(8):
                rr = r + dr[k]
                cc = c + dc[k]
                if 0 <= rr < rows and 0 <= cc < cols and skel[rr, cc] != 0:
                    n += 1
            deg[r, c] = n
    return deg


@njit(cache=True)
def _trace(skel, deg, label, visited, r0, c0, r1, c1, dr, dc, out_r, out_c, pos):
    """Walk from node pixel (r0, c0) through (r1, c1) to the next node pixel; returns (end label, new pos)."""
    rows, cols = skel.shape
    out_r[pos] = r0
    out_c[pos] = c0
    pos += 1
    pr, pc = r0, c0
    cr, cc = r1, c1
    while True:
        out_r[pos] = cr
        out_c[pos] = cc
        pos += 1
        if label[cr, cc] >= 0:
            return label[cr, cc], pos
        visited[cr, cc] = 1
        nr, nc = -1, -1
        for k in range(8):
            rr = cr + dr[k]
            c2 = cc + dc[k]
            if not (0 <= rr < rows and 0 <= c2 < cols) or skel[rr, c2] == 0:
                continue
            if rr == pr and c2 == pc:
                continue
            if label[rr, c2] >= 0 or visited[rr, c2] == 0:
                nr, nc = rr, c2
                if label[rr, c2] >= 0:
                    break  # prefer stepping onto a node pixel
        if nr < 0:
            return -1, pos
        pr, pc = cr, cc
        cr, cc = nr, nc


@njit(cache=True)
def skeleton_graph(skel):
    """Nodes and branches of a one-pixel-thin skeleton.

    Parameters
    ----------
    skel
        ``(rows, cols)`` uint8, non-zero on the skeleton.

    Returns
    -------
    label
        ``(rows, cols)`` int32: node id of node pixels, -1 elsewhere.
    n_nodes
        Number of nodes.
    eu, ev
        ``(E,)`` int64 node ids at the two ends of each branch (``-1`` for a
        branch that dead-ends in a pixel already walked, which a thin
        skeleton does not have).
    off
        ``(E + 1,)`` int64 offsets into ``pr``, ``pc``.
    pr, pc
        Branch pixels in walking order, end pixels included.
    """
    dr = _DR
    dc = _DC
    rows, cols = skel.shape
    deg = _degree(skel, dr, dc)
    label = np.full((rows, cols), -1, dtype=np.int32)
    n_skel = 0
    for r in range(rows):
        for c in range(cols):
            if skel[r, c] != 0:
                n_skel += 1
    stack_r = np.empty(n_skel + 1, dtype=np.int64)
    stack_c = np.empty(n_skel + 1, dtype=np.int64)
    n_nodes = 0
    for r in range(rows):
        for c in range(cols):
            if skel[r, c] == 0 or deg[r, c] == 2 or label[r, c] >= 0:
                continue
            top = 0
            stack_r[0] = r
            stack_c[0] = c
            label[r, c] = n_nodes
            top = 1
            while top > 0:
                top -= 1
                cr = stack_r[top]
                cc = stack_c[top]
                for k in range(8):
                    rr = cr + dr[k]
                    c2 = cc + dc[k]
                    if 0 <= rr < rows and 0 <= c2 < cols and skel[rr, c2] != 0:
                        if deg[rr, c2] != 2 and label[rr, c2] < 0:
                            label[rr, c2] = n_nodes
                            stack_r[top] = rr
                            stack_c[top] = c2
                            top += 1
            n_nodes += 1
    cap = 3 * n_skel + 16
    out_r = np.empty(cap, dtype=np.int64)
    out_c = np.empty(cap, dtype=np.int64)
    eu = np.empty(cap, dtype=np.int64)
    ev = np.empty(cap, dtype=np.int64)
    off = np.empty(cap + 1, dtype=np.int64)
    visited = np.zeros((rows, cols), dtype=np.uint8)
    n_e = 0
    pos = 0
    off[0] = 0
    for r in range(rows):
        for c in range(cols):
            if label[r, c] < 0:
                continue
            for k in range(8):
                rr = r + dr[k]
                c2 = c + dc[k]
                if not (0 <= rr < rows and 0 <= c2 < cols) or skel[rr, c2] == 0:
                    continue
                if label[rr, c2] >= 0 or visited[rr, c2] != 0:
                    continue
                end, pos = _trace(skel, deg, label, visited, r, c, rr, c2, dr, dc, out_r, out_c, pos)
                eu[n_e] = label[r, c]
                ev[n_e] = end
                n_e += 1
                off[n_e] = pos
    # Closed loops without node pixels.
    for r in range(rows):
        for c in range(cols):
            if skel[r, c] == 0 or deg[r, c] != 2 or visited[r, c] != 0 or label[r, c] >= 0:
                continue
            label[r, c] = n_nodes
            n_nodes += 1
            for k in range(8):
                rr = r + dr[k]
                c2 = c + dc[k]
                if 0 <= rr < rows and 0 <= c2 < cols and skel[rr, c2] != 0 and visited[rr, c2] == 0:
                    end, pos = _trace(skel, deg, label, visited, r, c, rr, c2, dr, dc, out_r, out_c, pos)
                    eu[n_e] = label[r, c]
                    ev[n_e] = end
                    n_e += 1
                    off[n_e] = pos
                    break
    return (
        label,
        n_nodes,
        eu[:n_e].copy(),
        ev[:n_e].copy(),
        off[: n_e + 1].copy(),
        out_r[:pos].copy(),
        out_c[:pos].copy(),
    )
