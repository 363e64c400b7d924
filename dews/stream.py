"""Streaming assessment: ``Assessor.update(point)`` after every new position of a live flight.

Per-point work is incremental: the segment length and speed, the no-fly distance (one STRtree
query) and the asset disc statistics (one lookup per radius) are computed for the new point
only and accumulated. The histogram features, whose bins span the flight's own range (as in the
real table), are recomputed from the stored arrays (O(n) numpy on at most a few hundred
points). The probability then comes from the fitted model; with the full 11-model fusion that
call dominates (see docs/dews.md for measured times), so ``predict_every`` lets a caller
classify every k-th point and reuse the last probability in between.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import CONFIG
from .data import DewsDataError, check_feature_magnitudes
from .features._common import NAN, histogram_shares
from .features.asset import COLUMNS as ASSET_COLUMNS
from .features.capability import capability_features
from .geo import haversine_m

__all__ = ["Point", "Assessor"]


@dataclass(frozen=True)
class Point:
    t: float      # seconds since the flight's first point
    lat: float
    lon: float
    alt: float


def _checked(p: Point) -> Point:
    """The point as floats, within the bounds a :class:`~dews.trajectory.Trajectory` enforces."""
    from .trajectory import MAX_TIME_OR_ALTITUDE

    try:
        t, lat, lon, alt = (float(v) for v in (p.t, p.lat, p.lon, p.alt))
    except (TypeError, ValueError):
        raise DewsDataError(f"point {p!r}: t, lat, lon and alt must be numbers") from None
    if not (abs(t) <= MAX_TIME_OR_ALTITUDE and abs(alt) <= MAX_TIME_OR_ALTITUDE and abs(lat) <= 90 and abs(lon) <= 180):
        raise DewsDataError(f"point {p!r}: t and alt must be finite and within +-{MAX_TIME_OR_ALTITUDE:g}, "
                            "lat within [-90, 90], lon within [-180, 180]")
    return Point(t, lat, lon, alt)


class Assessor:
    """Incremental features and threat probability of one live flight.

    Parameters
    ----------
    model : SavedModel or None
        A model from :func:`dews.load_model`; ``None`` computes features only.
    city : City or None
        For no-fly and asset features.
    drone_model, channel : the drone's model name (capability catalogue key) and channel.
    predict_every : classify every k-th update (1 = every point).
    """

    def __init__(self, model=None, city=None, *, drone_model: str = "Unknown model", channel: int = 0,
                 predict_every: int = 1):
        self.model, self.city = model, city
        self.predict_every = max(1, int(predict_every))
        cat = city.catalogue if city is not None else {}
        self._static = {**capability_features(drone_model, cat), "communication_channel": channel}
        self._t: list[float] = []
        self._lat: list[float] = []
        self._lon: list[float] = []
        self._h: list[float] = []
        self._sp: list[float] = []
        self._nf: list[float] = []
        self._inside = 0
        self._dist = 0.0
        self._av_max = NAN
        self._av = {h: np.zeros(CONFIG.n_bins + 2) for h in CONFIG.asset_radii_m}
        self._n = 0
        self.probability: float = NAN

    def update(self, point: Point | tuple) -> float:
        """Add one observation; return the current threat probability (NaN without a model)."""
        p = _checked(point if isinstance(point, Point) else Point(*point))
        if self._t and p.t < self._t[-1]:
            raise DewsDataError("points must arrive in time order")
        if self._t:
            d = float(haversine_m(self._lat[-1], self._lon[-1], p.lat, p.lon))
            d = float(np.hypot(d, p.alt - self._h[-1]))
            self._dist += d
            dt = p.t - self._t[-1]
            if dt > 0:  # a repeated timestamp gives no speed (never a division by zero)
                self._sp.append(d / 1000.0 / dt)
        self._t.append(p.t)
        self._lat.append(p.lat)
        self._lon.append(p.lon)
        self._h.append(p.alt)
        self._n += 1
        if self.city is not None:
            x, y = self.city.projection.to_xy(np.array([p.lat]), np.array([p.lon]))
            inside, dist = self.city.nofly_distance(x, y)
            self._inside += int(inside[0])
            self._nf.append(0.0 if inside[0] else float(dist[0]))
            v = float(self.city.value_at(x, y)[0])
            self._av_max = v if np.isnan(self._av_max) else max(self._av_max, v)
            for h in CONFIG.asset_radii_m:
                self._av[h] += self.city.disc_at(h, x, y)[0]
        if self.model is not None and (self._n - 1) % self.predict_every == 0:
            f = self.features()
            X = check_feature_magnitudes(np.array([[f.get(c, NAN) for c in self.model.features]], dtype=float),
                                         self.model.features)
            self.probability = float(self.model.estimator.predict_proba(X)[0, 1])
        return self.probability

    def features(self) -> dict[str, float]:
        """Current feature dict (the real table's names; history features are not streamed)."""
        n = self._n
        h = np.asarray(self._h)
        sp = np.asarray(self._sp)
        out = dict(self._static)
        out.update({"n_records": n, "duration": self._t[-1] - self._t[0] if n > 1 else NAN,
                    "distance": self._dist if n > 1 else NAN})
        out.update({"h_start": h[0] if n else NAN, "h_end": h[-1] if n else NAN, "h_mean": h.mean() if n else NAN,
                    "h_std": h.std(ddof=1) if n > 1 else NAN})
        out.update(histogram_shares(h, "h_b"))
        has = sp.size > 0
        out.update({"sp_start": sp[0] if has else NAN, "sp_end": sp[-1] if has else NAN,
                    "sp_mean": sp.mean() if has else NAN, "sp_std": sp.std() if has else NAN})
        out.update(histogram_shares(sp, "sp_b"))
        if self.city is not None and n:
            nf = np.asarray(self._nf)
            out.update({"enter_noflyzone": float(self._inside > 0), "perc_noflyzone": self._inside / n,
                        "nf_d_min": nf.min(), "nf_d_max": nf.max(), "nf_d_mean": nf.mean(), "nf_d_std": nf.std()})
            out.update(histogram_shares(nf, "nf_b"))
            out["av_max"] = self._av_max
            for r, s in self._av.items():
                counts, tot, sq = s[:-2], s[-2], s[-1]
                m = counts.sum()
                for k in range(CONFIG.n_bins):
                    out[f"av_r{r}_b{k + 1}"] = counts[k] / m
                out[f"av_r{r}_mean"] = tot / m
                out[f"av_r{r}_std"] = float(np.sqrt(max(sq / m - (tot / m) ** 2, 0.0)))
        else:
            out.update(dict.fromkeys(ASSET_COLUMNS, NAN))
        return {k: float(v) for k, v in out.items()}
