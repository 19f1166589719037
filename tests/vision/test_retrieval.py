"""Vocabularies, bag of words, VLAD, Fourier signatures and the vector database."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.vision.bow import BowDatabase
from toponav.vision.fourier import FourierConfig, fourier_shift, fourier_signature, shift_to_rotation
from toponav.vision.retrieval import VectorDatabase, top1_accuracy, top_k
from toponav.vision.vlad import PcaWhitening, VladEncoder, vlad
from toponav.vision.vocabulary import Vocabulary


def _clusters(rng, k=8, d=16, n=40, spread=0.05):
    centres = rng.normal(size=(k, d)).astype(np.float32)
    labels = np.repeat(np.arange(k), n)
    x = centres[labels] + spread * rng.normal(size=(k * n, d)).astype(np.float32)
    return x, labels, centres


def test_top_k_orders_and_breaks_ties_by_id():
    r = top_k(np.array([0.1, 0.9, 0.5, 0.9, 0.2]), 3)
    assert r.ids.tolist() == [1, 3, 2] and r.best == 1
    assert np.allclose(r.scores, [0.9, 0.9, 0.5])
    assert len(top_k(np.array([1.0, 2.0]), 5)) == 2


def test_vector_database_cosine_and_l2(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 8))
    db = VectorDatabase(8)
    ids = db.add_many(x[:30])
    assert ids.tolist() == list(range(30))
    for v in x[30:]:
        db.add(v)
    assert len(db) == 50
    r = db.query(3.0 * x[17], k=4)  # cosine ignores the length
    assert r.best == 17 and r.scores[0] == pytest.approx(1.0, abs=1e-5)
    assert np.all(np.diff(r.scores) <= 0)
    l2 = VectorDatabase(8, metric="l2")
    l2.add_many(x)
    q = x[5] + 0.01
    brute = np.argmin(((x - q) ** 2).sum(axis=1))
    assert l2.query(q, 1).best == brute
    db.save(tmp_path / "db.npz")
    back = VectorDatabase.load(tmp_path / "db.npz")
    assert np.array_equal(back.query(x[3], 5).ids, db.query(x[3], 5).ids)
    with pytest.raises(ConfigError):
        db.add(np.zeros(7))
    with pytest.raises(ConfigError):
        VectorDatabase(8).query(x[0])
    (tmp_path / "bad.npz").write_bytes(b"nope")
    with pytest.raises(MapFormatError):
        VectorDatabase.load(tmp_path / "bad.npz")


def test_vocabulary_recovers_clusters(tmp_path):
    rng = np.random.default_rng(1)
    x, labels, _ = _clusters(rng)
    voc = Vocabulary.train(x, 16, np.random.default_rng(2))
    w = voc.assign(x)
    # every word holds descriptors of one true cluster only (so clusters never share a word)
    for word in np.unique(w):
        assert len(np.unique(labels[w == word])) == 1
    # assignment is the nearest centre
    d = ((x[:, None, :] - voc.centres[None]) ** 2).sum(axis=2)
    assert np.array_equal(w, np.argmin(d, axis=1))
    voc.save(tmp_path / "v.npz")
    assert np.array_equal(Vocabulary.load(tmp_path / "v.npz").assign(x), w)
    with pytest.raises(ConfigError):
        Vocabulary.train(x[:5], 8, rng)
    # binary descriptors are unpacked to bits
    bits = rng.integers(0, 256, size=(100, 32), dtype=np.uint8)
    bvoc = Vocabulary.train(bits, 4, rng, binary=True)
    assert bvoc.dim == 256 and bvoc.assign(bits).shape == (100,)


def test_bow_scores_match_a_dense_tf_idf_cosine(tmp_path):
    rng = np.random.default_rng(3)
    k = 50
    voc = Vocabulary(rng.normal(size=(k, 4)).astype(np.float32), False)
    db = BowDatabase(voc)
    frames = [rng.integers(0, k, rng.integers(5, 40)) for _ in range(30)]
    frames.append(np.arange(k))  # a frame with every word
    for f in frames:
        db.add_words(f)
    n = len(frames)
    tf = np.zeros((n, k))
    for i, f in enumerate(frames):
        np.add.at(tf[i], f, 1.0)
        tf[i] /= len(f)
    df = (tf > 0).sum(axis=0)
    idf = np.log(n / df)
    wts = tf * idf
    wts /= np.linalg.norm(wts, axis=1, keepdims=True)
    q = rng.integers(0, k, 25)
    qt = np.zeros(k)
    np.add.at(qt, q, 1.0)
    qt = qt / len(q) * idf
    qt /= np.linalg.norm(qt)
    dense = wts @ qt
    r = db.query_words(q, k=n)
    assert np.allclose(r.scores, dense[r.ids], atol=1e-5)
    assert r.ids[0] == np.argmax(dense)
    # a frame queried with its own words finds itself
    assert db.query_words(frames[4], 1).best == 4
    db.save(tmp_path / "bow.npz")
    back = BowDatabase.load(tmp_path / "bow.npz")
    assert np.allclose(back.query_words(q, n).scores, r.scores)
    with pytest.raises(ConfigError):
        db.add_words(np.array([k]))


def test_vlad_and_whitening():
    rng = np.random.default_rng(4)
    x, _, centres = _clusters(rng, k=4, d=8, n=10)
    voc = Vocabulary(centres, False)
    v = vlad(x, voc)
    assert v.shape == (32,) and np.linalg.norm(v) == pytest.approx(1.0, abs=1e-5)
    assert np.array_equal(vlad(x, voc), v)
    assert not np.any(vlad(np.zeros((0, 8), np.float32), voc))
    frames = [x[rng.choice(len(x), 15)] for _ in range(20)]
    enc = VladEncoder(voc).fit_pca(frames, dim=64)
    assert enc.dim == 19  # capped at N - 1
    y = enc(frames[0])
    assert y.shape == (19,) and np.linalg.norm(y) == pytest.approx(1.0, abs=1e-5)
    with pytest.raises(ConfigError):
        PcaWhitening.fit(np.zeros((1, 4)), 2)


def test_fourier_signature_is_rotation_and_gain_invariant(camera, corridor):
    img = camera.render(corridor)
    sig = fourier_signature(img)
    assert sig.shape == (FourierConfig().dim,)
    rolled = np.roll(img, 37, axis=1)
    assert np.allclose(fourier_signature(rolled), sig, atol=1e-4)
    darker = (img.astype(np.float32) * 0.6).astype(np.uint8)
    assert float(fourier_signature(darker) @ sig) > 0.995
    assert fourier_shift(img, rolled) == 37.0
    assert shift_to_rotation(128, 512) == pytest.approx(np.pi / 2)
    # a turned robot: the panorama shifts right
    turned = camera.render(corridor + [0.0, 0.0, 0.3])
    assert abs(fourier_shift(img, turned) - 0.3 / camera.model.rad_per_px) <= 2.0
    far = camera.render(corridor + [12.0, 0.0, 0.0])
    assert float(fourier_signature(far) @ sig) < float(fourier_signature(turned) @ sig)


def test_top1_accuracy():
    q = np.array([[0.0, 0.0], [5.0, 0.0], [9.0, 9.0]])
    r = np.array([[0.5, 0.5], [7.0, 0.0], [9.0, 10.0]])
    assert top1_accuracy(q, r, 1.0) == pytest.approx(2 / 3)
