"""Observation-history features (Table A.2): cosine distance to the k closest *past* flights of
the same drone (self_sim_k*, their threat scores self_threat_k*) and of other drones
(cross_sim_k*, cross_threat_k*). Features are standardised on the past flights (a column missing
in all of them counts as 0); fewer than k past flights leave the remaining slots missing (NaN).
For an observation window, :func:`dews.features.extract_table` compares the window of this
flight with the same window of the past flights."""

from __future__ import annotations

import warnings

import numpy as np

from ..config import CONFIG

K = CONFIG.history_k
COLUMNS = tuple(f"{side}_{what}_k{i}" for side in ("self", "cross") for what in ("sim", "threat") for i in range(K))


def history_features(current: np.ndarray, past: np.ndarray, past_scores: np.ndarray,
                     same_drone: np.ndarray, k: int = K) -> dict[str, float]:
    """``current``: feature vector of this flight; ``past``: rows of earlier flights."""
    out = dict.fromkeys(COLUMNS, float("nan"))
    if past.shape[0] == 0:
        return out
    with warnings.catch_warnings():  # a column missing in all past rows (1-point windows) counts as 0
        warnings.simplefilter("ignore", RuntimeWarning)
        mu = np.nanmean(past, axis=0)
        sd = np.nanstd(past, axis=0)
    mu = np.nan_to_num(mu)
    sd = np.nan_to_num(sd)
    sd = np.where(sd > 0, sd, 1.0)
    P = np.nan_to_num((past - mu) / sd)
    c = np.nan_to_num((current - mu) / sd)
    norms = np.linalg.norm(P, axis=1) * (np.linalg.norm(c) or 1.0)
    dist = 1.0 - (P @ c) / np.where(norms > 0, norms, 1.0)
    for side, mask in (("self", same_drone), ("cross", ~same_drone)):
        idx = np.flatnonzero(mask)
        order = idx[np.argsort(dist[idx], kind="stable")][:k]
        for i, j in enumerate(order):
            out[f"{side}_sim_k{i}"] = float(dist[j])
            out[f"{side}_threat_k{i}"] = float(past_scores[j])
    return out
