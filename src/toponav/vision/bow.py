"""Bag of visual words with tf-idf weights and an inverted index.

A frame is the histogram of the words of its descriptors. Weights are
``tf * idf`` with ``tf = n_wd / n_d`` (word count over the frame's
descriptor count) and ``idf = log(N / N_w)`` (frames in the database over
frames containing the word); a query scores every frame by the cosine of
their weight vectors. The inverted index lists, per word, the frames that
contain it, so a query only touches the frames that share a word with it.
The idf changes as frames are added; the index is rebuilt lazily on the
first query after an add.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from numba import njit

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_bytes
from toponav.vision.retrieval import QueryResult, top_k
from toponav.vision.vocabulary import Vocabulary


@njit(cache=True, nogil=True)
def _score(indptr, frames, weights, q_words, q_weights, n_frames):
    s = np.zeros(n_frames, dtype=np.float32)
    for i in range(q_words.shape[0]):
        w = q_words[i]
        qw = q_weights[i]
        for p in range(indptr[w], indptr[w + 1]):
            s[frames[p]] += qw * weights[p]
    return s


def word_histogram(words: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct words ``(M,)`` int64 and their counts ``(M,)`` float32 in ``words``."""
    u, c = np.unique(np.asarray(words, dtype=np.int64), return_counts=True)
    if len(u) and (u[0] < 0 or u[-1] >= k):
        raise ConfigError(f"word ids must be in [0, {k}), got {u[0]}..{u[-1]}")
    return u, c.astype(np.float32)


class BowDatabase:
    """Frames as tf-idf weighted bags of words; cosine-similarity queries through an inverted index.

    Parameters
    ----------
    vocabulary
        The visual words.
    """

    def __init__(self, vocabulary: Vocabulary) -> None:
        self.vocabulary = vocabulary
        self._k = vocabulary.size
        self._words: list[np.ndarray] = []
        self._tf: list[np.ndarray] = []
        self._df = np.zeros(self._k, dtype=np.int64)
        self._index = None

    def __len__(self) -> int:
        return len(self._words)

    def add_words(self, words: np.ndarray) -> int:
        """Add a frame given by the word ids ``(n,)`` of its descriptors; returns its id."""
        u, c = word_histogram(words, self._k)
        tf = c / max(float(c.sum()), 1.0)
        self._words.append(u)
        self._tf.append(tf.astype(np.float32))
        self._df[u] += 1
        self._index = None
        return len(self._words) - 1

    def add(self, descriptors: np.ndarray) -> int:
        """Add a frame given by its descriptors ``(n, D)``; returns its id."""
        return self.add_words(self.vocabulary.assign(descriptors))

    def idf(self) -> np.ndarray:
        """``(k,)`` float32 inverse document frequency (0 for words in no frame)."""
        n = max(len(self._words), 1)
        with np.errstate(divide="ignore"):
            idf = np.where(self._df > 0, np.log(n / np.maximum(self._df, 1)), 0.0)
        return idf.astype(np.float32)

    def _build(self):
        idf = self.idf()
        n = len(self._words)
        lens = np.array([len(w) for w in self._words], dtype=np.int64)
        words = np.concatenate(self._words) if n else np.zeros(0, np.int64)
        frame = np.repeat(np.arange(n, dtype=np.int64), lens)
        wts = (np.concatenate(self._tf) if n else np.zeros(0, np.float32)) * idf[words]
        norms = np.sqrt(np.bincount(frame, weights=wts.astype(np.float64) ** 2, minlength=n))
        wts = wts / np.maximum(norms[frame], 1e-12).astype(np.float32)
        order = np.argsort(words, kind="stable")
        indptr = np.zeros(self._k + 1, dtype=np.int64)
        np.cumsum(np.bincount(words, minlength=self._k), out=indptr[1:])
        self._index = (indptr, frame[order].astype(np.int32), wts[order].astype(np.float32), idf)
        return self._index

    def scores_words(self, words: np.ndarray) -> np.ndarray:
        """``(N,)`` float32 cosine scores in [0, 1] of every frame for a query given by word ids."""
        if len(self) == 0:
            raise ConfigError("query on an empty database")
        indptr, frames, wts, idf = self._index if self._index is not None else self._build()
        u, c = word_histogram(words, self._k)
        q = (c / max(float(c.sum()), 1.0)) * idf[u]
        nq = float(np.sqrt(np.sum(q.astype(np.float64) ** 2)))
        q = (q / max(nq, 1e-12)).astype(np.float32)
        keep = q > 0.0  # words in every frame (idf 0) cannot change a score; skip their long postings
        return _score(indptr, frames, wts, u[keep], q[keep], len(self))

    def query_words(self, words: np.ndarray, k: int = 5) -> QueryResult:
        """Top ``k`` frames for a query given by word ids; scores are cosines in [0, 1]."""
        return top_k(self.scores_words(words), k)

    def query(self, descriptors: np.ndarray, k: int = 5) -> QueryResult:
        """Top ``k`` frames for a query frame's descriptors ``(n, D)``."""
        return self.query_words(self.vocabulary.assign(descriptors), k)

    def save(self, path: str | Path) -> None:
        """Write vocabulary and frames to one ``.npz`` file (atomically)."""
        lens = np.array([len(w) for w in self._words], dtype=np.int64)
        buf = io.BytesIO()
        np.savez(
            buf,
            kind=np.array("bow"),
            centres=self.vocabulary.centres,
            binary=np.array(self.vocabulary.binary),
            lens=lens,
            words=np.concatenate(self._words) if len(lens) else np.zeros(0, np.int64),
            tf=np.concatenate(self._tf) if len(lens) else np.zeros(0, np.float32),
        )
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> BowDatabase:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path) as z:
                if str(z["kind"]) != "bow":
                    raise ValueError("not a bag-of-words database")
                db = cls(Vocabulary(z["centres"], bool(z["binary"])))
                bounds = np.cumsum(np.r_[0, z["lens"]])
                words, tf = z["words"], z["tf"]
        except (OSError, KeyError, ValueError) as err:
            raise MapFormatError(f"{path}: not a bag-of-words database file ({err})") from None
        for a, b in zip(bounds[:-1], bounds[1:]):
            db._words.append(words[a:b].astype(np.int64))
            db._tf.append(tf[a:b].astype(np.float32))
            db._df[words[a:b]] += 1
        return db
