"""Asset features (Table A.1): av_max and, for each radius h in {50, 250, 1000} m, the shares
of asset values around the trajectory's points in ten value bins (av_r{h}_b1..b10), their mean
and standard deviation, pooled over the points. Values come from the city's raster (1-100),
cells whose centre lies within h of a point's cell; the per-cell disc statistics are computed
once per city by FFT convolution, so a trajectory costs one lookup per point and radius."""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from ..config import CONFIG
from ._common import NAN

EDGES = np.linspace(0.0, 100.0, CONFIG.n_bins + 1)

COLUMNS = ("av_max",) + tuple(
    name for h in CONFIG.asset_radii_m
    for name in [f"av_r{h}_b{k}" for k in range(1, CONFIG.n_bins + 1)] + [f"av_r{h}_mean", f"av_r{h}_std"])


def disc_stats(values: np.ndarray, radius_m: float, cell_m: float) -> np.ndarray:
    """Per cell: counts of disc cells in each value bin, then sum and sum of squares of values
    (shape ``(ny, nx, n_bins + 2)``); cells beyond the map count as value 1."""
    k = int(np.ceil(radius_m / cell_m))
    dr, dc = np.mgrid[-k:k + 1, -k:k + 1]
    kernel = (np.hypot(dr, dc) * cell_m <= radius_m).astype(float)
    padded = np.pad(values, k, constant_values=1.0)
    bins = np.clip(np.digitize(padded, EDGES[1:-1], right=True), 0, CONFIG.n_bins - 1)
    layers = [(bins == b).astype(float) for b in range(CONFIG.n_bins)] + [padded, padded**2]
    out = np.stack([fftconvolve(layer, kernel, mode="valid") for layer in layers], axis=-1)
    return np.maximum(out, 0.0)


def asset_features(city, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    if city is None or x.size == 0:
        return dict.fromkeys(COLUMNS, NAN)
    row, col, ok = city.cells(x, y)
    out = {"av_max": float(np.where(ok, city.values[row, col], 1.0).max())}
    for h in CONFIG.asset_radii_m:
        s = city.disc_stats(h)[row, col].sum(axis=0)
        counts, total, total_sq = s[:-2], s[-2], s[-1]
        n = counts.sum()
        for k in range(CONFIG.n_bins):
            out[f"av_r{h}_b{k + 1}"] = float(counts[k] / n)
        mean = total / n
        out[f"av_r{h}_mean"] = float(mean)
        out[f"av_r{h}_std"] = float(np.sqrt(max(total_sq / n - mean**2, 0.0)))
    return out
