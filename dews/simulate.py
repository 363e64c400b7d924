"""Simulated drone flights over a city, with a threat annotation model (the real tracks are not
public). Seeded and vectorised.

Behaviours: hobby hover, orbit, real-estate / inspection survey, delivery leg (benign); perimeter
reconnaissance of a high-value site, no-fly-zone incursion, attack run (threatening). Durations,
altitudes and speeds are drawn to roughly match the real Hague table's marginals (mean duration
~400 s, capped at 720 s; mean altitude 60-120 m; speeds of a few m/s); positions are reported at
irregular intervals (log-normal, median ``median_dt`` = 12.7 s as in the real tracks).

**Where and how flights happen.** A benign flight's area of interest is drawn uniformly over the
central 80 % of the map (some fall near high-value sites by chance). A threatening flight is
launched near its target, a site of value >= 80, and is oriented to it from take-off, as the
threatening trajectories of the seed are (chapter 3, Figure 3.1: around sensitive zones,
perimeter surveillance, ending in no-fly zones): the recon is launched on the perimeter and
circles the site at 250-500 m; the incursion flies in from 450-900 m at 3-6 m/s and loiters
over it; the attack run flies in from 600-1200 m at 8-15 m/s, high, and dives. A mission lasts
until it has reached its target (duration >= arrival + 30-120 s, capped at 720 s). Drones climb
at a physical rate (1.5-4.5 m/s, at most the model's ``MaximumAscentSpeed``), not over a
quarter of the flight.

**Annotation** ("a model that scores threat 1-10 from what the flight does near which assets,
with annotator noise"). :func:`clean_score` scores the *whole* flight::

    1 + 6.0 * exposure            value-weighted share of the flight within 500 m of a site >= 80
      + 2.0 * reached             value / 100 of the most valuable such site flown within 200 m of
      + 1.5 * clip((av_max - 40) / 60, 0, 1)     the most valuable asset overflown
      + 1.0 * [entered a no-fly zone] + 1.0 * [altitude > 120 m] + 0.5 * [median speed > 6 m/s]

Asset terms dominate and the no-fly, altitude and speed terms are small, as the dissertation
found for the real police scores (section 2.5.3, Finding 4: asset values are the key
determinant; no-fly zones, drone type and speed matter little). :func:`annotate` adds Gaussian
annotator noise of standard deviation :data:`ANNOTATOR_NOISE` and rounds/clips to 1-10. The
noise level is not a free parameter: with it, two independent simulated annotators of the same
flights agree with a linearly weighted Cohen's kappa of ~0.77, the inter-annotator agreement
the dissertation reports for the real annotation (0.772, section 2.4.1). :mod:`dews.oracle`
measures that kappa, the F1 of the noiseless score against the noisy labels (the label-noise
ceiling) and what a 30 s prefix can tell (docs/dews.md has the numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .city import City, synthetic_city
from .trajectory import Trajectory

__all__ = ["BEHAVIOURS", "THREATENING", "ANNOTATOR_NOISE", "SimulatedFlights", "simulate_flights", "annotate",
           "clean_score", "noisy_score"]

BEHAVIOURS = ("hover", "orbit", "survey", "delivery", "recon", "incursion", "attack")
THREATENING = ("recon", "incursion", "attack")
#: Mixture weights: benign flights dominate, as in the real data.
_MIX = np.array([0.25, 0.17, 0.17, 0.14, 0.10, 0.09, 0.08])
#: Model frequencies of the real table (most common DJI models).
_MODELS = {"Mini 2": 67, "Mini 2 SE": 47, "Mavic 2": 24, "Air 3": 23, "Mini 3": 19, "Mini 3 Pro": 16,
           "Mavic Air 2": 12, "Mavic 3 Pro": 7, "Mavic 3 Enterprise": 7, "Mavic Pro": 5, "Mini 4 Pro": 4,
           "Mavic 3": 4}
#: Standard deviation of the annotator noise (score points), calibrated to the real annotation's
#: inter-annotator agreement (linearly weighted kappa 0.772): see the module docstring and
#: :func:`dews.oracle.calibrate_noise`.
ANNOTATOR_NOISE = 1.35
#: Sites of at least this value are the "high-value" sites of the annotation model.
HIGH_VALUE = 80.0


@dataclass
class SimulatedFlights:
    trajectories: list[Trajectory]
    scores: np.ndarray                 # annotated (noisy, rounded) threat scores 1-10
    behaviours: list[str]
    city: City
    clean: np.ndarray | None = None    # the annotation model's noiseless scores (unrounded)


def _sample_times(rng, duration: float, median_dt: float) -> np.ndarray:
    n_max = int(duration / (median_dt * 0.2)) + 4
    dt = rng.lognormal(np.log(median_dt), 0.6, n_max)
    t = np.r_[0.0, np.cumsum(dt)]
    return t[t <= duration]


def _extent(city: City) -> tuple[float, float, float, float]:
    """(centre x, centre y, half width, half height) of the city's mapped area, metres."""
    x0, y0, x1, y1 = city.extent
    return (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2, (y1 - y0) / 2


def _climb(rng, t: np.ndarray, height: float, rate: float, noise: float = 2.0) -> np.ndarray:
    """Altitude above take-off: climb at ``rate`` m/s to ``height``, with sensor noise."""
    return np.minimum(height, rate * t) + rng.normal(0, noise, t.size) * (t > 0)


def _toward(x0, y0, sx, sy, t, speed):
    """Straight flight from (x0, y0) toward (sx, sy) at ``speed`` m/s; position and arrival mask."""
    d = np.hypot(sx - x0, sy - y0)
    frac = np.clip(speed * t / max(d, 1e-9), 0.0, 1.0)
    return x0 + (sx - x0) * frac, y0 + (sy - y0) * frac, frac >= 1.0


def _plan(rng, kind: str, city: City, ascent: float = 5.0) -> dict:
    """The flight's parameters, drawn before its duration (a mission's duration depends on them)."""
    cx, cy, hw, hh = _extent(city)
    sites = list(city.sites.values())
    p = {"kind": kind, "rate": min(rng.uniform(1.5, 4.5), ascent), "ascent": ascent, "arrival": None}
    if kind in THREATENING and sites:
        high = [st for st in sites if st[2] >= HIGH_VALUE] or sites
        sx, sy, _ = high[rng.integers(len(high))]
    else:  # a benign flight's area of interest: anywhere on the map (some fall near sites)
        sx, sy = cx + rng.uniform(-0.8, 0.8) * hw, cy + rng.uniform(-0.8, 0.8) * hh
    p["centre"] = (sx, sy)
    if kind == "hover":
        p.update(height=rng.uniform(20, 90))
    elif kind == "orbit":
        p.update(radius=rng.uniform(30, 120), omega=rng.uniform(0.02, 0.06), height=rng.uniform(40, 110))
    elif kind == "survey":
        p.update(width=rng.uniform(80, 250), legs=int(rng.integers(3, 7)), height=rng.uniform(50, 110))
    elif kind == "delivery":
        p.update(heading=rng.uniform(0, 2 * np.pi), dist=rng.uniform(800, 2500), height=rng.uniform(60, 120))
    elif kind == "recon":  # perimeter reconnaissance: launched on the perimeter, circles the site
        p.update(radius=rng.uniform(250, 500), angle=rng.uniform(0, 2 * np.pi), turns=rng.uniform(0.6, 1.5),
                 height=rng.uniform(90, 160))
    elif kind == "incursion":  # flies into the site's airspace and loiters over it
        p.update(angle=rng.uniform(0, 2 * np.pi), dist=rng.uniform(450, 900), speed=rng.uniform(3, 6),
                 height=rng.uniform(60, 140))
        p["arrival"] = p["dist"] / p["speed"]
    else:  # attack run: fast straight approach, high, then diving onto the site
        p.update(angle=rng.uniform(0, 2 * np.pi), dist=rng.uniform(600, 1200), speed=rng.uniform(8, 15),
                 height=rng.uniform(120, 200))
        p["arrival"] = p["dist"] / p["speed"]
    return p


def _path(p: dict, t: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (metres, the city's local frame) and altitude at times ``t`` of a planned flight."""
    kind, (sx, sy), rate = p["kind"], p["centre"], p["rate"]
    s = t / max(t[-1], 1.0)
    if kind == "hover":
        x = sx + np.cumsum(rng.normal(0, 1.5, t.size))
        y = sy + np.cumsum(rng.normal(0, 1.5, t.size))
        z = _climb(rng, t, p["height"], rate, 3.0)
    elif kind == "orbit":
        x, y = sx + p["radius"] * np.cos(p["omega"] * t), sy + p["radius"] * np.sin(p["omega"] * t)
        z = _climb(rng, t, p["height"], rate, 3.0)
    elif kind == "survey":
        phase = s * p["legs"]
        x = sx + p["width"] * np.where(np.floor(phase) % 2 == 0, phase % 1, 1 - phase % 1)
        y = sy + 25 * np.floor(phase)
        z = _climb(rng, t, p["height"], rate)
    elif kind == "delivery":
        x, y = sx + p["dist"] * s * np.cos(p["heading"]), sy + p["dist"] * s * np.sin(p["heading"])
        z = _climb(rng, t, p["height"], rate) * np.clip((1 - s) / 0.1, 0, 1)  # lands at the end
    elif kind == "recon":
        ang = p["angle"] + 2 * np.pi * s * p["turns"]
        x, y = sx + p["radius"] * np.cos(ang), sy + p["radius"] * np.sin(ang)
        z = _climb(rng, t, p["height"], rate, 4.0)
    elif kind == "incursion":
        x0, y0 = sx + p["dist"] * np.cos(p["angle"]), sy + p["dist"] * np.sin(p["angle"])
        x, y, _ = _toward(x0, y0, sx, sy, t, p["speed"])
        x = x + np.cumsum(rng.normal(0, 3, t.size))
        y = y + np.cumsum(rng.normal(0, 3, t.size))
        z = _climb(rng, t, p["height"], rate)
    else:
        x0, y0 = sx + p["dist"] * np.cos(p["angle"]), sy + p["dist"] * np.sin(p["angle"])
        x, y, arrived = _toward(x0, y0, sx, sy, t, p["speed"])
        z = _climb(rng, t, p["height"], p["ascent"], 3.0)
        z = np.where(arrived, z * 0.25, z)
    return x, y, np.maximum(z, 0.0)


def _score_terms(city: City, x: np.ndarray, y: np.ndarray, z: np.ndarray, t: np.ndarray) -> float:
    from .features.asset import asset_features

    av = asset_features(city, x, y)
    inside, _ = city.nofly_distance(x, y)
    high = [(sx, sy, v) for sx, sy, v in city.sites.values() if v >= HIGH_VALUE]
    if high:
        d = np.stack([np.hypot(x - sx, y - sy) for sx, sy, _ in high])      # (sites, points)
        value = np.array([v for _, _, v in high]) / 100.0
        exposure = float(((d < 500) * value[:, None]).max(axis=0).mean())  # value-weighted time near
        reached = float(value[d.min(axis=1) < 200].max(initial=0.0))        # flew over / onto it
    else:
        exposure = reached = 0.0
    dt = np.diff(t)
    speed = np.divide(np.hypot(np.diff(x), np.diff(y)), dt, out=np.zeros_like(dt), where=dt > 0)
    score = 1.0 + 6.0 * exposure + 2.0 * reached + 1.5 * np.clip((av["av_max"] - 40) / 60, 0, 1)
    score += 1.0 * float(inside.any())
    score += 1.0 * (z.max() > 120) + 0.5 * (np.median(speed) > 6 if speed.size else 0)
    return float(score)


def clean_score(city: City, tau: Trajectory) -> float:
    """The annotation model's noiseless threat score (unrounded, >= 1) of a whole flight."""
    x, y = city.projection.to_xy(tau.lat, tau.lon)
    return _score_terms(city, x, y, tau.alt, tau.t)


def noisy_score(clean: float | np.ndarray, rng, noise: float = ANNOTATOR_NOISE):
    """One annotator's score: ``clip(round(clean + N(0, noise)), 1, 10)``."""
    clean = np.asarray(clean, float)
    out = np.clip(np.rint(clean + rng.normal(0, noise, clean.shape)), 1, 10)
    return float(out) if out.ndim == 0 else out


def annotate(city: City, x: np.ndarray, y: np.ndarray, z: np.ndarray, t: np.ndarray, rng,
             noise: float = ANNOTATOR_NOISE) -> float:
    """Threat score 1-10 of a track (metres): :func:`clean_score`'s terms + N(0, noise), rounded."""
    return noisy_score(_score_terms(city, x, y, z, t), rng, noise)


def simulate_flights(n: int = 300, *, city: City | None = None, seed: int = 0, median_dt: float = 12.7,
                     n_drones: int | None = None, behaviour_mix=None,
                     noise: float = ANNOTATOR_NOISE) -> SimulatedFlights:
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
    trajs, scores, kinds, clean = [], [], [], []
    for i in range(n):
        kind = BEHAVIOURS[rng.choice(len(BEHAVIOURS), p=mix)]
        d = int(rng.integers(n_drones))
        model = str(drone_models[d])
        ascent = float(city.catalogue.get(model, {}).get("MaximumAscentSpeed", 5.0))
        plan = _plan(rng, kind, city, ascent if np.isfinite(ascent) else 5.0)
        duration = float(np.clip(rng.gamma(4.0, 100.0), 60, 720))
        if plan.get("arrival") is not None:  # a mission flight lasts until it has reached its target
            duration = float(np.clip(max(duration, plan["arrival"] + rng.uniform(30, 120)), 60, 720))
        t = _sample_times(rng, duration, median_dt)
        if t.size < 3:
            t = np.array([0.0, duration / 2, duration])
        x, y, z = _path(plan, t, rng)
        lat, lon = city.projection.to_latlon(x, y)
        trajs.append(Trajectory(t=t, lat=lat, lon=lon, alt=z, drone_id=f"SIM{d:04d}", model=model,
                                channel=int(rng.random() < 0.02), flight_id=f"sim-{i:05d}"))
        clean.append(_score_terms(city, x, y, z, t))
        scores.append(noisy_score(clean[-1], rng, noise))
        kinds.append(kind)
    return SimulatedFlights(trajs, np.asarray(scores), kinds, city, np.asarray(clean))
