"""Simulated drone flights over a city, with a threat annotation model (the real tracks are not
public). Seeded and vectorised.

Behaviours: hobby hover, orbit, real-estate / inspection survey, delivery leg, perimeter
reconnaissance of a high-value site, no-fly-zone incursion, attack run. Durations, altitudes
and speeds are drawn to roughly match the real Hague table's marginals (mean duration ~400 s,
capped at 720 s; mean altitude 60-120 m; speeds of a few m/s); positions are reported at
irregular intervals (log-normal, median ``median_dt`` = 12.7 s as in the real tracks).

The annotation model scores 1-10 from what the flight does near which assets: the highest asset
value within 250 m of the track, time inside no-fly zones, closest approach to a high-value
site, altitude above 120 m and speed, plus Gaussian annotator noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .city import City, synthetic_city
from .trajectory import Trajectory

__all__ = ["BEHAVIOURS", "SimulatedFlights", "simulate_flights", "annotate"]

BEHAVIOURS = ("hover", "orbit", "survey", "delivery", "recon", "incursion", "attack")
#: Mixture weights: benign flights dominate, as in the real data.
_MIX = np.array([0.25, 0.17, 0.17, 0.14, 0.10, 0.09, 0.08])
#: Model frequencies of the real table (most common DJI models).
_MODELS = {"Mini 2": 67, "Mini 2 SE": 47, "Mavic 2": 24, "Air 3": 23, "Mini 3": 19, "Mini 3 Pro": 16,
           "Mavic Air 2": 12, "Mavic 3 Pro": 7, "Mavic 3 Enterprise": 7, "Mavic Pro": 5, "Mini 4 Pro": 4,
           "Mavic 3": 4}


@dataclass
class SimulatedFlights:
    trajectories: list[Trajectory]
    scores: np.ndarray
    behaviours: list[str]
    city: City


def _sample_times(rng, duration: float, median_dt: float) -> np.ndarray:
    n_max = int(duration / (median_dt * 0.2)) + 4
    dt = rng.lognormal(np.log(median_dt), 0.6, n_max)
    t = np.r_[0.0, np.cumsum(dt)]
    return t[t <= duration]


def _path(rng, kind: str, city: City, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (metres) and altitude at times ``t`` for one behaviour."""
    half = city.values.shape[0] * city.cell_m / 2
    sites = list(city.sites.values())
    T = max(t[-1], 1.0)
    s = t / T
    if kind in ("recon", "incursion", "attack") and sites:
        sx, sy, _ = sites[rng.integers(len(sites))]
    else:
        sx, sy = rng.uniform(-0.8 * half, 0.8 * half, 2)
    if kind == "hover":
        x0, y0 = sx, sy
        x = x0 + np.cumsum(rng.normal(0, 1.5, t.size))
        y = y0 + np.cumsum(rng.normal(0, 1.5, t.size))
        z = rng.uniform(20, 90) * np.minimum(1, 6 * s) + rng.normal(0, 3, t.size)
    elif kind == "orbit":
        r, w = rng.uniform(30, 120), rng.uniform(0.02, 0.06)
        x, y = sx + r * np.cos(w * t), sy + r * np.sin(w * t)
        z = rng.uniform(40, 110) * np.minimum(1, 5 * s) + rng.normal(0, 3, t.size)
    elif kind == "survey":
        w, legs = rng.uniform(80, 250), rng.integers(3, 7)
        phase = s * legs
        x = sx + w * np.where(np.floor(phase) % 2 == 0, phase % 1, 1 - phase % 1)
        y = sy + 25 * np.floor(phase)
        z = rng.uniform(50, 110) * np.minimum(1, 5 * s) + rng.normal(0, 2, t.size)
    elif kind == "delivery":
        ang, dist = rng.uniform(0, 2 * np.pi), rng.uniform(800, 2500)
        x, y = sx + dist * s * np.cos(ang), sy + dist * s * np.sin(ang)
        z = rng.uniform(60, 120) * np.sin(np.pi * np.clip(s, 0, 1)) ** 0.3
    elif kind == "recon":
        r0 = rng.uniform(250, 500)
        ang0 = rng.uniform(0, 2 * np.pi)
        ang = ang0 + 2 * np.pi * s * rng.uniform(0.6, 1.5)
        x, y = sx + r0 * np.cos(ang), sy + r0 * np.sin(ang)
        z = rng.uniform(90, 160) * np.minimum(1, 4 * s) + rng.normal(0, 4, t.size)
    elif kind == "incursion":
        ang, r0 = rng.uniform(0, 2 * np.pi), rng.uniform(700, 1200)
        frac = np.clip(1.6 * s, 0, 1)
        x, y = sx + r0 * (1 - frac) * np.cos(ang), sy + r0 * (1 - frac) * np.sin(ang)
        x = x + np.cumsum(rng.normal(0, 3, t.size))
        z = rng.uniform(60, 140) * np.minimum(1, 4 * s)
    else:  # attack run: fast straight approach, high then diving
        ang, r0 = rng.uniform(0, 2 * np.pi), rng.uniform(900, 1800)
        frac = np.clip(s * rng.uniform(1.2, 2.0), 0, 1)
        x, y = sx + r0 * (1 - frac) * np.cos(ang), sy + r0 * (1 - frac) * np.sin(ang)
        z = rng.uniform(120, 200) * (1 - 0.8 * frac**3)
    return x, y, np.maximum(z, 0.0)


