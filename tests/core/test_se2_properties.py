"""Property tests of SE(2): group laws, wrapping, points (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from toponav.core.se2 import compose, distance, inverse, relative, transform_points, wrap_angle

_coord = st.floats(-1e3, 1e3, allow_nan=False)
_angle = st.floats(-50.0, 50.0, allow_nan=False)
pose = st.tuples(_coord, _coord, _angle).map(lambda t: np.array(t, dtype=np.float64))
point = st.tuples(_coord, _coord).map(lambda t: np.array(t, dtype=np.float64))

settings.register_profile("toponav", max_examples=200, deadline=None)
settings.load_profile("toponav")


def _same(a, b, tol=1e-6):
    """Poses equal up to rounding (positions relative to their size, angles on the circle)."""
    scale = 1.0 + max(abs(a[0]), abs(a[1]), abs(b[0]), abs(b[1]))
    return (abs(a[0] - b[0]) <= tol * scale and abs(a[1] - b[1]) <= tol * scale
            and abs(float(wrap_angle(a[2] - b[2]))) <= tol)  # fmt: skip


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_angle_lands_in_range_and_keeps_the_direction(a):
    w = float(wrap_angle(a))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-6) and math.isclose(math.sin(w), math.sin(a), abs_tol=1e-6)


@given(pose, pose, pose)
def test_compose_is_associative(a, b, c):
    assert _same(compose(compose(a, b), c), compose(a, compose(b, c)))


@given(pose)
def test_inverse_cancels_on_both_sides(a):
    assert _same(compose(a, inverse(a)), np.zeros(3))
    assert _same(compose(inverse(a), a), np.zeros(3))
    assert _same(inverse(inverse(a)), a)


@given(pose, pose)
def test_relative_undoes_compose(a, b):
    assert _same(relative(a, compose(a, b)), b)
    assert _same(compose(a, relative(a, b)), b)


@given(pose, point, point)
def test_transform_points_is_rigid_and_agrees_with_compose(T, p, q):
    tp, tq = transform_points(T, np.stack([p, q]))
    # Distances are kept.
    assert math.isclose(float(np.hypot(*(tp - tq))), float(np.hypot(*(p - q))), rel_tol=1e-9, abs_tol=1e-6)
    # A point is the position of a pose at it.
    assert np.allclose(tp, compose(T, np.array([p[0], p[1], 0.0]))[:2], rtol=1e-9, atol=1e-6)


@given(st.lists(pose, min_size=1, max_size=8), pose)
def test_a_batch_equals_pose_by_pose(batch, b):
    A = np.stack(batch)
    out = compose(A, b)
    for i, a in enumerate(batch):
        np.testing.assert_array_equal(out[i], compose(a, b))


@given(pose, pose)
def test_distance_is_symmetric_and_relative_keeps_it(a, b):
    d = float(distance(a, b))
    assert d == float(distance(b, a))
    assert math.isclose(float(np.hypot(*relative(a, b)[:2])), d, rel_tol=1e-9, abs_tol=1e-6)
