"""Altitude features (Table A.2): h_start, h_end, h_mean, h_std, h_b0..h_b9."""

from __future__ import annotations


from ..config import CONFIG
from ..trajectory import Trajectory
from ._common import NAN, histogram_shares

COLUMNS = ("h_start", "h_end", "h_mean", "h_std") + tuple(f"h_b{k}" for k in range(CONFIG.n_bins))


def altitude_features(tau: Trajectory) -> dict[str, float]:
    """Height above take-off; ``h_std`` is the sample standard deviation (NaN for one point)."""
    h = tau.alt
    if h.size == 0:
        out = dict.fromkeys(COLUMNS[:4], NAN)
    else:
        out = {"h_start": float(h[0]), "h_end": float(h[-1]), "h_mean": float(h.mean()),
               "h_std": float(h.std(ddof=1)) if h.size > 1 else NAN}
    out.update(histogram_shares(h, "h_b"))
    return out