def annotate(city: City, x: np.ndarray, y: np.ndarray, z: np.ndarray, t: np.ndarray, rng, noise: float = 0.7) -> float:
    """Threat score 1-10 of a track (metres), from assets, no-fly zones, site approach, altitude, speed."""
    from .features.asset import asset_features

    av = asset_features(city, x, y)
    inside, dist = city.nofly_distance(x, y)
    v = av["av_max"]
    near = av["av_r250_mean"]
    site_d = min((np.hypot(x - sx, y - sy).min() for sx, sy, val in city.sites.values() if val >= 80), default=1e9)
    dt = np.diff(t)
    speed = np.divide(np.hypot(np.diff(x), np.diff(y)), dt, out=np.zeros_like(dt), where=dt > 0)
    score = 1.0 + 3.0 * max(v - 40, 0) / 60 + 1.5 * (near > 45)
    score += 2.5 * float(inside.mean() > 0) + 2.0 * inside.mean()
    score += 2.0 * (site_d < 200) + 1.0 * (site_d < 500)
    score += 1.0 * (z.max() > 120) + 0.8 * (np.median(speed) > 6 if speed.size else 0)
    return float(np.clip(np.rint(score + rng.normal(0, noise)), 1, 10))


def simulate_flights(n: int = 300, *, city: City | None = None, seed: int = 0, median_dt: float = 12.7,
                     n_drones: int | None = None, behaviour_mix=None) -> SimulatedFlights:
    """``n`` seeded flights in chronological order, with threat scores and behaviour names."""
    rng = np.random.default_rng(seed)
    city = city or synthetic_city(seed)
    mix = np.asarray(_MIX if behaviour_mix is None else behaviour_mix, float)
    mix = mix / mix.sum()
    models = list(_MODELS)
    pm = np.array([_MODELS[m] for m in models], float)
    pm /= pm.sum()
    n_drones = n_drones or max(3, n // 8)
    drone_models = rng.choice(models, n_drones, p=pm)
    trajs, scores, kinds = [], [], []
    for i in range(n):
        kind = BEHAVIOURS[rng.choice(len(BEHAVIOURS), p=mix)]
        duration = float(np.clip(rng.gamma(4.0, 100.0), 60, 720))
        t = _sample_times(rng, duration, median_dt)
        if t.size < 3:
            t = np.array([0.0, duration / 2, duration])
        x, y, z = _path(rng, kind, city, t)
        lat, lon = city.projection.to_latlon(x, y)
        d = int(rng.integers(n_drones))
        trajs.append(Trajectory(t=t, lat=lat, lon=lon, alt=z, drone_id=f"SIM{d:04d}", model=str(drone_models[d]),
                                channel=int(rng.random() < 0.02), flight_id=f"sim-{i:05d}"))
        scores.append(annotate(city, x, y, z, t, rng))
        kinds.append(kind)
    return SimulatedFlights(trajs, np.asarray(scores), kinds, city)
