"""Wheel odometry with the four-alpha noise model (Thrun, Burgard and Fox, *Probabilistic Robotics*, 5.4)."""

from __future__ import annotations

import math

import numpy as np

from toponav.core.errors import ConfigError


def decompose_increment(prev, curr) -> tuple[float, float, float]:
    """Split the motion ``prev -> curr`` into ``(rot1, trans, rot2)``.

    ``prev`` and ``curr`` are ``(3,)`` poses in one frame. ``rot1`` turns the
    robot towards the chord, ``trans`` [m] drives along it and ``rot2`` turns
    to the final heading. Backward motion gives a negative ``trans`` (and a
    small ``rot1``) rather than a half-turn; pure rotation gives ``rot1 = 0``.
    """
    dx = float(curr[0]) - float(prev[0])
    dy = float(curr[1]) - float(prev[1])
    th0 = float(prev[2])
    dth = _wrap(float(curr[2]) - th0)
    trans = math.hypot(dx, dy)
    if trans < 1e-12:
        return 0.0, 0.0, dth
    rot1 = _wrap(math.atan2(dy, dx) - th0)
    if abs(rot1) > 0.5 * math.pi:
        rot1 = _wrap(rot1 + math.pi)
        trans = -trans
    return rot1, trans, _wrap(dth - rot1)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class WheelOdometry:
    """Accumulates a noisy odometry pose ``T_odom_base`` from true motion.

    Each increment is decomposed into ``(rot1, trans, rot2)`` and perturbed
    with zero-mean Gaussian noise whose *variances* are

    - ``rot1``: ``a1 * rot1**2 + a2 * trans**2``
    - ``trans``: ``a3 * trans**2 + a4 * (rot1**2 + rot2**2)``
    - ``rot2``: ``a1 * rot2**2 + a2 * trans**2``

    with ``alphas = (a1, a2, a3, a4)`` ordered as
    :attr:`toponav.core.types.RobotSpec.odom_alphas` (rot<-rot, rot<-trans,
    trans<-trans, trans<-rot). With all alphas 0 the odometry is exact.

    Parameters
    ----------
    alphas
        ``(4,)`` non-negative noise coefficients.
    rng
        Source of the noise.
    start
        ``(3,)`` initial ``T_odom_base``.
    """

    def __init__(self, alphas, rng: np.random.Generator, start=(0.0, 0.0, 0.0)) -> None:
        a = tuple(float(v) for v in alphas)
        if len(a) != 4 or any(not (v >= 0.0 and math.isfinite(v)) for v in a):
            raise ConfigError(f"odometry alphas must be four non-negative numbers, got {alphas!r}")
        s = np.asarray(start, dtype=np.float64)
        if s.shape != (3,):
            raise ConfigError(f"odometry start must be (x, y, theta), got {start!r}")
        self.alphas = a
        self._noisy = any(v > 0.0 for v in a)
        self.rng = rng
        self._x, self._y, self._th = float(s[0]), float(s[1]), _wrap(float(s[2]))
        self._prev: tuple[float, float, float] | None = None

    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` current ``T_odom_base``."""
        return np.array((self._x, self._y, self._th))

    def reset(self, true_pose) -> None:
        """Set the reference true pose for :meth:`update` without moving the odometry pose."""
        self._prev = (float(true_pose[0]), float(true_pose[1]), float(true_pose[2]))

    def update(self, true_pose) -> np.ndarray:
        """Feed the next true pose ``(3,)`` (any fixed frame); return the new ``T_odom_base``.

        The first call only records the reference pose.
        """
        curr = (float(true_pose[0]), float(true_pose[1]), float(true_pose[2]))
        if self._prev is not None:
            self.apply(*decompose_increment(self._prev, curr))
        self._prev = curr
        return self.pose

    def update_increment(self, prev, curr) -> np.ndarray:
        """Apply the true motion ``prev -> curr`` (two ``(3,)`` poses); return ``T_odom_base``."""
        self.apply(*decompose_increment(prev, curr))
        self._prev = (float(curr[0]), float(curr[1]), float(curr[2]))
        return self.pose

    def apply(self, rot1: float, trans: float, rot2: float) -> None:
        """Add one ``(rot1 [rad], trans [m], rot2 [rad])`` increment, with noise."""
        if self._noisy and (trans != 0.0 or rot1 != 0.0 or rot2 != 0.0):
            a1, a2, a3, a4 = self.alphas
            t2 = trans * trans
            sd = (
                math.sqrt(a1 * rot1 * rot1 + a2 * t2),
                math.sqrt(a3 * t2 + a4 * (rot1 * rot1 + rot2 * rot2)),
                math.sqrt(a1 * rot2 * rot2 + a2 * t2),
            )
            n = self.rng.standard_normal(3)
            rot1 += sd[0] * n[0]
            trans += sd[1] * n[1]
            rot2 += sd[2] * n[2]
        h = self._th + rot1
        self._x += trans * math.cos(h)
        self._y += trans * math.sin(h)
        self._th = _wrap(h + rot2)
