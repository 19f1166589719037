"""The branch-free likelihood-field kernel: a plain reference, serial == threaded, off-grid endpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.localization._mcl_kernels import likelihood_field_parallel, likelihood_field_serial


def _reference(p, ex, ey, table, off, ox, oy, oyaw, inv_res):
    rows, cols = table.shape
    out = np.empty(p.shape[0])
    for i, (x, y, th) in enumerate(p):
        co, so = math.cos(oyaw), math.sin(oyaw)
        gx = (co * (x - ox) + so * (y - oy)) * inv_res
        gy = (-so * (x - ox) + co * (y - oy)) * inv_res
        c = math.cos(th - oyaw) * inv_res
        s = math.sin(th - oyaw) * inv_res
        acc = 0.0
        for a, b in zip(ex, ey):
            u = gx + c * a - s * b
            v = gy + s * a + c * b
            acc += float(table[int(v), int(u)]) if (0.0 <= u < cols and 0.0 <= v < rows) else float(off)
        out[i] = 1.0 + acc
    return out


def test_kernel_matches_reference_and_threads_agree_bit_for_bit():
    rng = np.random.default_rng(0)
    rows, cols = 37, 53
    table = rng.random((rows, cols)).astype(np.float32)
    off = np.float32(0.0123)
    flat = np.append(table.ravel(), off)
    res = 0.1
    # Particles inside, near and outside the grid (endpoints fall off it), one NaN pose.
    p = np.column_stack([rng.uniform(-1.0, 6.5, 700), rng.uniform(-1.0, 4.5, 700), rng.uniform(-np.pi, np.pi, 700)])
    p[3] = (np.nan, 1.0, 0.0)
    ang = np.linspace(-2.0, 2.0, 23)
    r = rng.uniform(0.1, 3.0, ang.size)
    ex, ey = np.ascontiguousarray(r * np.cos(ang)), np.ascontiguousarray(r * np.sin(ang))
    for origin in ((0.0, 0.0, 0.0), (0.4, -0.3, 0.25)):
        args = (ex, ey, flat, rows, cols, *origin, 1.0 / res)
        a = likelihood_field_serial(p, *args, np.empty(len(p)))
        b = likelihood_field_parallel(p, *args, np.empty(len(p)))
        np.testing.assert_array_equal(a, b)
        ref = _reference(p, ex, ey, table, off, *origin, 1.0 / res)
        np.testing.assert_allclose(a, ref, rtol=1e-12, atol=0.0)
    # The NaN pose reads the off-grid value for every beam.
    assert a[3] == pytest.approx(1.0 + ex.size * float(off), rel=1e-12)
    # Some endpoints were off the grid, some on it.
    assert np.any(a < 1.0 + ex.size * float(table.max()))
