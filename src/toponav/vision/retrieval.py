"""Image databases of global descriptors: add frames, query the top k with scores, save and load.

:class:`VectorDatabase` holds one dense vector per frame and scores a query
against all of them with one float32 matrix product (cosine similarity of
L2-normalised vectors, or negative squared Euclidean distance). A flat scan of
10 000 frames x 256 dimensions takes about a millisecond, well inside the
budget of a query, so no approximate index is used. The bag-of-words
database with its inverted index is :class:`toponav.vision.bow.BowDatabase`.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_bytes

METRICS = ("cosine", "l2")


@dataclass(frozen=True)
class QueryResult:
    """The best frames of a query, best first.

    ``ids`` ``(k,)`` int64 and ``scores`` ``(k,)`` float32 (higher is better).
    """

    ids: np.ndarray
    scores: np.ndarray

    @property
    def best(self) -> int:
        """Id of the best frame."""
        return int(self.ids[0])

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def top_k(scores: np.ndarray, k: int) -> QueryResult:
    """The ``k`` highest of ``scores`` ``(N,)``, best first (ties: lower id first)."""
    s = np.asarray(scores)
    n = s.shape[0]
    k = max(0, min(int(k), n))
    if k == 0:
        return QueryResult(np.zeros(0, np.int64), np.zeros(0, np.float32))
    if k < n:
        part = np.argpartition(-s, k - 1)[:k]
    else:
        part = np.arange(n)
    order = np.lexsort((part, -s[part]))
    ids = part[order].astype(np.int64)
    return QueryResult(ids, s[ids].astype(np.float32))


def l2_normalise(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """``x`` divided by its L2 norm along ``axis`` (zero vectors stay zero), float32."""
    x = np.asarray(x, dtype=np.float32)
    n = np.linalg.norm(x, axis=axis, keepdims=True)
    return x / np.maximum(n, 1e-12)


class VectorDatabase:
    """Dense global descriptors, one per frame; flat-scan queries.

    Parameters
    ----------
    dim
        Descriptor dimension.
    metric
        ``"cosine"``: vectors are L2-normalised on add and query, score =
        cosine similarity; ``"l2"``: score = minus the squared Euclidean distance.
    """

    def __init__(self, dim: int, metric: str = "cosine") -> None:
        if int(dim) < 1:
            raise ConfigError(f"dim must be >= 1, got {dim!r}")
        if metric not in METRICS:
            raise ConfigError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
        self.dim = int(dim)
        self.metric = metric
        self._data = np.zeros((16, self.dim), dtype=np.float32)
        self._sq = np.zeros(16, dtype=np.float32)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def vectors(self) -> np.ndarray:
        """``(N, dim)`` float32 view of the stored vectors."""
        return self._data[: self._n]

    def _prep(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != self.dim:
            raise ConfigError(f"expected vectors of dimension {self.dim}, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ConfigError("descriptor vectors must be finite")
        return l2_normalise(x) if self.metric == "cosine" else x

    def add_many(self, vectors) -> np.ndarray:
        """Add ``(M, dim)`` vectors; returns their ids ``(M,)``."""
        x = self._prep(vectors)
        m = x.shape[0]
        need = self._n + m
        if need > self._data.shape[0]:
            cap = max(need, 2 * self._data.shape[0])
            data = np.zeros((cap, self.dim), dtype=np.float32)
            data[: self._n] = self._data[: self._n]
            sq = np.zeros(cap, dtype=np.float32)
            sq[: self._n] = self._sq[: self._n]
            self._data, self._sq = data, sq
        self._data[self._n : need] = x
        self._sq[self._n : need] = np.einsum("nd,nd->n", x, x)
        ids = np.arange(self._n, need, dtype=np.int64)
        self._n = need
        return ids

    def add(self, vector) -> int:
        """Add one ``(dim,)`` vector; returns its id."""
        return int(self.add_many(vector)[0])

    def scores(self, vector) -> np.ndarray:
        """``(N,)`` score of every stored frame for one query vector."""
        q = self._prep(vector)[0]
        dots = self.vectors @ q
        if self.metric == "cosine":
            return dots
        return 2.0 * dots - self._sq[: self._n] - float(q @ q)

    def query(self, vector, k: int = 5) -> QueryResult:
        """Top ``k`` frames for one query vector ``(dim,)``."""
        if self._n == 0:
            raise ConfigError("query on an empty database")
        return top_k(self.scores(vector), k)

    def save(self, path: str | Path) -> None:
        """Write to a ``.npz`` file (atomically)."""
        buf = io.BytesIO()
        np.savez(buf, kind=np.array("vector"), metric=np.array(self.metric), vectors=self.vectors)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> VectorDatabase:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path) as z:
                if str(z["kind"]) != "vector":
                    raise ValueError("not a vector database")
                vectors, metric = z["vectors"], str(z["metric"])
        except (OSError, KeyError, ValueError) as err:
            raise MapFormatError(f"{path}: not a vector database file ({err})") from None
        db = cls(vectors.shape[1], metric)
        if len(vectors):
            db._data = np.zeros((len(vectors), db.dim), dtype=np.float32)
            db._sq = np.zeros(len(vectors), dtype=np.float32)
            db._data[:] = vectors
            db._sq[:] = np.einsum("nd,nd->n", vectors, vectors)
            db._n = len(vectors)
        return db


def top1_accuracy(query_xy: np.ndarray, retrieved_xy: np.ndarray, radius: float = 1.0) -> float:
    """Share of queries whose retrieved frame lies within ``radius`` [m]; both ``(Q, 2)``."""
    q = np.asarray(query_xy, dtype=np.float64)[:, :2]
    r = np.asarray(retrieved_xy, dtype=np.float64)[:, :2]
    if len(q) == 0:
        raise ConfigError("no queries")
    return float(np.mean(np.hypot(*(q - r).T) <= radius))
