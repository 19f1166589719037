import numpy as np
import pytest

from toponav.localization.resampling import effective_sample_size, systematic_resample


def test_systematic_counts_are_proportional_to_weights():
    rng = np.random.default_rng(5)
    w = rng.random(200) ** 4
    w[::7] = 0.0
    n = 1000
    for seed in range(20):
        idx = systematic_resample(w, np.random.default_rng(seed), n=n)
        assert idx.shape == (n,) and idx.dtype == np.int64
        assert np.all(np.diff(idx) >= 0)  # the comb walks the particles in order
        counts = np.bincount(idx, minlength=w.size)
        expected = n * w / w.sum()
        # Low variance: every count is the floor or the ceiling of its expectation.
        assert np.all(counts >= np.floor(expected) - 1e-9)
        assert np.all(counts <= np.ceil(expected) + 1e-9)
        assert np.all(counts[::7] == 0)


def test_systematic_is_deterministic_for_a_seed():
    w = np.random.default_rng(0).random(500)
    a = systematic_resample(w, np.random.default_rng(11))
    b = systematic_resample(w, np.random.default_rng(11))
    c = systematic_resample(w, np.random.default_rng(12))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_systematic_degenerate_and_uniform_weights():
    w = np.zeros(10)
    w[3] = 2.0
    np.testing.assert_array_equal(systematic_resample(w, np.random.default_rng(0)), np.full(10, 3))
    np.testing.assert_array_equal(systematic_resample(np.ones(8), np.random.default_rng(0)), np.arange(8))
    with pytest.raises(ValueError):
        systematic_resample(np.zeros(4), np.random.default_rng(0))
    with pytest.raises(ValueError):
        systematic_resample(np.array([1.0, -1.0, 2.0]), np.random.default_rng(0))


def test_effective_sample_size():
    assert effective_sample_size(np.ones(100)) == pytest.approx(100.0)
    assert effective_sample_size(np.eye(1, 50).ravel()) == pytest.approx(1.0)
    assert effective_sample_size([1.0, 1.0, 0.0, 0.0]) == pytest.approx(2.0)
