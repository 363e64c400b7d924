"""Altitude profiling (seed section 3.4.3.2): the altitude of waypoint j of a generated
trajectory is drawn from the real per-class normal distribution at its relative position
(``data/state-hague/altitude_profiles.json``: mean and std at 100 positions, interpolated)."""

from __future__ import annotations

import numpy as np

from .data import AltitudeProfiles

__all__ = ["sample_altitudes"]


def sample_altitudes(profiles: AltitudeProfiles, theta: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """``m`` altitudes (metres, >= 0) for a trajectory of class ``theta`` (1 threatening, 0 safe)."""
    if m == 0:
        return np.zeros(0)
    position = np.linspace(0.0, 100.0, m) if m > 1 else np.zeros(1)
    mean = np.interp(position, profiles.x, profiles.mean[int(theta)])
    std = np.interp(position, profiles.x, profiles.std[int(theta)])
    return np.maximum(0.0, rng.normal(mean, std))
