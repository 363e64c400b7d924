"""Shared helpers of the feature modules."""

from __future__ import annotations

import numpy as np

from ..config import CONFIG

NAN = float("nan")


def histogram_counts(values: np.ndarray, n_bins: int = CONFIG.n_bins) -> np.ndarray:
    """``np.histogram(values, bins=n_bins)[0]`` for finite, non-empty ``values``, 3x cheaper.

    The same bins: ``np.linspace`` over the values' range (widened by 0.5 each side when all
    are equal, or equal but for a few ulps, where numpy raises instead),
    ``edges[i] <= x < edges[i+1]``, the last bin closed. ``np.histogram`` derives
    the bin from a division and then corrects it against these edges; placing each value by
    ``searchsorted`` on the edges gives that corrected bin directly. The streaming assessor
    recomputes three of these per point.
    """
    lo, hi = values.min(), values.max()
    edges = np.linspace(lo, hi, n_bins + 1)
    if lo == hi or not (edges[:-1] < edges[1:]).all():
        # equal values, or a range of a few ulps that numpy refuses ("Too many bins for data
        # range") and that would stop a whole table's extraction: both counted as equal values
        edges = np.linspace(lo - 0.5, lo + 0.5, n_bins + 1)
    index = np.minimum(np.searchsorted(edges, values, side="right") - 1, n_bins - 1)
    return np.bincount(index, minlength=n_bins)


def histogram_shares(values: np.ndarray, prefix: str, n_bins: int = CONFIG.n_bins, start: int = 0,
                     edges: np.ndarray | None = None) -> dict[str, float]:
    """Share of values per bin (``{prefix}{k}``); bins span the values' own range unless
    ``edges`` are given, as in the real table. No values -> NaN shares (never zeros)."""
    names = [f"{prefix}{k}" for k in range(start, start + n_bins)]
    v = values[np.isfinite(values)]
    if v.size == 0:
        return dict.fromkeys(names, NAN)
    counts = histogram_counts(v, n_bins) if edges is None else np.histogram(v, bins=edges)[0]
    return dict(zip(names, (counts / counts.sum()).tolist()))
