"""Norm features (new category): which airspace rules a flight breaks, and when.

Every observed point becomes an agent of the engine's rule set ``norms/airspace.norms``
(no-fly zone, altitude > 120 m, low over a crowded area, near a protected site, speed > 19 m/s)
with its state facts; one engine call (least status set with explanations) tells which rules
forbid ``fly(P)`` at which points. Per rule and for any rule: the count of violating points,
the time of the first violation (NaN if none: explicit missing) and the share of points in
violation.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..trajectory import Trajectory
from ._common import NAN

RULES_FILE = Path(str(resources.files("norms").joinpath("airspace.norms")))
RULES = ("nofly", "altitude", "crowd", "site", "speed")
COLUMNS = tuple(f"norm_{r}_{k}" for r in (*RULES, "any") for k in ("count", "first_s", "share"))


@lru_cache(maxsize=4)
def airspace_program(path: str = str(RULES_FILE)):
    import engine

    return engine.load(path)


def point_facts(tau: Trajectory, city) -> dict[str, list[list]]:
    """State facts of every point (see the header of airspace.norms)."""
    from .speed import segment_speeds_kms  # noqa: F401  (same definition of speed)
    from ..geo import segment_lengths_m

    n = len(tau)
    ids = [f"p{i}" for i in range(n)]
    x, y = city.projection.to_xy(tau.lat, tau.lon)
    inside, _ = city.nofly_distance(x, y)
    value = city.value_at(x, y)
    near = np.zeros(n, bool)
    for sx, sy, v in city.sites.values():
        if v >= 80:
            near |= np.hypot(x - sx, y - sy) < 200
    speed = np.zeros(n)
    if n > 1:
        dt = np.diff(tau.t)
        d = segment_lengths_m(tau.lat, tau.lon, tau.alt)
        speed[1:] = np.divide(d, dt, out=np.zeros_like(d), where=dt > 0)
    return {
        "point": [[p] for p in ids],
        "in_nofly": [[ids[i]] for i in np.flatnonzero(inside)],
        "altitude": [[ids[i], int(round(tau.alt[i]))] for i in range(n)],
        "speed": [[ids[i], int(round(10 * speed[i]))] for i in range(1, n)],
        "asset_value": [[ids[i], int(round(value[i]))] for i in range(n)],
        "near_site": [[ids[i]] for i in np.flatnonzero(near)],
    }


def norm_features(tau: Trajectory, city, program=None) -> dict[str, float]:
    n = len(tau)
    if city is None or n == 0:
        return dict.fromkeys(COLUMNS, NAN)
    prog = program or airspace_program()
    ans = prog.solve(point_facts(tau, city), mode="lss", explain=True)
    hits = {r: np.zeros(n, bool) for r in RULES}
    for i in range(n):
        a = ans.agents.get(f"p{i}")
        for reason in ((a.sources or {}).get(f"F fly(p{i})", []) if a is not None else []):
            rule = reason.split(" ", 1)[0]
            if rule in hits:
                hits[rule][i] = True
    hits["any"] = np.any([hits[r] for r in RULES], axis=0)
    out = {}
    for r, h in hits.items():
        out[f"norm_{r}_count"] = float(h.sum())
        out[f"norm_{r}_first_s"] = float(tau.t[np.argmax(h)]) if h.any() else NAN
        out[f"norm_{r}_share"] = float(h.mean())
    return out
