"""Visual vocabularies: k-means cluster centres of local descriptors.

Trained with scikit-learn's MiniBatchKMeans (random initial centres). Binary descriptors (ORB) are
unpacked to 0/1 floats first, so every vocabulary is a float32 matrix of
centres and assignment is a nearest-centre search in Euclidean distance
(for 0/1 vectors that is the Hamming distance to the rounded centre, up to
the centres' fractional parts).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_bytes


def as_float_descriptors(desc: np.ndarray, binary: bool) -> np.ndarray:
    """``(N, D)`` descriptors as float32; binary ones unpacked to ``(N, 8 * D)`` bits."""
    d = np.asarray(desc)
    if binary:
        return np.unpackbits(d.astype(np.uint8, copy=False), axis=1).astype(np.float32)
    return np.ascontiguousarray(d, dtype=np.float32)


def nearest_centres(x: np.ndarray, centres: np.ndarray, centre_sq: np.ndarray | None = None, chunk: int = 4096):
    """Index ``(N,)`` and squared distance ``(N,)`` of the nearest row of ``centres`` ``(K, D)`` to each row of ``x``.

    Chunked matrix products: ``|x|^2 - 2 x.c + |c|^2``.
    """
    if centre_sq is None:
        centre_sq = np.einsum("kd,kd->k", centres, centres)
    n = x.shape[0]
    idx = np.empty(n, dtype=np.int64)
    dist = np.empty(n, dtype=np.float32)
    for s in range(0, n, chunk):
        xs = x[s : s + chunk]
        d = centre_sq[None, :] - 2.0 * (xs @ centres.T)
        j = np.argmin(d, axis=1)
        idx[s : s + chunk] = j
        dist[s : s + chunk] = np.maximum(d[np.arange(len(j)), j] + np.einsum("nd,nd->n", xs, xs), 0.0)
    return idx, dist


@dataclass(frozen=True, eq=False)
class Vocabulary:
    """``k`` visual words: cluster centres ``(k, D)`` float32 of (unpacked) descriptors.

    ``binary`` tells whether it was trained on binary descriptors (which are
    unpacked before assignment).
    """

    centres: np.ndarray
    binary: bool

    def __post_init__(self) -> None:
        c = np.ascontiguousarray(self.centres, dtype=np.float32)
        if c.ndim != 2 or c.shape[0] < 1:
            raise ConfigError(f"vocabulary centres must be (k, D) with k >= 1, got shape {c.shape}")
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "_sq", np.einsum("kd,kd->k", c, c))

    @property
    def size(self) -> int:
        """Number of words ``k``."""
        return int(self.centres.shape[0])

    @property
    def dim(self) -> int:
        """Dimension ``D`` of the (unpacked) descriptors."""
        return int(self.centres.shape[1])

    @classmethod
    def train(
        cls,
        descriptors: np.ndarray,
        k: int,
        rng: np.random.Generator,
        *,
        binary: bool = False,
        max_samples: int = 200_000,
        batch_size: int = 4096,
        max_iter: int = 20,
    ) -> Vocabulary:
        """Cluster ``descriptors`` ``(N, D)`` into ``k`` words.

        Parameters
        ----------
        descriptors
            Training descriptors (uint8 ORB bytes when ``binary``).
        k
            Number of words; at most ``N``.
        rng
            Picks the subsample and seeds k-means.
        binary
            Descriptors are packed bits (ORB).
        max_samples
            Larger sets are subsampled to this many rows.
        """
        from sklearn.cluster import MiniBatchKMeans

        x = as_float_descriptors(descriptors, binary)
        if x.ndim != 2 or x.shape[0] < 1:
            raise ConfigError(f"need (N, D) training descriptors, got shape {x.shape}")
        k = int(k)
        if not 1 <= k <= x.shape[0]:
            raise ConfigError(f"vocabulary size must be in [1, {x.shape[0]}] (the number of descriptors), got {k}")
        if x.shape[0] > max_samples:
            x = x[np.sort(rng.choice(x.shape[0], max_samples, replace=False))]
        # Random initial centres: k-means++ seeding costs more than the clustering itself for
        # vocabularies of hundreds of words, and the mini-batch updates move the centres anyway.
        km = MiniBatchKMeans(
            n_clusters=k,
            init="random",
            batch_size=int(batch_size),
            max_iter=int(max_iter),
            n_init=1,
            random_state=int(rng.integers(0, 2**31 - 1)),
        )
        km.fit(x)
        return cls(km.cluster_centers_.astype(np.float32), binary)

    def assign(self, descriptors: np.ndarray) -> np.ndarray:
        """Word index ``(N,)`` int64 of each descriptor ``(N, D)`` (packed bytes for a binary vocabulary)."""
        x = as_float_descriptors(descriptors, self.binary)
        if x.shape[0] == 0:
            return np.zeros(0, dtype=np.int64)
        if x.shape[1] != self.dim:
            raise ConfigError(f"descriptors have dimension {x.shape[1]}, the vocabulary {self.dim}")
        return nearest_centres(x, self.centres, self._sq)[0]

    def save(self, path: str | Path) -> None:
        """Write to a ``.npz`` file (atomically)."""
        buf = io.BytesIO()
        np.savez(buf, centres=self.centres, binary=np.array(self.binary))
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> Vocabulary:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path) as z:
                return cls(z["centres"], bool(z["binary"]))
        except (OSError, KeyError, ValueError) as err:
            raise MapFormatError(f"{path}: not a vocabulary file ({err})") from None
