"""Shared helpers of the feature modules."""

from __future__ import annotations

import numpy as np

from ..config import CONFIG

NAN = float("nan")


def histogram_shares(values: np.ndarray, prefix: str, n_bins: int = CONFIG.n_bins, start: int = 0,
                     edges: np.ndarray | None = None) -> dict[str, float]:
    """Share of values per bin (``{prefix}{k}``); bins span the values' own range unless
    ``edges`` are given, as in the real table. No values -> NaN shares (never zeros)."""
    names = [f"{prefix}{k}" for k in range(start, start + n_bins)]
    v = values[np.isfinite(values)]
    if v.size == 0:
        return dict.fromkeys(names, NAN)
    counts, _ = np.histogram(v, bins=n_bins if edges is None else edges)
    return dict(zip(names, (counts / counts.sum()).tolist()))
