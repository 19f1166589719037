"""Coarse-to-fine retrieval: a global-descriptor shortlist, re-ranked by geometrically verified matches.

The image-MCL paper retrieves in two stages: a global descriptor of each
image finds the ``N`` most similar database images (coarse), then local
features of the query and of each candidate are matched and the candidates
re-ranked by the matches that agree (fine). Here the coarse stage is whitened
VLAD (:mod:`toponav.vision.vlad`, a flat cosine scan of a
:class:`~toponav.vision.retrieval.VectorDatabase`) and the fine stage matches
SIFT features one-to-one with the ratio test (:func:`~toponav.vision.features.match`)
and counts the inliers of a 2D similarity fitted by the 2-point RANSAC
(:func:`~toponav.vision.geometry.ransac_similarity`). The paper's networks
(VGG16 sum pooling, Faster R-CNN regions) are replaced by these classical
stages; the structure, shortlist then spatial re-ranking, is the paper's.

A candidate's **similarity** is ``n / (n + half_inliers)`` for ``n``
verified matches: 0 without support, 0.5 at ``half_inliers`` (8) inliers,
0.8 at 32 (the paper's "reached" threshold), approaching 1. Candidates with
fewer than ``ransac.min_inliers`` inliers score 0. Ties keep the coarse order.

:class:`ImageDatabase` holds the encoder, the global vectors and every
image's local features, and saves them to one ``.npz`` file.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_bytes
from toponav.vision.features import Features, match
from toponav.vision.geometry import RansacConfig, ransac_similarity
from toponav.vision.retrieval import QueryResult, VectorDatabase, top_k
from toponav.vision.vlad import PcaWhitening, VladEncoder
from toponav.vision.vocabulary import Vocabulary

_BLAS: list = []


def one_blas_thread():
    """A context in which BLAS runs on one thread: the products here are small (a few hundred rows), and
    a multi-threaded BLAS spends ten times longer waking its threads than multiplying, more so on a loaded
    machine. Costs a few microseconds (one cached ``threadpoolctl`` controller)."""
    if not _BLAS:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS.append(ThreadpoolController())
        except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
            _BLAS.append(None)
    c = _BLAS[0]
    return contextlib.nullcontext() if c is None else c.limit(limits=1, user_api="blas")


_FEATURE_ARRAYS = ("xy", "size", "angle", "response", "octave", "descriptors", "bearing", "elevation", "angular_size")


@dataclass(frozen=True)
class CoarseToFineConfig:
    """Settings of the two retrieval stages.

    Parameters
    ----------
    shortlist
        Candidates ``N`` of the coarse stage that the fine stage verifies.
    ratio
        Lowe's ratio of the local matches.
    ransac
        The 2-point RANSAC (inlier threshold [px], hypotheses, least support).
    half_inliers
        Verified matches at which the similarity is 0.5.
    """

    shortlist: int = 10
    ratio: float = 0.8
    ransac: RansacConfig = field(default_factory=lambda: RansacConfig(threshold=3.0, iterations=100, min_inliers=6))
    half_inliers: float = 8.0

    def __post_init__(self) -> None:
        if int(self.shortlist) < 1:
            raise ConfigError(f"shortlist must be >= 1, got {self.shortlist!r}")
        if not 0.0 < self.ratio <= 1.0:
            raise ConfigError(f"ratio must be in (0, 1], got {self.ratio!r}")
        if not self.half_inliers > 0:
            raise ConfigError(f"half_inliers must be positive, got {self.half_inliers!r}")


def similarity_of(inliers: int | np.ndarray, half_inliers: float) -> np.ndarray | float:
    """``n / (n + half_inliers)``: the similarity of ``n`` verified matches, in [0, 1)."""
    n = np.asarray(inliers, dtype=np.float64)
    out = n / (n + float(half_inliers))
    return float(out) if out.ndim == 0 else out


def verify_pair(a: Features, b: Features, rng: np.random.Generator, config: CoarseToFineConfig) -> tuple[int, float]:
    """``(n, dbearing)``: the matches between ``a`` and ``b`` that a 2D similarity explains (0 below
    ``ransac.min_inliers``), and the median bearing change [rad] of those inliers from ``a`` to ``b``
    (``b``'s bearing minus ``a``'s, which for far landmarks is ``a``'s heading minus ``b``'s; NaN without
    bearings or inliers)."""
    m = match(a, b, ratio=config.ratio, mutual=True)
    if len(m) < int(config.ransac.min_inliers):
        return 0, float("nan")
    pa, pb = m.points()
    sim = ransac_similarity(pa, pb, rng, config.ransac)
    if not sim.ok:
        return 0, float("nan")
    db = m.bearing_change()[sim.inliers]
    db = db[np.isfinite(db)]
    return sim.n_inliers, float(np.median(db)) if db.size else float("nan")


def verified_matches(a: Features, b: Features, rng: np.random.Generator, config: CoarseToFineConfig) -> int:
    """Matches between ``a`` and ``b`` that a 2D similarity explains (0 below ``ransac.min_inliers``)."""
    return verify_pair(a, b, rng, config)[0]


@dataclass(frozen=True)
class Retrieval:
    """A coarse-to-fine query's answer, best first: image ids, similarities, inlier counts and the
    bearing change [rad] of each (the query's heading minus the image's, for far landmarks; NaN unknown)."""

    ids: np.ndarray
    similarity: np.ndarray
    inliers: np.ndarray
    dheading: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])


class ImageDatabase:
    """Images for coarse-to-fine retrieval: a VLAD encoder, one global vector and the local features per image.

    Parameters
    ----------
    encoder
        Whitened VLAD encoder (trained on the database's own descriptors by :meth:`train`).
    features
        Local features of every image, in id order.
    config
        Retrieval settings.
    vectors
        ``(N, dim)`` global vectors (computed from ``features`` when None).
    """

    def __init__(
        self,
        encoder: VladEncoder,
        features: Sequence[Features],
        config: CoarseToFineConfig | None = None,
        vectors: np.ndarray | None = None,
    ) -> None:
        if len(features) < 1:
            raise ConfigError("an image database needs at least one image")
        self.encoder = encoder
        self.features = list(features)
        self.config = config or CoarseToFineConfig()
        self.db = VectorDatabase(encoder.dim)
        v = np.stack([encoder(f.descriptors) for f in self.features]) if vectors is None else vectors
        self.db.add_many(v)

    @classmethod
    def train(
        cls,
        features: Sequence[Features],
        rng: np.random.Generator,
        *,
        words: int = 64,
        pca: int = 256,
        power: float = 0.5,
        config: CoarseToFineConfig | None = None,
    ) -> ImageDatabase:
        """Train the VLAD vocabulary and whitening on ``features`` and index them."""
        feats = [f for f in features if len(f)]
        if not feats:
            raise ConfigError("no local features to train a vocabulary on (all images are blank?)")
        desc = np.concatenate([f.descriptors for f in feats])
        voc = Vocabulary.train(desc, min(int(words), len(desc)), rng, binary=feats[0].binary)
        enc = VladEncoder(voc)
        if int(pca) > 0 and len(features) >= 3:
            enc = enc.fit_pca([f.descriptors for f in features], int(pca), power=power)
        return cls(enc, features, config)

    def __len__(self) -> int:
        return len(self.db)

    # -- retrieval ----------------------------------------------------------------------------
    def encode(self, query: Features) -> np.ndarray:
        """The query's global vector."""
        return self.encoder(query.descriptors)

    def coarse(self, query: Features, k: int | None = None, *, among: np.ndarray | None = None) -> QueryResult:
        """Top ``k`` (default ``shortlist``) images by global cosine similarity, optionally only ``among`` ids."""
        k = int(self.config.shortlist if k is None else k)
        s = self.db.scores(self.encode(query))
        if among is not None:
            ids = np.asarray(among, dtype=np.int64)
            r = top_k(s[ids], k)
            return QueryResult(ids[r.ids], r.scores)
        return top_k(s, k)

    def verify(self, query: Features, ids: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``(len(ids),)`` verified-match counts of the query against images ``ids``."""
        return np.array([verified_matches(query, self.features[int(i)], rng, self.config) for i in ids], np.int64)

    def retrieve(
        self, query: Features, k: int = 1, rng: np.random.Generator | None = None, *, among: np.ndarray | None = None
    ) -> Retrieval:
        """The best ``k`` images, re-ranked by verified matches, with their similarities and bearing changes.

        ``rng`` draws RANSAC's samples (a fixed generator when None, so a
        query is a pure function of its inputs).
        """
        if len(query) == 0:  # a blank view: nothing to verify, every similarity is 0
            short = self.coarse(query, k, among=among)
            z = np.zeros(len(short))
            return Retrieval(short.ids, z, z.astype(np.int64), np.full(len(short), np.nan))
        rng = rng if rng is not None else np.random.default_rng(0)
        with one_blas_thread():
            short = self.coarse(query, among=among)
            pairs = [verify_pair(query, self.features[int(i)], rng, self.config) for i in short.ids]
        n = np.array([p[0] for p in pairs], dtype=np.int64)
        # a far landmark in direction phi: bearing phi - theta_query in the query, phi - theta_image in the
        # image, so the bearing change query -> image is theta_query - theta_image
        dh = np.array([p[1] for p in pairs], dtype=np.float64)
        order = np.lexsort((np.arange(len(n)), -n))[: int(k)]  # most inliers first, then the coarse order
        sim = np.asarray(similarity_of(n[order], self.config.half_inliers), dtype=np.float64).reshape(-1)
        return Retrieval(short.ids[order], sim, n[order], dh[order])

    def query(
        self, query: Features, k: int = 1, rng: np.random.Generator | None = None, *, among: np.ndarray | None = None
    ) -> QueryResult:
        """The best ``k`` images, re-ranked by verified matches; ``scores`` are similarities in [0, 1)."""
        r = self.retrieve(query, k, rng, among=among)
        return QueryResult(r.ids, r.similarity.astype(np.float32))

    def similarity(self, query: Features, image_id: int, rng: np.random.Generator | None = None) -> float:
        """Similarity of the query to one database image."""
        rng = rng if rng is not None else np.random.default_rng(0)
        with one_blas_thread():
            n = verified_matches(query, self.features[int(image_id)], rng, self.config)
        return float(similarity_of(n, self.config.half_inliers))

    # -- files ----------------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write encoder, vectors and features to one ``.npz`` file (atomically)."""
        arrays: dict[str, np.ndarray] = {
            "kind": np.array("image-database"),
            "centres": self.encoder.vocabulary.centres,
            "binary": np.array(self.encoder.vocabulary.binary),
            "vectors": self.db.vectors,
            "counts": np.array([len(f) for f in self.features], dtype=np.int64),
            "feature_kind": np.array(self.features[0].kind),
            "config": np.array(
                [
                    self.config.shortlist,
                    self.config.ratio,
                    self.config.ransac.threshold,
                    self.config.ransac.iterations,
                    self.config.ransac.min_inliers,
                    self.config.half_inliers,
                ],
                dtype=np.float64,
            ),  # fmt: skip
        }
        if self.encoder.pca is not None:
            arrays.update(mean=self.encoder.pca.mean, components=self.encoder.pca.components,
                          scale=self.encoder.pca.scale)  # fmt: skip
        for name in _FEATURE_ARRAYS:
            arrays["f_" + name] = np.concatenate([getattr(f, name) for f in self.features])
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> ImageDatabase:
        """Read a file written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["kind"]) != "image-database":
                    raise ValueError("not an image database")
                voc = Vocabulary(z["centres"], bool(z["binary"]))
                pca = PcaWhitening(z["mean"], z["components"], z["scale"]) if "mean" in z else None
                vectors = z["vectors"]
                counts = z["counts"]
                kind = str(z["feature_kind"])
                c = z["config"]
                arrs = {name: z["f_" + name] for name in _FEATURE_ARRAYS}
        except (OSError, KeyError, ValueError, EOFError) as err:
            raise MapFormatError(f"{path}: not an image database file ({err})") from None
        if len(counts) != len(vectors) or int(counts.sum()) != len(arrs["xy"]) or len(counts) < 1:
            raise MapFormatError(f"{path}: image database arrays do not agree ({len(counts)} images)")
        ends = np.cumsum(counts)
        starts = ends - counts
        feats = [Features(**{k: v[s:e] for k, v in arrs.items()}, kind=kind) for s, e in zip(starts, ends)]
        cfg = CoarseToFineConfig(
            shortlist=int(c[0]),
            ratio=float(c[1]),
            ransac=RansacConfig(threshold=float(c[2]), iterations=int(c[3]), min_inliers=int(c[4])),
            half_inliers=float(c[5]),
        )
        enc = VladEncoder(voc, pca)
        if vectors.shape[1] != enc.dim:
            raise MapFormatError(f"{path}: vectors of dimension {vectors.shape[1]}, the encoder's is {enc.dim}")
        return cls(enc, feats, cfg, vectors=vectors)


__all__ = ["CoarseToFineConfig", "ImageDatabase", "Retrieval", "similarity_of", "verified_matches", "verify_pair"]
