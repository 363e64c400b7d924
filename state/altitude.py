"""Altitude profiling (seed section 3.4.3.2): the altitude of waypoint j of a generated
trajectory has the real per-class mean and std at its relative position
(``data/state-hague/altitude_profiles.json``: mean and std at 100 positions, interpolated), and
successive waypoints are correlated, as a real flight's altitude is.

The altitude at relative position p is log-normal with exactly the released mean(p) and std(p)
(a normal would need clipping at 0 m, and with correlated draws a clipped flight sits on the
ground for whole stretches): ``exp(m(p) + s(p) e(p))`` with ``s^2 = log(1 + std^2 / mean^2)``,
``m = log(mean) - s^2 / 2``, and ``e`` a stationary Gaussian AR(1) of unit variance whose
correlation decays with the distance along the trajectory, ``corr(e(p), e(q)) = exp(-|p - q| / L)``
(p, q in 0..1): a path of m waypoints has lag-1 autocorrelation ``exp(-1 / (L (m-1)))`` in ``e``.

``L`` per class is fitted on the training flights. The real release has no altitude series per
flight; the DEWS table has, per flight, the number of records and the sample standard deviation
of its altitudes (``n_records``, ``h_std``). Independent draws give a flight the whole spread of
the class (the profile's std, ~71 m for safe flights) where the real safe flights spread 38 m
(r.m.s. of ``h_std``): ``L`` is chosen so that the expected within-flight variance of the model,
at each training flight's own number of records, averages to the observed mean ``h_std**2``
(method of moments, exact for this model; docs/state.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .data import THREAT_SCORE, AltitudeProfiles

__all__ = ["AltitudeModel", "default_altitude_model", "expected_within_variance", "fit_altitude_model",
           "lag1_correlation", "sample_altitudes", "training_altitude_stats"]

#: The range searched for the correlation length L (fraction of a trajectory): 0.001 is all but
#: independent draws at any real number of records, 1000 is one offset for the whole flight.
L_RANGE = (1e-3, 1e3)


@dataclass(frozen=True)
class AltitudeModel:
    """The released per-class profiles and the fitted correlation length per class (0 = independent)."""

    profiles: AltitudeProfiles
    length_scale: dict[int, float]


def lag1_correlation(length_scale: float, m: int) -> float:
    """The correlation of successive waypoints of an ``m``-waypoint path."""
    if m < 2 or length_scale <= 0:
        return 0.0
    return float(np.exp(-1.0 / (length_scale * (m - 1))))


def _position(m: int) -> np.ndarray:
    return np.linspace(0.0, 100.0, m) if m > 1 else np.zeros(1)


def _mean_std(profiles: AltitudeProfiles, theta: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    p = _position(m)
    return np.interp(p, profiles.x, profiles.mean[int(theta)]), np.interp(p, profiles.x, profiles.std[int(theta)])


def _log_normal(mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, s) of the log-normal with this mean and std (a mean <= 0 is taken as 1 mm)."""
    mean = np.maximum(mean, 1e-3)
    s2 = np.log1p((std / mean) ** 2)
    return np.log(mean) - s2 / 2, np.sqrt(s2)


def sample_altitudes(model: AltitudeModel | AltitudeProfiles, theta: int, m: int,
                     rng: np.random.Generator) -> np.ndarray:
    """``m`` altitudes (metres, > 0) for a trajectory of class ``theta`` (1 threatening, 0 safe).
    Bare profiles (no fitted model) draw each waypoint independently."""
    if m == 0:
        return np.zeros(0)
    model = model if isinstance(model, AltitudeModel) else AltitudeModel(model, {0: 0.0, 1: 0.0})
    log_mean, log_std = _log_normal(*_mean_std(model.profiles, theta, m))
    phi = lag1_correlation(model.length_scale[int(theta)], m)
    shocks = rng.standard_normal(m)
    shocks[1:] *= np.sqrt(1.0 - phi * phi)  # e_0 ~ N(0, 1), e_j = phi e_{j-1} + sqrt(1 - phi^2) eps_j
    return np.exp(log_mean + log_std * ar1_filter(shocks, phi))


