"""Basic features (Table A.1): n_records, duration, distance, communication_channel."""

from __future__ import annotations


from ..geo import segment_lengths_m
from ..trajectory import Trajectory
from ._common import NAN

COLUMNS = ("n_records", "duration", "distance", "communication_channel")


def basic_features(tau: Trajectory) -> dict[str, float]:
    """Distance in metres (haversine with altitude change); duration in seconds. Fewer than two
    points: duration and distance are missing (NaN), not zero."""
    n = len(tau)
    if n < 2:
        return {"n_records": n, "duration": NAN, "distance": NAN, "communication_channel": tau.channel}
    return {"n_records": n, "duration": float(tau.t[-1] - tau.t[0]),
            "distance": float(segment_lengths_m(tau.lat, tau.lon, tau.alt).sum()),
            "communication_channel": tau.channel}
