"""numerics.spatial_grid: the pairs closer than a radius are exactly those a brute-force
search finds, for random clouds, flat layers, duplicates and a single cell."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stitchmesh.numerics.spatial_grid import pairs_within


def brute(P, r):
    i, j = np.triu_indices(len(P), 1)
    close = np.linalg.norm(P[i] - P[j], axis=1) < r
    return set(zip(i[close].tolist(), j[close].tolist()))


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2 ** 31), st.integers(2, 300), st.floats(0.05, 5.0),
       st.sampled_from([(10, 10, 10), (50, 50, 0.5), (1, 1, 1), (1000, 1, 1)]))
def test_pairs_match_brute_force(seed, n, radius, box):
    P = np.random.default_rng(seed).random((n, 3)) * box
    got = pairs_within(P, radius)
    assert (got[:, 0] < got[:, 1]).all()
    assert len(got) == len({tuple(p) for p in got.tolist()})       # no pair twice
    assert {tuple(p) for p in got.tolist()} == brute(P, radius)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2 ** 31), st.integers(2, 3000), st.floats(0.05, 2.0),
       st.integers(1, 10 ** 5))
def test_a_size_hint_gives_the_same_pairs_in_the_same_order(seed, n, radius, expected):
    """The one-pass search (``expected``, far too small or too large: chunks that overflow
    are searched again) returns exactly the two-pass result, order included."""
    rng = np.random.default_rng(seed)
    P = rng.random((n, 3)) * [4, 4, 0.3]
    group, along = rng.integers(0, 3, n), rng.random(n) * 10
    period = np.array([0.0, 10.0, 0.0])
    want = pairs_within(P, radius, group, along, period, 0.5)
    got = pairs_within(P, radius, group, along, period, 0.5, expected=expected)
    assert np.array_equal(got, want) and got.dtype == np.int64
    small = pairs_within(P, radius, group, along, period, 0.5, expected=expected,
                         dtype=np.int32)
    assert small.dtype == np.int32 and np.array_equal(small, want)


def test_duplicates_and_tiny_inputs():
    P = np.zeros((5, 3))
    assert len(pairs_within(P, 1.0)) == 10
    assert len(pairs_within(P[:1], 1.0)) == 0
    with pytest.raises(ValueError):
        pairs_within(np.array([[0, 0, 0], [np.nan, 0, 0]]), 1.0)
    with pytest.raises(ValueError):
        pairs_within(np.array([[0.0, 0, 0], [1e300, 1e300, 1e300]]), 1e-300)

