"""Odometry motion model (Thrun et al., ``sample_motion_model_odometry``).

The increment between two odometry poses is split into a rotation ``rot1``
towards the direction of travel, a translation ``trans`` and a final rotation
``rot2``. Each is perturbed by zero-mean Gaussian noise whose standard
deviation grows with the motion, with four coefficients:

- ``alpha1``: rotation noise from rotation,
- ``alpha2``: rotation noise from translation,
- ``alpha3``: translation noise from translation,
- ``alpha4``: translation noise from rotation.

As in Nav2 AMCL's ``diff`` model the coefficients scale *variances*
(``sd = sqrt(alpha1 rot**2 + alpha2 trans**2)``), and the rotations enter the
noise through their distance to 0 or pi, so backing up does not count as a
half turn. Unlike AMCL, which sets ``rot1 = 0`` below 1 cm of translation
(moving a tiny step backwards would otherwise flip the direction of travel),
the mean motion here always reproduces the odometry increment exactly; below
1 cm only the noise ignores ``rot1``.

Note the order: :attr:`toponav.core.types.RobotSpec.odom_alphas` lists the
same four coefficients in the same order (rot<-rot, rot<-trans, trans<-trans,
trans<-rot).
"""

from __future__ import annotations

import math

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import relative
from toponav.localization._mcl_kernels import odometry_motion

# Below this translation [m] the heading of travel is meaningless (in-place
# rotations): its rotation does not feed the noise model.
SMALL_TRANSLATION = 0.01


def _rot_noise(a: float) -> float:
    """Distance [rad] of ``a`` to 0 or pi: backwards motion is not a turn."""
    a = abs(math.remainder(a, 2.0 * math.pi))
    return min(a, math.pi - a)


def odometry_delta(T_odom_base_prev, T_odom_base_now) -> tuple[float, float, float]:
    """The odometry increment as ``(rot1, trans, rot2)`` [rad, m, rad].

    Parameters
    ----------
    T_odom_base_prev, T_odom_base_now
        ``(3,)`` odometry poses before and after the motion.
    """
    d = relative(
        np.asarray(T_odom_base_prev, dtype=np.float64), np.asarray(T_odom_base_now, dtype=np.float64)
    )
    trans = math.hypot(d[0], d[1])
    rot1 = math.atan2(d[1], d[0]) if trans > 0.0 else 0.0
    rot2 = math.remainder(float(d[2]) - rot1, 2.0 * math.pi)
    return rot1, trans, rot2


def motion_noise_std(rot1: float, trans: float, rot2: float, alphas) -> tuple[float, float, float]:
    """Noise standard deviations ``(sd_rot1, sd_trans, sd_rot2)`` of one increment."""
    a1, a2, a3, a4 = (float(a) for a in alphas)
    r1 = 0.0 if trans < SMALL_TRANSLATION else _rot_noise(rot1)
    r2 = _rot_noise(rot2) if trans >= SMALL_TRANSLATION else _rot_noise(rot1 + rot2)
    sd_r1 = math.sqrt(a1 * r1 * r1 + a2 * trans * trans)
    sd_t = math.sqrt(a3 * trans * trans + a4 * r1 * r1 + a4 * r2 * r2)
    sd_r2 = math.sqrt(a1 * r2 * r2 + a2 * trans * trans)
    return sd_r1, sd_t, sd_r2


def sample_motion_model_odometry(
    particles,
    T_odom_base_prev,
    T_odom_base_now,
    alphas,
    rng: np.random.Generator,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Move particles by one noisy odometry increment.

    Parameters
    ----------
    particles
        ``(N, 3)`` poses ``T_map_base`` [m, m, rad] before the motion.
    T_odom_base_prev, T_odom_base_now
        ``(3,)`` odometry poses before and after the motion.
    alphas
        ``(alpha1, alpha2, alpha3, alpha4)``, see the module docstring.
    rng
        Source of the noise; draws ``(N, 3)`` standard normals (none when
        every alpha is zero).
    out
        Optional ``(N, 3)`` float64 output, may be ``particles`` itself.

    Returns
    -------
    numpy.ndarray
        ``(N, 3)`` poses after the motion, theta wrapped to ``[-pi, pi)``.
    """
    p = np.ascontiguousarray(particles, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"particles must be (N, 3), got shape {p.shape}")
    al = tuple(float(a) for a in alphas)
    if len(al) != 4 or any(not (a >= 0.0) for a in al):
        raise ConfigError(f"alphas must be four non-negative numbers, got {alphas!r}")
    if out is None:
        out = np.empty_like(p)
    rot1, trans, rot2 = odometry_delta(T_odom_base_prev, T_odom_base_now)
    sd = motion_noise_std(rot1, trans, rot2, al)
    if any(s > 0.0 for s in sd):
        noise = rng.standard_normal((p.shape[0], 3))
    else:
        noise = np.zeros((p.shape[0], 3))
    return odometry_motion(p, rot1, trans, rot2, sd[0], sd[1], sd[2], noise, out)


def gaussian_poses(mean, std, n: int, rng: np.random.Generator, on_free=None, tries: int = 20) -> np.ndarray:
    """``(n, 3)`` poses drawn from ``N(mean, diag(std**2))`` (``(3,)`` each; theta not wrapped).

    With ``on_free`` (``(K, 2)`` points -> ``(K,)`` bool), poses that fall outside free space are
    drawn again, up to ``tries`` times: a filter re-seeded inside a solid block would find every
    end point on occupied cells there, and such a pose can outscore the robot's own.
    """
    mean = np.asarray(mean, dtype=np.float64)
    std = np.asarray(std, dtype=np.float64)
    p = mean + std * rng.standard_normal((n, 3))
    if on_free is not None:
        for _ in range(tries):
            bad = np.flatnonzero(~on_free(p[:, :2]))
            if bad.size == 0:
                break
            p[bad] = mean + std * rng.standard_normal((bad.size, 3))
    return p
