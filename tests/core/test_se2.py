import numpy as np
import pytest

from toponav.core.se2 import compose, distance, inverse, relative, transform_points, wrap_angle


def _random_poses(rng, n):
    return np.column_stack([rng.uniform(-10, 10, n), rng.uniform(-10, 10, n), rng.uniform(-np.pi, np.pi, n)])


def _mat(p):
    c, s = np.cos(p[2]), np.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1]])


def test_wrap_angle_range_and_identity():
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert wrap_angle(np.pi) == pytest.approx(-np.pi)


def test_compose_matches_homogeneous_matrices():
    rng = np.random.default_rng(0)
    a, b = _random_poses(rng, 50), _random_poses(rng, 50)
    c = compose(a, b)
    for i in range(50):
        m = _mat(a[i]) @ _mat(b[i])
        np.testing.assert_allclose(c[i, :2], m[:2, 2], atol=1e-12)
        assert np.isclose(np.cos(c[i, 2]), m[0, 0]) and np.isclose(np.sin(c[i, 2]), m[1, 0])


def test_inverse_and_relative():
    rng = np.random.default_rng(1)
    a, b = _random_poses(rng, 30), _random_poses(rng, 30)
    np.testing.assert_allclose(compose(a, inverse(a)), np.zeros((30, 3)), atol=1e-12)
    r = relative(a, b)
    back = compose(a, r)
    np.testing.assert_allclose(back[:, :2], b[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(back[:, 2] - b[:, 2]), 0, atol=1e-12)


def test_broadcast_single_against_batch():
    rng = np.random.default_rng(2)
    a = _random_poses(rng, 1)[0]
    b = _random_poses(rng, 7)
    np.testing.assert_allclose(compose(a, b), np.array([compose(a, bi) for bi in b]))


def test_transform_points_single_and_batch():
    T = np.array([1.0, 2.0, np.pi / 2])
    p = np.array([[1.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(transform_points(T, p), [[1.0, 3.0], [0.0, 2.0]], atol=1e-12)
    Ts = np.stack([T, np.zeros(3)])
    out = transform_points(Ts, p)
    assert out.shape == (2, 2, 2)
    np.testing.assert_allclose(out[1], p)


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        compose(np.zeros((3, 1)), np.zeros(3))
    with pytest.raises(ValueError):
        transform_points(np.zeros(3), np.zeros((4, 3)))


def test_distance():
    assert distance([0, 0, 1], [3, 4]) == pytest.approx(5.0)
