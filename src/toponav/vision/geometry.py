"""Geometric verification: a 2D similarity between two images' matched keypoints by 2-point RANSAC.

A similarity ``q = s R(theta) p + t`` (rotation, translation, scale) has four
unknowns, so two point pairs fix it: with points as complex numbers,
``q = a p + b`` with ``a = (q1 - q2) / (p1 - p2)`` and ``b = q1 - a p1``. RANSAC
draws pairs of matches, scores each hypothesis by its inliers (reprojection
error below a threshold) and refits the best on its inliers by least
squares. This is the image-plane motion the qualitative-localization method
verifies loop closures with.

A heading change is not ``Similarity.tx``: the fitted translation is that
of the image origin (the top-left corner), so any scale or rotation about
the image centre moves it (8-43 deg of error as a heading on simulated
closures). :meth:`Similarity.shift_at` gives the displacement of a chosen
point (the image centre), and :func:`median_column_shift` the median x shift
of the inlier pairs, which is what the qualitative-localization method turns
into a heading change (:func:`heading_change` does it through the features'
bearings, for any camera model).

On a panorama the x axis wraps: give ``wrap_width`` and x differences are
taken modulo the image width. A wrapped similarity only makes sense near
scale 1 and rotation 0 (a panorama's motion is mostly an x shift), which is
what the unwrapping assumes: each pair's x difference in the second image is
taken as the copy closest to its difference in the first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError


@dataclass(frozen=True)
class RansacConfig:
    """Parameters of :func:`ransac_similarity`.

    Parameters
    ----------
    threshold
        Inlier reprojection error [px].
    iterations
        Hypotheses drawn.
    min_inliers
        Fewer inliers than this and the estimate is flagged ``ok = False``.
    min_pair_distance
        Pairs of points closer than this [px] make no hypothesis (ill-conditioned).
    """

    threshold: float = 3.0
    iterations: int = 200
    min_inliers: int = 8
    min_pair_distance: float = 4.0

    def __post_init__(self) -> None:
        if not self.threshold > 0:
            raise ConfigError(f"threshold must be positive, got {self.threshold!r}")
        if int(self.iterations) < 1:
            raise ConfigError(f"iterations must be >= 1, got {self.iterations!r}")
        if int(self.min_inliers) < 2:
            raise ConfigError(f"min_inliers must be >= 2, got {self.min_inliers!r}")
        if self.min_pair_distance < 0:
            raise ConfigError("min_pair_distance must be >= 0")


@dataclass(frozen=True)
class Similarity:
    """A 2D similarity ``q = scale * R(rotation) p + (tx, ty)`` and the inliers that support it.

    ``inliers`` ``(N,)`` bool over the input pairs; ``ok`` is True when at
    least ``min_inliers`` support it.
    """

    scale: float
    rotation: float
    tx: float
    ty: float
    inliers: np.ndarray
    ok: bool

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.inliers))

    @property
    def matrix(self) -> np.ndarray:
        """``(2, 3)`` affine matrix ``[s R | t]``."""
        c, s = self.scale * math.cos(self.rotation), self.scale * math.sin(self.rotation)
        return np.array([[c, -s, self.tx], [s, c, self.ty]])

    def apply(self, p: np.ndarray) -> np.ndarray:
        """Map points ``(N, 2)``."""
        return np.asarray(p, dtype=np.float64) @ self.matrix[:, :2].T + self.matrix[:, 2]

    def shift_at(self, x: float, y: float) -> tuple[float, float]:
        """Displacement ``(dx, dy)`` [px] of the point ``(x, y)``: ``apply(p) - p``.

        At the image centre this is the image motion a pure camera rotation
        about the vertical axis makes (``tx`` is the shift of the corner ``(0, 0)``).
        """
        q = self.apply(np.array([[x, y]], dtype=np.float64))[0]
        return float(q[0] - x), float(q[1] - y)


def median_column_shift(
    p: np.ndarray, q: np.ndarray, inliers: np.ndarray, *, wrap_width: float | None = None
) -> float:
    """Median x shift ``q.x - p.x`` [px] over the ``inliers`` ``(N,)`` of matched points ``p``, ``q`` ``(N, 2)``.

    With ``wrap_width`` the shifts are wrapped to ``[-w/2, w/2)``. NaN without inliers.
    """
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    m = np.asarray(inliers, dtype=bool)
    if p.shape != q.shape or p.ndim != 2 or m.shape != (p.shape[0],):
        raise ConfigError(f"p, q must be (N, 2) and inliers (N,), got {p.shape}, {q.shape}, {m.shape}")
    if not m.any():
        return float("nan")
    dx = q[m, 0] - p[m, 0]
    if wrap_width is not None:
        dx = (dx + wrap_width / 2.0) % wrap_width - wrap_width / 2.0
    return float(np.median(dx))


def heading_change(bearing_map: np.ndarray, bearing_live: np.ndarray, inliers: np.ndarray) -> float:
    """Heading of the live view relative to the map view [rad], from the inlier pairs' bearings.

    A landmark at bearing ``b`` in the map image appears at ``b - delta`` when
    the robot has turned by ``delta`` (counter-clockwise positive); the
    estimate is the median of ``b_map - b_live`` over the inliers, wrapped to
    [-pi, pi). This is the median column shift converted through the camera
    model, so it holds for a panorama and a pinhole alike. NaN without inliers.
    """
    bm = np.asarray(bearing_map, dtype=np.float64)
    bl = np.asarray(bearing_live, dtype=np.float64)
    m = np.asarray(inliers, dtype=bool)
    if bm.shape != bl.shape or m.shape != bm.shape:
        raise ConfigError(f"bearings and inliers must have one shape, got {bm.shape}, {bl.shape}, {m.shape}")
    if not m.any():
        return float("nan")
    d = (bm[m] - bl[m] + np.pi) % (2 * np.pi) - np.pi
    return float(np.median(d))


def _wrap_dx(z: np.ndarray, w: float | None) -> np.ndarray:
    if w is None:
        return z
    x = (z.real + w / 2.0) % w - w / 2.0
    return x + 1j * z.imag


def _fit_ls(p: np.ndarray, q: np.ndarray) -> tuple[complex, complex]:
    """Least-squares ``a, b`` of ``q = a p + b`` (complex points)."""
    pm, qm = p.mean(), q.mean()
    dp, dq = p - pm, q - qm
    den = float(np.sum(np.abs(dp) ** 2))
    a = complex(np.sum(dq * np.conj(dp)) / den) if den > 0 else 1.0 + 0j
    return a, complex(qm - a * pm)


def ransac_similarity(
    p: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
    config: RansacConfig | None = None,
    *,
    wrap_width: float | None = None,
) -> Similarity:
    """Estimate the similarity mapping points ``p`` onto ``q`` ``(N, 2)`` [px], robust to outliers.

    Parameters
    ----------
    p, q
        Matched pixel coordinates in the first and second image.
    rng
        Draws the minimal samples.
    config
        Threshold, iterations, minimum support.
    wrap_width
        Image width [px] of a panorama whose x axis wraps, or None.

    Returns
    -------
    Similarity
        ``ok = False`` (identity, no inliers) when fewer than two pairs or too
        little support.
    """
    c = config or RansacConfig()
    p = np.asarray(p, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 2:
        raise ConfigError(f"p and q must both be (N, 2), got {p.shape} and {q.shape}")
    n = p.shape[0]
    none = Similarity(1.0, 0.0, 0.0, 0.0, np.zeros(n, dtype=bool), False)
    if n < 2:
        return none
    zp = p[:, 0] + 1j * p[:, 1]
    zq = q[:, 0] + 1j * q[:, 1]
    it = int(c.iterations)
    i = rng.integers(0, n, it)
    j = rng.integers(0, n - 1, it)
    j = j + (j >= i)  # a second, different index
    dp = zp[i] - zp[j]
    dq = dp + _wrap_dx(zq[i] - zq[j] - dp, wrap_width)
    good = np.abs(dp) >= max(c.min_pair_distance, 1e-9)
    if not good.any():
        return none
    a = dq[good] / dp[good]
    b = zq[i[good]] - a * zp[i[good]]
    # residuals of every hypothesis on every pair: (H, N)
    res = _wrap_dx(zq[None, :] - (a[:, None] * zp[None, :] + b[:, None]), wrap_width)
    inl = np.abs(res) < c.threshold
    counts = inl.sum(axis=1)
    h = int(np.argmax(counts))
    mask = inl[h]
    best_a, best_b = complex(a[h]), complex(b[h])
    if mask.sum() >= 2:
        # Refit on the inliers, then re-select them once with the refined model.
        pred = best_a * zp[mask] + best_b
        best_a, best_b = _fit_ls(zp[mask], pred + _wrap_dx(zq[mask] - pred, wrap_width))
        r2 = _wrap_dx(zq - (best_a * zp + best_b), wrap_width)
        mask2 = np.abs(r2) < c.threshold
        if mask2.sum() >= mask.sum():
            mask = mask2
    tb = best_b
    if wrap_width is not None:
        tb = complex((tb.real + wrap_width / 2.0) % wrap_width - wrap_width / 2.0, tb.imag)
    return Similarity(
        scale=float(abs(best_a)),
        rotation=float(np.angle(best_a)),
        tx=float(tb.real),
        ty=float(tb.imag),
        inliers=mask,
        ok=bool(mask.sum() >= int(c.min_inliers)),
    )
