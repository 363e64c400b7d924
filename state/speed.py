"""Time stamps of generated flights from the real training flights' speeds.

A constant speed per class (the seed's Table 3.1 means) gave every synthetic flight a segment
speed spread of zero and made its speed a perfect class label among synthetic rows (DEWS's
``sp_mean`` separated the two requested classes with AUC 1.00, against 0.66 on real flights;
docs/state.md). Instead each generated flight takes the segment-speed mean and standard
deviation of one real training flight of its class (``sp_mean``, ``sp_std`` of the DEWS table,
km/s, the chronological training part STATE trains on), and its segments draw independent
log-normal speeds with that mean and standard deviation (always above 0 and with a finite mean
of 1 / speed, which a gamma of the real flights' coefficient of variation, ~1, lacks).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .data import THREAT_SCORE

__all__ = ["SpeedModel", "default_speed_model", "fit_speed_model"]

#: The seed's Table 3.1 mean speeds, km/h: used only for a class without any usable real flight.
FALLBACK_KMH = {0: 8.36, 1: 14.1}


@dataclass(frozen=True)
class SpeedModel:
    """Per class, the (mean, std) segment speed in km/s of each real training flight."""

    flights: dict[int, np.ndarray]

    def timestamps(self, step_m: np.ndarray, theta: int, rng: np.random.Generator) -> np.ndarray:
        """Times (s, from 0) of a path whose segments are ``step_m`` metres long."""
        step_m = np.asarray(step_m, float)
        donors = self.flights.get(int(theta), np.zeros((0, 2)))
        if not len(donors):
            return np.concatenate([[0.0], np.cumsum(step_m / (FALLBACK_KMH[int(theta)] / 3.6))])
        mean, sd = donors[rng.integers(len(donors))]
        s2 = np.log1p((sd / mean) ** 2)
        speed_kms = np.exp(np.log(mean) - s2 / 2 + np.sqrt(s2) * rng.standard_normal(len(step_m)))
        return np.concatenate([[0.0], np.cumsum(step_m / (1000.0 * speed_kms))])


def fit_speed_model(table=None, train_ids=None) -> SpeedModel:
    """The DEWS table's training flights with a positive, finite ``sp_mean`` and finite
    ``sp_std``, per class; ``train_ids`` default to STATE's chronological training part."""
    from dews.data import load_hague

    from .data import load_shapes

    df = load_hague() if table is None else table
    if train_ids is None:
        shapes = load_shapes(table=df)
        train_ids = shapes.ids[shapes.train]
    rows = df[df["id"].astype(int).isin(np.asarray(train_ids, int))]
    mean, sd = rows["sp_mean"].astype(float).to_numpy(), rows["sp_std"].astype(float).to_numpy()
    ok = np.isfinite(mean) & (mean > 0) & np.isfinite(sd) & (sd >= 0)
    theta = (rows["threat_score"].astype(float).to_numpy() >= THREAT_SCORE).astype(int)
    return SpeedModel({c: np.c_[mean, sd][ok & (theta == c)] for c in (0, 1)})


@lru_cache(maxsize=1)
def default_speed_model() -> SpeedModel:
    """:func:`fit_speed_model` of the shipped data, once per process."""
    return fit_speed_model()
