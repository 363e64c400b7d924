"""No-fly-zone features (Table A.2): enter_noflyzone, perc_noflyzone, nf_d_{min,max,mean,std},
nf_b0..nf_b9. Distances in metres to the nearest zone (0 inside), via shapely's STRtree."""

from __future__ import annotations

import numpy as np

from ..config import CONFIG
from ._common import NAN, histogram_shares

COLUMNS = ("enter_noflyzone", "perc_noflyzone", "nf_d_min", "nf_d_max", "nf_d_mean", "nf_d_std") + tuple(
    f"nf_b{k}" for k in range(CONFIG.n_bins))


def nofly_features(inside: np.ndarray, dist: np.ndarray) -> dict[str, float]:
    if inside.size == 0 or np.isnan(dist).all():
        out = dict.fromkeys(COLUMNS[:6], NAN)
        out.update(histogram_shares(np.zeros(0), "nf_b"))
        return out
    d = np.where(inside, 0.0, dist)
    out = {"enter_noflyzone": float(inside.any()), "perc_noflyzone": float(inside.mean()),
           "nf_d_min": float(d.min()), "nf_d_max": float(d.max()), "nf_d_mean": float(d.mean()),
           "nf_d_std": float(d.std())}
    out.update(histogram_shares(d, "nf_b"))
    return out
