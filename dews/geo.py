"""Geodesy in one place: haversine distances and a local metric projection (numpy)."""

from __future__ import annotations

import numpy as np

__all__ = ["EARTH_RADIUS_M", "haversine_m", "segment_lengths_m", "LocalProjection"]

EARTH_RADIUS_M = 6_371_000.0


def haversine_m(lat1, lon1, lat2, lon2) -> np.ndarray:
    """Great-circle distance in metres between arrays of points (degrees)."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dphi = p2 - p1
    dlmb = np.radians(np.asarray(lon2) - np.asarray(lon1))
    a = np.sin(dphi / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dlmb / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def segment_lengths_m(lat, lon, alt=None) -> np.ndarray:
    """Length of each consecutive segment (haversine, plus the altitude change if given)."""
    lat, lon = np.asarray(lat, float), np.asarray(lon, float)
    h = haversine_m(lat[:-1], lon[:-1], lat[1:], lon[1:])
    if alt is None:
        return h
    dz = np.diff(np.asarray(alt, float))
    return np.sqrt(h**2 + dz**2)


class LocalProjection:
    """Equirectangular projection to metres around a reference point (good to ~0.1 % over a city)."""

    def __init__(self, lat0: float, lon0: float):
        self.lat0, self.lon0 = float(lat0), float(lon0)
        self._kx = np.radians(1.0) * EARTH_RADIUS_M * np.cos(np.radians(self.lat0))
        self._ky = np.radians(1.0) * EARTH_RADIUS_M

    def to_xy(self, lat, lon) -> tuple[np.ndarray, np.ndarray]:
        return (np.asarray(lon, float) - self.lon0) * self._kx, (np.asarray(lat, float) - self.lat0) * self._ky

    def to_latlon(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        return self.lat0 + np.asarray(y, float) / self._ky, self.lon0 + np.asarray(x, float) / self._kx