def ar1_filter(shocks: np.ndarray, phi: float) -> np.ndarray:
    """y_0 = e_0, y_j = e_j + phi y_{j-1}: scipy.signal.lfilter([1], [1, -phi], e) bit for bit
    (tests/state/test_altitude.py), without scipy.signal's import (~0.75 CPU s per process) for
    a loop over a flight's few dozen waypoints."""
    out = np.empty(len(shocks))
    a1, state = -phi, 0.0
    for j, e in enumerate(shocks.tolist()):
        # lfilter's direct form II transposed step, term for term (signed zeros included)
        out[j] = y = 1.0 * e + state
        state = 0.0 * e - a1 * y
    return out


class _VarianceTerms:
    """What the expected within-flight variance of an m-waypoint path needs, whatever its
    correlation: Cov(X_j, X_k) = mean_j mean_k (exp(s_j s_k phi^|j-k|) - 1) for the log-normal."""

    def __init__(self, profiles: AltitudeProfiles, theta: int, m: int):
        mean, std = _mean_std(profiles, theta, m)
        _, s = _log_normal(mean, std)
        mean = np.maximum(mean, 1e-3)
        self.m, self.spread = m, float(((mean - mean.mean()) ** 2).sum())
        self.mean_mean, self.ss = np.outer(mean, mean), np.outer(s, s)
        self.lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))

    def expected(self, phi: float) -> float:
        """(sum (mu_j - mu_bar)^2 + trace(C) - 1'C1 / m) / (m - 1), C the covariance."""
        cov = self.mean_mean * np.expm1(self.ss * phi ** self.lag)
        return (self.spread + np.trace(cov) - cov.sum() / self.m) / (self.m - 1)


def expected_within_variance(profiles: AltitudeProfiles, theta: int, m: int, length_scale: float) -> float:
    """E[sample variance (ddof 1) of one flight's m altitudes] under the model."""
    if m < 2:
        return float("nan")
    return float(_VarianceTerms(profiles, theta, m).expected(lag1_correlation(length_scale, m)))


def _fit_length_scale(profiles: AltitudeProfiles, theta: int, records: np.ndarray, h_std: np.ndarray) -> float:
    """Bisection on log L: the model's mean within-flight variance falls as L grows."""
    observed = float(np.mean(h_std ** 2))
    counts, flights = np.unique(records, return_counts=True)  # one term per distinct record count
    terms = [_VarianceTerms(profiles, theta, int(m)) for m in counts]

    def gap(log_l: float) -> float:
        expected = [t.expected(lag1_correlation(np.exp(log_l), t.m)) for t in terms]
        return float(np.average(expected, weights=flights)) - observed

    lo, hi = np.log(L_RANGE[0]), np.log(L_RANGE[1])
    if gap(lo) <= 0:  # the real flights spread as much as independent draws (or more)
        return 0.0
    if gap(hi) >= 0:
        return float(L_RANGE[1])
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    return float(np.exp(0.5 * (lo + hi)))


def training_altitude_stats(table=None, train_ids=None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per class, (n_records, h_std) of the DEWS table's training flights with both known.
    ``train_ids`` (flight ids) default to the chronological training part STATE trains on."""
    from dews.data import load_hague

    from .data import load_shapes

    df = load_hague() if table is None else table
    if train_ids is None:
        shapes = load_shapes(table=df)
        train_ids = shapes.ids[shapes.train]
    rows = df[df["id"].astype(int).isin(np.asarray(train_ids, int))]
    rows = rows[np.isfinite(rows["h_std"].astype(float)) & (rows["n_records"].astype(float) >= 2)]
    theta = (rows["threat_score"].astype(float) >= THREAT_SCORE).astype(int).to_numpy()
    return {c: (rows["n_records"].to_numpy(int)[theta == c], rows["h_std"].to_numpy(float)[theta == c])
            for c in (0, 1)}


def fit_altitude_model(profiles: AltitudeProfiles | None = None, *, table=None, train_ids=None) -> AltitudeModel:
    """The released profiles with ``L`` per class fitted on the training flights (independent
    draws for a class with no usable training flight)."""
    from .data import load_altitude_profiles

    profiles = load_altitude_profiles() if profiles is None else profiles
    stats = training_altitude_stats(table, train_ids)
    return AltitudeModel(profiles, {c: _fit_length_scale(profiles, c, *stats[c]) if len(stats[c][0]) else 0.0
                                    for c in (0, 1)})


@lru_cache(maxsize=1)
def default_altitude_model() -> AltitudeModel:
    """:func:`fit_altitude_model` of the shipped data, fitted once per process (generation calls it
    per batch; the fit reads two tables)."""
    return fit_altitude_model()
