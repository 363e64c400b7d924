"""The histogram features' bins: ``histogram_counts`` must be ``np.histogram``'s, value for value."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dews.features._common import histogram_counts, histogram_shares

finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=400, deadline=None)
@given(st.lists(finite, min_size=1, max_size=60), st.integers(1, 12))
def test_counts_equal_numpy_histogram(values, n_bins):
    v = np.array(values)
    np.testing.assert_array_equal(histogram_counts(v, n_bins), np.histogram(v, bins=n_bins)[0])


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(1e-9, 1e6), st.lists(st.integers(0, 10), min_size=1, max_size=40),
       st.lists(st.integers(-2, 2), max_size=40))
def test_values_on_and_next_to_the_bin_edges(lo, width, picks, nudges):
    """Values exactly on numpy's edges, and one ulp either side, where a division-based bin is off."""
    edges = np.linspace(lo, lo + width, 11)
    v = edges[np.array(picks)]
    for i, k in enumerate(nudges[: v.size]):
        v[i] = v[i] if k == 0 else np.nextafter(v[i], np.inf if k > 0 else -np.inf)
    try:
        expected = np.histogram(v, bins=10)[0]
    except ValueError:  # a range of a few ulps ("Too many bins for data range"): equal values
        expected = np.histogram(np.full(v.size, v.min()), bins=10)[0]
    np.testing.assert_array_equal(histogram_counts(v, 10), expected)


def test_constant_values_fall_in_the_middle_bin_as_numpy_puts_them():
    v = np.full(7, 3.25)
    assert histogram_counts(v, 10).tolist() == np.histogram(v, bins=10)[0].tolist() == [0] * 5 + [7] + [0] * 4


def test_shares_are_nan_without_finite_values_and_ignore_nan():
    assert all(np.isnan(x) for x in histogram_shares(np.array([np.nan]), "h_b").values())
    shares = histogram_shares(np.array([0.0, np.nan, 1.0, 1.0]), "h_b")
    assert shares["h_b0"] == 1 / 3 and shares["h_b9"] == 2 / 3 and sum(shares.values()) == 1


def test_a_range_of_a_few_ulps_counts_as_equal_values_where_numpy_refuses():
    # speeds a few ulps apart (STATE's generated flights met them): numpy raises, the table's
    # extraction must not
    v = np.array([1.0, np.nextafter(1.0, 2.0), np.nextafter(np.nextafter(1.0, 2.0), 2.0)])
    with pytest.raises(ValueError, match="Too many bins"):
        np.histogram(v, bins=10)
    assert histogram_counts(v, 10).tolist() == [0] * 5 + [3] + [0] * 4
