"""SE(2) on ``(3,)`` poses and ``(N, 3)`` batches of ``(x, y, theta)``.

A pose ``T_a_b`` is the pose of frame ``b`` expressed in frame ``a``. Compose
so adjacent frames cancel: ``T_a_c = compose(T_a_b, T_b_c)``. Angles are wrapped
to ``[-pi, pi)``. Every function broadcasts a single pose against a batch.
"""

from __future__ import annotations

import numpy as np

_TWO_PI = 2.0 * np.pi


def wrap_angle(a):
    """Wrap angles [rad] to ``[-pi, pi)``; works on scalars and arrays.

    Examples
    --------
    >>> import numpy as np
    >>> float(wrap_angle(3 * np.pi / 2)) == -np.pi / 2
    True
    >>> wrap_angle([np.pi, -np.pi, 7.0]).round(4)  # pi wraps to -pi
    array([-3.1416, -3.1416,  0.7168])
    """
    return (np.asarray(a, dtype=np.float64) + np.pi) % _TWO_PI - np.pi


def _as_poses(p) -> np.ndarray:
    arr = np.asarray(p, dtype=np.float64)
    if arr.shape[-1:] != (3,) or arr.ndim > 2:
        raise ValueError(f"expected a pose (3,) or poses (N, 3), got shape {arr.shape}")
    return arr


def compose(T_a_b, T_b_c) -> np.ndarray:
    """``T_a_c = T_a_b (+) T_b_c``; shapes ``(3,)`` or ``(N, 3)``, broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> T_map_base = np.array([1.0, 2.0, np.pi / 2])
    >>> T_base_laser = np.array([0.2, 0.0, 0.0])  # 20 cm ahead of the base
    >>> compose(T_map_base, T_base_laser).round(6)  # ahead of a base facing +y is +y
    array([1.      , 2.2     , 1.570796])
    >>> compose(T_map_base, np.zeros((2, 3))).shape  # one pose against a batch
    (2, 3)
    """
    a = _as_poses(T_a_b)
    b = _as_poses(T_b_c)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    th = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack([x, y, th], axis=-1)


def inverse(T_a_b) -> np.ndarray:
    """``T_b_a``, the inverse of ``T_a_b``.

    Examples
    --------
    >>> import numpy as np
    >>> T = np.array([1.0, 2.0, 0.5])
    >>> np.allclose(compose(T, inverse(T)), 0.0)
    True
    """
    a = _as_poses(T_a_b)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def relative(T_a_b, T_a_c) -> np.ndarray:
    """``T_b_c = inverse(T_a_b) (+) T_a_c``: pose of ``c`` seen from ``b``.

    Examples
    --------
    The odometry increment between two cumulative odometry poses, in the first ``base_link``:

    >>> import numpy as np
    >>> relative([0.0, 0.0, np.pi / 2], [0.0, 1.0, np.pi / 2]).round(6)  # 1 m straight ahead
    array([1., 0., 0.])
    """
    return compose(inverse(T_a_b), T_a_c)


def transform_points(T_a_b, p_b) -> np.ndarray:
    """Points ``p_b`` ``(M, 2)`` in frame ``b`` to frame ``a`` (one pose ``(3,)``).

    With a batch of poses ``(N, 3)`` and points ``(M, 2)`` the result is
    ``(N, M, 2)``.

    Examples
    --------
    >>> import numpy as np
    >>> p_laser = np.array([[1.0, 0.0], [0.0, 1.0]])
    >>> transform_points([2.0, 0.0, np.pi / 2], p_laser).round(6)
    array([[2., 1.],
           [1., 0.]])
    >>> transform_points(np.zeros((4, 3)), p_laser).shape
    (4, 2, 2)
    """
    T = _as_poses(T_a_b)
    p = np.asarray(p_b, dtype=np.float64)
    if p.shape[-1] != 2:
        raise ValueError(f"expected points (M, 2), got shape {p.shape}")
    c, s = np.cos(T[..., 2]), np.sin(T[..., 2])
    if T.ndim == 2:
        c, s = c[:, None], s[:, None]
        tx, ty = T[:, 0, None], T[:, 1, None]
    else:
        tx, ty = T[0], T[1]
    x = tx + c * p[..., 0] - s * p[..., 1]
    y = ty + s * p[..., 0] + c * p[..., 1]
    return np.stack([x, y], axis=-1)


def distance(p, q) -> np.ndarray:
    """Euclidean distance [m] between the positions of poses or points.

    Examples
    --------
    >>> float(distance([0.0, 0.0, 1.0], [3.0, 4.0, -2.0]))  # headings ignored
    5.0
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    return np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1])


def near(p, q, dxy: float, dth: float) -> bool:
    """Whether poses ``p`` and ``q`` ``(3,)`` lie within ``dxy`` [m] and ``dth`` [rad] of each other.

    Examples
    --------
    >>> near([0.0, 0.0, 3.1], [0.1, 0.0, -3.1], dxy=0.2, dth=0.1)  # headings across +-pi
    True
    """
    return bool(distance(p, q) <= dxy and abs(float(wrap_angle(float(p[2]) - float(q[2])))) <= dth)
