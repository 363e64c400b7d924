"""Speed features (Table A.2): sp_start, sp_end, sp_mean, sp_std, sp_b0..sp_b9.

Speeds are per segment, in km/s as in the released table (3-D distance over elapsed time).
Segments with zero elapsed time (repeated timestamps) are skipped, never divided by; a window
with no usable segment (shorter than the sampling interval) gives NaN for every speed feature.
"""

from __future__ import annotations

import numpy as np

from ..config import CONFIG
from ..geo import segment_lengths_m
from ..trajectory import Trajectory
from ._common import NAN, histogram_shares

COLUMNS = ("sp_start", "sp_end", "sp_mean", "sp_std") + tuple(f"sp_b{k}" for k in range(CONFIG.n_bins))


def segment_speeds_kms(tau: Trajectory) -> np.ndarray:
    if len(tau) < 2:
        return np.zeros(0)
    dt = np.diff(tau.t)
    d = segment_lengths_m(tau.lat, tau.lon, tau.alt) / 1000.0
    ok = dt > 0
    return d[ok] / dt[ok]


def speed_features(tau: Trajectory) -> dict[str, float]:
    sp = segment_speeds_kms(tau)
    if sp.size == 0:
        out = dict.fromkeys(COLUMNS[:4], NAN)
    else:
        out = {"sp_start": float(sp[0]), "sp_end": float(sp[-1]), "sp_mean": float(sp.mean()),
               "sp_std": float(sp.std())}
    out.update(histogram_shares(sp, "sp_b"))
    return out
