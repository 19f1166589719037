"""Randomness is always passed in; these helpers make seeded generators."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def make_rng(seed: int | Sequence[int] | np.random.SeedSequence | None) -> np.random.Generator:
    """A PCG64 generator from an int, a sequence of ints or a ``SeedSequence``."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def spawn_rngs(seed: int | Sequence[int], n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from one seed.

    The streams are stable: the same seed always yields the same ``n`` streams,
    so the simulator's noise and a navigator's sampling never share state.
    """
    ss = np.random.SeedSequence(seed)
    return [np.random.default_rng(child) for child in ss.spawn(n)]
