"""Particle resampling: effective sample size and low-variance resampling."""

from __future__ import annotations

import numpy as np


def _normalized(weights) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ValueError(f"weights must be a non-empty (N,) array, got shape {w.shape}")
    total = w.sum()
    if not (np.isfinite(total) and total > 0.0) or np.any(w < 0.0):
        raise ValueError("weights must be non-negative and sum to a positive finite number")
    return w / total


def effective_sample_size(weights) -> float:
    """Effective sample size ``1 / sum(w_i**2)`` of ``(N,)`` weights (normalized first)."""
    w = _normalized(weights)
    return float(1.0 / np.dot(w, w))


def systematic_resample(weights, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Low-variance (systematic) resampling (Thrun et al., ``Low_variance_sampler``).

    One uniform offset ``u ~ U[0, 1/n)`` and the comb ``u + k/n``,
    ``k = 0..n-1``, over the cumulative weights: particle ``i`` is drawn
    ``floor(n w_i)`` or ``ceil(n w_i)`` times, and the result is sorted by
    particle index.

    Parameters
    ----------
    weights
        ``(N,)`` non-negative weights (need not sum to 1).
    rng
        Draws the single offset.
    n
        Number of draws; defaults to ``N``.

    Returns
    -------
    numpy.ndarray
        ``(n,)`` int64 indices into the particles.
    """
    w = _normalized(weights)
    n = w.size if n is None else int(n)
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    cum = np.cumsum(w)
    cum[-1] = 1.0
    comb = (rng.random() + np.arange(n, dtype=np.float64)) / n
    idx = np.searchsorted(cum, comb, side="right")
    return np.minimum(idx, w.size - 1).astype(np.int64, copy=False)
