"""Feature extraction (Tables A.1-A.2), one module per category, with the real table's column
names, plus the asset features the public table lacks.

:func:`extract` turns one trajectory (or its restriction ``tr(tau, j)``) into a feature dict;
:func:`extract_table` does a chronological list of flights, adding the observation-history
features from the *earlier* flights' scores only.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from ..trajectory import Trajectory
from . import altitude, asset, basic, capability, history, nofly, norm, speed
from .altitude import altitude_features
from .asset import asset_features
from .basic import basic_features
from .capability import capability_features
from .history import history_features
from .nofly import nofly_features
from .speed import speed_features

__all__ = ["extract", "extract_table", "FEATURE_ORDER", "TRAJECTORY_COLUMNS"]

#: Columns computed from a trajectory alone (no history), in the real table's order, + assets.
TRAJECTORY_COLUMNS = (capability.COLUMNS + basic.COLUMNS + altitude.COLUMNS + speed.COLUMNS
                      + nofly.COLUMNS + asset.COLUMNS)
FEATURE_ORDER = TRAJECTORY_COLUMNS + history.COLUMNS


def extract(tau: Trajectory, city=None, catalogue: dict | None = None, *, norms: bool = False) -> dict[str, float]:
    """All trajectory features of ``tau`` (history features excluded); ``norms=True`` adds the
    norm features (one engine call per flight)."""
    cat = catalogue if catalogue is not None else (city.catalogue if city is not None else {})
    out: dict[str, float] = {}
    out.update(capability_features(tau.model, cat))
    out.update(basic_features(tau))
    out.update(altitude_features(tau))
    out.update(speed_features(tau))
    if city is not None and len(tau):
        x, y = city.projection.to_xy(tau.lat, tau.lon)
        out.update(nofly_features(*city.nofly_distance(x, y)))
        out.update(asset_features(city, x, y))
    else:
        out.update(nofly_features(np.zeros(0, bool), np.zeros(0)))
        out.update(asset_features(None, np.zeros(0), np.zeros(0)))
    if norms:
        out.update(norm.norm_features(tau, city))
    return out


def extract_table(trajectories: Sequence[Trajectory], city=None, *, scores: Sequence[float] | None = None,
                  window: float | None = None, with_history: bool = True, norms: bool = False,
                  history_on: str = "window") -> pd.DataFrame:
    """One row per flight (in the given, chronological order): id, serial, vehicle_model,
    [threat_score], the trajectory features of ``tr(tau, window)`` and, when scores are given,
    the history features against earlier flights.

    ``history_on="window"`` (default) compares ``tr(tau, window)`` with the *same* restriction
    ``tr(tau', window)`` of each earlier flight ``tau'`` (like with like: a 30 s prefix against
    the 30 s prefixes of the past, whose scores are known); ``"full"`` compares it with the
    earlier flights' whole tracks (the features of a prefix and of a whole flight differ in
    scale, e.g. duration and distance, so that similarity mostly measures length)."""
    if history_on not in ("window", "full"):
        raise ValueError(f"history_on must be 'window' or 'full', got {history_on!r}")
    rows = []
    for tau in trajectories:
        part = tau if window is None else tau.restrict(window)
        rows.append(extract(part, city, norms=norms))
    df = pd.DataFrame(rows, columns=list(TRAJECTORY_COLUMNS) + (list(norm.COLUMNS) if norms else []))
    meta = pd.DataFrame({"id": [t.flight_id for t in trajectories], "serial": [t.drone_id for t in trajectories],
                         "vehicle_model": [t.model for t in trajectories]})
    if scores is not None:
        meta.insert(0, "threat_score", np.asarray(scores, dtype=float))
    if scores is not None and with_history:
        full = df if window is None or history_on == "window" else pd.DataFrame(
            [extract(t, city) for t in trajectories], columns=list(TRAJECTORY_COLUMNS))
        base_cols = [c for c in TRAJECTORY_COLUMNS if not c.startswith("av_")]
        F = full[base_cols].to_numpy(dtype=float)
        cur = df[base_cols].to_numpy(dtype=float)
        drones = np.array([t.drone_id for t in trajectories])
        sc = np.asarray(scores, dtype=float)
        hist = [history_features(cur[i], F[:i], sc[:i], drones[:i] == drones[i]) for i in range(len(trajectories))]
        df = pd.concat([df, pd.DataFrame(hist, columns=list(history.COLUMNS))], axis=1)
    return pd.concat([meta, df], axis=1)
