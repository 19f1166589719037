"""Place-recognition accuracy of the global descriptors, like the image-MCL paper's Table I.

Reference frames (one drive) go into a database per descriptor; every query
frame (another drive of the same route) retrieves its best match, which is
correct when it lies within ``radius`` of the query's true position. The
vocabularies and the VLAD whitening are trained on the reference frames only.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from toponav.core.errors import ConfigError
from toponav.vision.bow import BowDatabase
from toponav.vision.coarse_to_fine import CoarseToFineConfig, ImageDatabase
from toponav.vision.features import FeatureConfig, FeatureExtractor, Features
from toponav.vision.fourier import FourierConfig, fourier_signature
from toponav.vision.retrieval import VectorDatabase, top1_accuracy
from toponav.vision.vlad import VladEncoder
from toponav.vision.vocabulary import Vocabulary

DESCRIPTORS = ("bow", "fourier", "vlad", "c2f")
"""Global descriptors, and ``c2f``: the VLAD shortlist re-ranked by verified matches
(:mod:`toponav.vision.coarse_to_fine`)."""


@dataclass(frozen=True)
class RetrievalConfig:
    """Settings of :func:`evaluate_retrieval`.

    Parameters
    ----------
    features
        Local features for BoW and VLAD.
    bow_words
        Vocabulary size of the bag of words (capped by the training descriptors).
    vlad_words
        Vocabulary size of VLAD.
    vlad_pca
        Whitened VLAD dimension (capped by the number of reference frames - 1); 0: no whitening.
    vlad_power
        Whitening power (1 full, 0.5 square root of the spectrum).
    fourier
        Fourier signature settings.
    radius
        A retrieval is correct within this distance [m].
    c2f
        The coarse-to-fine stages (its shortlist comes from VLAD with ``vlad_words`` and ``vlad_pca``).
    """

    features: FeatureConfig = field(default_factory=FeatureConfig)
    bow_words: int = 1000
    vlad_words: int = 64
    vlad_pca: int = 256
    vlad_power: float = 0.5
    fourier: FourierConfig = field(default_factory=FourierConfig)
    radius: float = 1.0
    c2f: CoarseToFineConfig = field(default_factory=CoarseToFineConfig)

    def __post_init__(self) -> None:
        if int(self.bow_words) < 2 or int(self.vlad_words) < 1 or int(self.vlad_pca) < 0:
            raise ConfigError("bow_words must be >= 2, vlad_words >= 1, vlad_pca >= 0")
        if not self.radius > 0:
            raise ConfigError(f"radius must be positive, got {self.radius!r}")


@dataclass(frozen=True, eq=False)
class QuerySet:
    """One drive's query frames: a name, RGB frames, true positions ``(N, 2)`` [m], optional local features."""

    name: str
    images: Sequence[np.ndarray]
    xy: np.ndarray
    features: list[Features] | None = None


@dataclass(frozen=True)
class RetrievalResult:
    """One descriptor on one query drive: top-1 accuracy, mean database query time [ms], mean encoding time [ms].

    ``retrieved`` ``(n_queries,)``: the best reference frame of each query.
    """

    query: str
    descriptor: str
    top1_accuracy: float
    query_ms: float
    encode_ms: float
    n_reference: int
    n_queries: int
    retrieved: np.ndarray

    def as_dict(self) -> dict:
        return {
            "query": self.query,
            "descriptor": self.descriptor,
            "top1_accuracy": round(self.top1_accuracy, 4),
            "query_ms": round(self.query_ms, 4),
            "encode_ms": round(self.encode_ms, 4),
            "n_reference": self.n_reference,
            "n_queries": self.n_queries,
        }


def _timed(fn, items):
    if items:
        fn(items[0])  # warm-up: compile and cache before timing
    out, t = [], 0.0
    for it in items:
        t0 = time.perf_counter()
        out.append(fn(it))
        t += time.perf_counter() - t0
    return out, 1000.0 * t / max(len(items), 1)


