"""LaserScan.endpoints: the one rule every method turns a scan into end points by."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from toponav.core.errors import ConfigError
from toponav.core.se2 import transform_points
from toponav.core.types import LaserScan, subsample_beams


def _scan(r, T=(0.0, 0.0, 0.0), rmin=0.1, rmax=10.0):
    r = np.asarray(r, dtype=np.float64)
    return LaserScan(r, np.linspace(-1.0, 1.0, r.size), rmin, rmax, np.asarray(T, dtype=np.float64))


def test_a_return_is_finite_and_strictly_between_the_range_limits():
    # A reading clamped at range_min says only that something was nearer: not a return.
    s = _scan([0.1, 0.0999, np.nan, np.inf, 10.0, 9.999, 5.0, 0.1001])
    np.testing.assert_array_equal(s.valid(), [False, False, False, False, False, True, True, True])
    assert s.endpoints().shape == (3, 2)
    np.testing.assert_allclose(np.hypot(*s.endpoints().T), [9.999, 5.0, 0.1001])


def test_end_points_are_in_base_link():
    s = _scan([1.0, 2.0], T=(0.3, -0.1, 0.5))
    pl = np.stack([s.ranges * np.cos(s.angles), s.ranges * np.sin(s.angles)], -1)
    np.testing.assert_allclose(s.endpoints(), transform_points(s.T_base_laser, pl))
    np.testing.assert_allclose(s.endpoints(), s.points_base())


def test_subsampling_beams_or_returns():
    r = np.full(21, 10.0)  # no return ...
    r[[0, 3, 4, 5, 20]] = 2.0  # ... but on five beams
    s = _scan(r)
    # Every 5th beam (0, 5, 10, 15, 20), then the no-returns dropped: 0, 5, 20.
    np.testing.assert_array_equal(subsample_beams(21, 5), [0, 5, 10, 15, 20])
    assert s.endpoints(5).shape[0] == 3
    # Evenly among the returns: all five.
    assert s.endpoints(5, among="returns").shape[0] == 5
    assert s.endpoints(3, among="returns").shape[0] == 3
    # max_range: at most that far (inclusive).
    assert s.endpoints(max_range=2.0).shape[0] == 5 and s.endpoints(max_range=1.99).shape[0] == 0
    with pytest.raises(ConfigError):
        s.endpoints(among="some")
    with pytest.raises(ConfigError):
        s.endpoints(0)
    with pytest.raises(ValueError):
        LaserScan(np.ones(3), np.ones(4), 0.1, 5.0).endpoints()


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.one_of(st.floats(0.0, 12.0), st.just(np.nan), st.just(10.0), st.just(0.1)), min_size=0, max_size=60),
    st.integers(1, 40),
    st.sampled_from(["beams", "returns"]),
)
def test_end_points_are_returns_and_at_most_max_beams(ranges, max_beams, among):
    s = _scan(ranges)
    e = s.endpoints(max_beams, among=among)
    n_ret = int(s.valid().sum())
    assert e.shape[0] <= min(max_beams, n_ret)
    d = np.hypot(e[:, 0], e[:, 1])
    assert np.all((d > 0.1 - 1e-12) & (d < 10.0))
    if among == "returns":
        assert e.shape[0] == min(max_beams, n_ret)
    else:
        idx = subsample_beams(len(ranges), max_beams)
        assert e.shape[0] == int(s.valid()[idx].sum())
