"""VLAD: vectors of locally aggregated descriptors (Jegou et al.), with PCA whitening.

Each descriptor adds its residual to its nearest visual word's slot; the
``k x D`` result is intra-normalised (each slot to unit L2 norm),
power-normalised (signed square root) and L2-normalised. PCA whitening
(:class:`PcaWhitening`), fitted on a set of VLAD vectors, projects to fewer
dimensions and flattens the spectrum, which weakens the bursty directions
that dominate raw VLAD similarity.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_bytes
from toponav.vision.retrieval import l2_normalise
from toponav.vision.vocabulary import Vocabulary, as_float_descriptors, nearest_centres


def vlad(descriptors: np.ndarray, vocabulary: Vocabulary) -> np.ndarray:
    """The VLAD vector ``(k * D,)`` float32 of one frame's descriptors ``(n, D)``; zeros for no descriptor."""
    k, d = vocabulary.size, vocabulary.dim
    x = as_float_descriptors(descriptors, vocabulary.binary)
    out = np.zeros((k, d), dtype=np.float32)
    if x.shape[0] == 0:
        return out.ravel()
    if x.shape[1] != d:
        raise ConfigError(f"descriptors have dimension {x.shape[1]}, the vocabulary {d}")
    idx, _ = nearest_centres(x, vocabulary.centres)
    np.add.at(out, idx, x - vocabulary.centres[idx])
    out = l2_normalise(out, axis=1)
    out = np.sign(out) * np.sqrt(np.abs(out))
    return l2_normalise(out.ravel())


@dataclass(frozen=True, eq=False)
class PcaWhitening:
    """A PCA projection with whitening: ``y = normalise(((x - mean) @ components.T) / scale)``.

    ``mean`` ``(D,)``, ``components`` ``(d, D)``, ``scale`` ``(d,)`` (the
    singular values raised to ``power``; ``power = 1`` is full whitening,
    0 none).
    """

    mean: np.ndarray
    components: np.ndarray
    scale: np.ndarray

    @property
    def dim(self) -> int:
        """Output dimension."""
        return int(self.components.shape[0])

    @classmethod
    def fit(cls, x: np.ndarray, dim: int, *, power: float = 0.5) -> PcaWhitening:
        """Fit on ``(N, D)`` vectors; ``dim`` is capped at ``min(N - 1, D)``."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] < 2:
            raise ConfigError(f"PCA needs at least two (N, D) vectors, got shape {x.shape}")
        dim = int(min(dim, x.shape[0] - 1, x.shape[1]))
        if dim < 1:
            raise ConfigError("PCA dimension must be >= 1")
        mean = x.mean(axis=0)
        _, s, vt = np.linalg.svd(x - mean, full_matrices=False)
        sv = s[:dim] / np.sqrt(x.shape[0] - 1)
        scale = np.maximum(sv, sv[0] * 1e-6) ** float(power)
        return cls(mean.astype(np.float32), vt[:dim].astype(np.float32), scale.astype(np.float32))

    def transform(self, x: np.ndarray) -> np.ndarray:
        """``(N, D)`` or ``(D,)`` -> whitened, L2-normalised ``(N, dim)`` or ``(dim,)`` float32."""
        a = np.asarray(x, dtype=np.float32)
        y = ((a - self.mean) @ self.components.T) / self.scale
        return l2_normalise(y)


class VladEncoder:
    """Frame descriptors -> (whitened) VLAD vector.

    Parameters
    ----------
    vocabulary
        The (small, e.g. 32 - 64 words) vocabulary.
    pca
        Optional whitening applied after VLAD.
    """

    def __init__(self, vocabulary: Vocabulary, pca: PcaWhitening | None = None) -> None:
        self.vocabulary = vocabulary
        self.pca = pca

    @property
    def dim(self) -> int:
        """Output dimension."""
        return self.pca.dim if self.pca is not None else self.vocabulary.size * self.vocabulary.dim

    def raw(self, descriptors: np.ndarray) -> np.ndarray:
        """Unwhitened VLAD ``(k * D,)``."""
        return vlad(descriptors, self.vocabulary)

    def __call__(self, descriptors: np.ndarray) -> np.ndarray:
        v = self.raw(descriptors)
        return self.pca.transform(v) if self.pca is not None else v

    def fit_pca(self, frames: list[np.ndarray], dim: int = 256, power: float = 0.5) -> VladEncoder:
        """A copy whose whitening is fitted on the VLADs of ``frames`` (a list of ``(n, D)`` descriptor arrays)."""
        x = np.stack([self.raw(f) for f in frames])
        return VladEncoder(self.vocabulary, PcaWhitening.fit(x, dim, power=power))

    def save(self, path: str | Path) -> None:
        """Write vocabulary and whitening to a ``.npz`` file (atomically)."""
        buf = io.BytesIO()
        extra = {}
        if self.pca is not None:
            extra = {"mean": self.pca.mean, "components": self.pca.components, "scale": self.pca.scale}
        np.savez(buf, centres=self.vocabulary.centres, binary=np.array(self.vocabulary.binary), **extra)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> VladEncoder:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path) as z:
                voc = Vocabulary(z["centres"], bool(z["binary"]))
                pca = PcaWhitening(z["mean"], z["components"], z["scale"]) if "mean" in z else None
        except (OSError, KeyError, ValueError) as err:
            raise MapFormatError(f"{path}: not a VLAD encoder file ({err})") from None
        return cls(voc, pca)
