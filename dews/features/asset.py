"""Asset features (Table A.1): av_max and, for each radius h in {50, 250, 1000} m, the shares
of asset values around the trajectory's points in ten value bins (av_r{h}_b1..b10: values in
(0, 10], (10, 20], ..., (90, 100]), their mean and standard deviation, pooled over the points.
Values come from the city's raster (1-100), cells whose centre lies within h of a point's cell;
ground beyond the map counts as value 1, also for points off the map. The per-cell disc
statistics are computed once per city by FFT convolution, so a trajectory costs one lookup per
point and radius."""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from ..config import CONFIG
from ._common import NAN

EDGES = np.linspace(0.0, 100.0, CONFIG.n_bins + 1)

COLUMNS = ("av_max",) + tuple(
    name for h in CONFIG.asset_radii_m
    for name in [f"av_r{h}_b{k}" for k in range(1, CONFIG.n_bins + 1)] + [f"av_r{h}_mean", f"av_r{h}_std"])


def disc_kernel(radius_m: float, cell_m: float) -> np.ndarray:
    """0/1 mask of the cells whose centre lies within ``radius_m`` of the centre cell."""
    k = int(np.ceil(radius_m / cell_m))
    dr, dc = np.mgrid[-k:k + 1, -k:k + 1]
    return (np.hypot(dr, dc) * cell_m <= radius_m).astype(float)


def disc_stats(values: np.ndarray, radius_m: float, cell_m: float) -> np.ndarray:
    """Per cell of the raster *and of a ring of k = ceil(radius / cell) cells around it*: counts
    of disc cells in each value bin, then sum and sum of squares of values (shape
    ``(ny + 2k, nx + 2k, n_bins + 2)``; entry ``[k + row, k + col]`` is cell ``(row, col)``).
    Cells beyond the map count as value 1 (the lowest); a cell farther than k cells off the map
    sees only such cells (:func:`background_stats`)."""
    kernel = disc_kernel(radius_m, cell_m)
    k = kernel.shape[0] // 2
    padded = np.pad(values, 2 * k, constant_values=1.0)
    bins = np.clip(np.digitize(padded, EDGES[1:-1], right=True), 0, CONFIG.n_bins - 1)
    layers = [(bins == b).astype(float) for b in range(CONFIG.n_bins)] + [padded, padded**2]
    out = np.stack([fftconvolve(layer, kernel, mode="valid") for layer in layers], axis=-1)
    return np.rint(np.maximum(out, 0.0) * 1e6) / 1e6  # FFT round-off: the counts are integers


def background_stats(radius_m: float, cell_m: float) -> np.ndarray:
    """Disc statistics of a point far off the map (every disc cell has value 1)."""
    n = disc_kernel(radius_m, cell_m).sum()
    out = np.zeros(CONFIG.n_bins + 2)
    out[0], out[-2], out[-1] = n, n, n
    return out


def asset_features(city, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    if city is None or x.size == 0:
        return dict.fromkeys(COLUMNS, NAN)
    out = {"av_max": float(city.value_at(x, y).max())}
    for h in CONFIG.asset_radii_m:
        s = city.disc_at(h, x, y).sum(axis=0)
        counts, total, total_sq = s[:-2], s[-2], s[-1]
        n = counts.sum()
        for k in range(CONFIG.n_bins):
            out[f"av_r{h}_b{k + 1}"] = float(counts[k] / n)
        mean = total / n
        out[f"av_r{h}_mean"] = float(mean)
        out[f"av_r{h}_std"] = float(np.sqrt(max(total_sq / n - mean**2, 0.0)))
    return out
