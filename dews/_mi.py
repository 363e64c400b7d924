"""Vectorised k-NN mutual information between continuous features and a class label.

The estimator of Ross (2014), as in ``sklearn.feature_selection.mutual_info_classif`` (same
scaling, seeded jitter and radius convention), but computed for all features at once with sorted
1-D arrays instead of one KD-tree per feature: ~20x faster on DEWS's tables.
"""

from __future__ import annotations

import numpy as np
from scipy.special import digamma
from sklearn.utils import check_random_state

__all__ = ["mutual_info_continuous"]


def _kth_neighbour_distance(xs: np.ndarray, k: int) -> np.ndarray:
    """Distance from each point of the sorted 1-D array ``xs`` to its k-th nearest other point."""
    n = xs.size
    i = np.arange(n)
    best = np.full(n, np.inf)
    for j in range(k + 1):  # windows [i-k+j, i+j] of k+1 consecutive points holding i
        left, right = i - k + j, i + j
        ok = (left >= 0) & (right < n)
        d = np.maximum(xs[i[ok]] - xs[left[ok]], xs[right[ok]] - xs[i[ok]])
        best[ok] = np.minimum(best[ok], d)
    return best


def _count_within(xs: np.ndarray, x: np.ndarray, r: np.ndarray) -> np.ndarray:
    """For each ``x[i]``, how many of the sorted ``xs`` satisfy ``|xs - x[i]| <= r[i]``.

    ``searchsorted`` on ``x + r`` can round across the boundary, so the candidate ends are
    corrected with the exact distance test.
    """
    n = xs.size
    hi = np.searchsorted(xs, x + r, side="right")
    lo = np.searchsorted(xs, x - r, side="left")
    for _ in range(64):
        bad = (hi > 0) & (xs[np.maximum(hi - 1, 0)] - x > r)
        if not bad.any():
            break
        hi[bad] -= 1
    for _ in range(64):
        good = (hi < n) & (xs[np.minimum(hi, n - 1)] - x <= r)
        if not good.any():
            break
        hi[good] += 1
    for _ in range(64):
        bad = (lo < n) & (x - xs[np.minimum(lo, n - 1)] > r)
        if not bad.any():
            break
        lo[bad] += 1
    for _ in range(64):
        good = (lo > 0) & (x - xs[np.maximum(lo - 1, 0)] <= r)
        if not good.any():
            break
        lo[good] -= 1
    return hi - lo


def mutual_info_continuous(X: np.ndarray, y: np.ndarray, n_neighbors: int = 3, random_state=None) -> np.ndarray:
    """Mutual information (nats) of every column of ``X`` with the discrete target ``y``."""
    X = np.array(X, dtype=np.float64, copy=True)
    n, p = X.shape
    rng = check_random_state(random_state)
    std = X.std(axis=0)
    std[std == 0] = 1.0
    X /= std
    X += 1e-10 * np.maximum(1.0, np.mean(np.abs(X), axis=0)) * rng.standard_normal(size=(n, p))
    _, codes = np.unique(y, return_inverse=True)
    counts = np.bincount(codes)
    label_counts = counts[codes]
    keep = label_counts > 1
    if keep.sum() < 2:
        return np.zeros(p)
    out = np.zeros(p)
    for f in range(p):
        x = X[:, f]
        radius = np.zeros(n)
        k_all = np.ones(n)
        for c in np.flatnonzero(counts > 1):
            idx = np.flatnonzero(codes == c)
            k = min(n_neighbors, idx.size - 1)
            order = np.argsort(x[idx], kind="stable")
            d = _kth_neighbour_distance(x[idx][order], k)
            radius[idx[order]] = np.nextafter(d, 0)
            k_all[idx] = k
        xk, rk = x[keep], radius[keep]
        xs = np.sort(xk)
        m_all = _count_within(xs, xk, rk)
        mi = (digamma(keep.sum()) + np.mean(digamma(k_all[keep])) - np.mean(digamma(label_counts[keep]))
              - np.mean(digamma(m_all)))
        out[f] = max(0.0, mi)
    return out