def evaluate_retrieval(
    ref_images: Sequence[np.ndarray],
    ref_xy: np.ndarray,
    queries: Sequence[QuerySet],
    rng: np.random.Generator,
    *,
    camera=None,
    config: RetrievalConfig | None = None,
    descriptors: Sequence[str] = DESCRIPTORS,
    ref_features: list[Features] | None = None,
) -> list[RetrievalResult]:
    """Top-1 retrieval accuracy of each descriptor for each query drive against the reference frames.

    Parameters
    ----------
    ref_images
        RGB uint8 reference frames.
    ref_xy
        ``(N, 2)`` true positions [m] of the reference frames (world frame).
    queries
        The query drives.
    rng
        Seeds the vocabularies (trained once, on the reference frames).
    camera
        Camera model of the frames (features then carry bearings; a
        wrapping panorama is padded before detection).
    config
        Feature and descriptor settings.
    descriptors
        Which of ``bow``, ``fourier``, ``vlad``, ``c2f`` to evaluate.
    ref_features
        Precomputed local features of the reference frames.
    """
    c = config or RetrievalConfig()
    unknown = [d for d in descriptors if d not in DESCRIPTORS]
    if unknown:
        raise ConfigError(f"unknown descriptor(s) {', '.join(unknown)}; known: {', '.join(DESCRIPTORS)}")
    if len(ref_images) < 2 or not queries or any(len(q.images) < 1 for q in queries):
        raise ConfigError("need at least two reference frames and one query frame per query drive")
    ref_xy = np.asarray(ref_xy, dtype=np.float64)[:, :2]
    need_local = any(d in ("bow", "vlad", "c2f") for d in descriptors)
    fx = FeatureExtractor(c.features, camera)
    if need_local:
        ref_f = ref_features if ref_features is not None else [fx(im) for im in ref_images]
        binary = c.features.kind == "orb"
        all_desc = np.concatenate([f.descriptors for f in ref_f if len(f)])

    # one database and encoder per descriptor, from the reference frames only
    models = {}
    for name in descriptors:
        if name == "bow":
            voc = Vocabulary.train(all_desc, min(int(c.bow_words), len(all_desc)), rng, binary=binary)
            db = BowDatabase(voc)
            for f in ref_f:
                db.add(f.descriptors)
            models[name] = (lambda f, voc=voc: voc.assign(f.descriptors), lambda w, db=db: db.query_words(w, 1))
        elif name == "vlad":
            voc = Vocabulary.train(all_desc, min(int(c.vlad_words), len(all_desc)), rng, binary=binary)
            enc = VladEncoder(voc)
            if int(c.vlad_pca) > 0:
                enc = enc.fit_pca([f.descriptors for f in ref_f], int(c.vlad_pca), power=c.vlad_power)
            db = VectorDatabase(enc.dim)
            db.add_many(np.stack([enc(f.descriptors) for f in ref_f]))
            models[name] = (lambda f, enc=enc: enc(f.descriptors), lambda v, db=db: db.query(v, 1))
        elif name == "c2f":
            idb = ImageDatabase.train(ref_f, rng, words=int(c.vlad_words), pca=int(c.vlad_pca), power=c.vlad_power,
                                      config=c.c2f)  # fmt: skip
            fine_rng = np.random.default_rng(rng.integers(2**63))
            models[name] = (lambda f: f, lambda f, idb=idb, r=fine_rng: idb.query(f, 1, r))
        else:
            db = VectorDatabase(c.fourier.dim)
            db.add_many(np.stack([fourier_signature(im, c.fourier) for im in ref_images]))
            models[name] = (lambda im: fourier_signature(im, c.fourier), lambda v, db=db: db.query(v, 1))

    results: list[RetrievalResult] = []
    for qs in queries:
        q_xy = np.asarray(qs.xy, dtype=np.float64)[:, :2]
        q_f = None
        if need_local:
            q_f = qs.features if qs.features is not None else [fx(im) for im in qs.images]
        for name in descriptors:
            encode, query = models[name]
            items = list(qs.images) if name == "fourier" else q_f
            codes, e_ms = _timed(encode, items)
            res, q_ms = _timed(query, codes)
            retrieved = np.array([r.best for r in res], dtype=np.int64)
            acc = top1_accuracy(q_xy, ref_xy[retrieved], c.radius)
            results.append(RetrievalResult(qs.name, name, acc, q_ms, e_ms, len(ref_images), len(qs.images), retrieved))
    return results
