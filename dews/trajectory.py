"""Trajectories (section 2.3): time-stamped points (lat, lon, alt, t) of one drone flight,
with the drone's id, model and communication channel; readers for CSV, GeoJSON and Parquet;
the temporal restriction ``tr(tau, j)``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterator

import numpy as np
import pandas as pd

from .data import DewsDataError

__all__ = ["Trajectory", "tr", "read_trajectories", "write_csv"]

_ALIASES = {
    "t": ("t", "time", "timestamp", "datetime"),
    "lat": ("lat", "latitude"),
    "lon": ("lon", "lng", "long", "longitude"),
    "alt": ("alt", "altitude", "height", "height above take-off", "height_above_takeoff"),
    "drone_id": ("drone_id", "serial", "drone", "device_id"),
    "model": ("model", "vehicle_model", "drone_model"),
    "channel": ("channel", "communication_channel", "source_type"),
    "flight_id": ("flight_id", "trajectory_id", "track_id", "id"),
}


#: Bound on |t| (s) and |alt| (m) of a trajectory point: far beyond any flight, and small enough
#: that the features' differences, squares and sums of them stay finite (no overflow).
MAX_TIME_OR_ALTITUDE = 1e12


@dataclass(frozen=True)
class Trajectory:
    """One flight. ``t`` is seconds since the flight's first point (non-decreasing).

    ``channel`` is 0 for radio frequency (RF), 1 otherwise (Wi-Fi, cellular), as in the real table.
    """

    t: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    alt: np.ndarray
    drone_id: str = "unknown"
    model: str = "Unknown model"
    channel: int = 0
    flight_id: str = ""
    start: pd.Timestamp | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        arrays = [np.asarray(getattr(self, k), dtype=np.float64) for k in ("t", "lat", "lon", "alt")]
        n = arrays[0].shape
        if any(a.ndim != 1 or a.shape != n for a in arrays):
            raise DewsDataError("trajectory arrays t, lat, lon, alt must be 1-D and of equal length")
        if any(np.isnan(a).any() for a in arrays):
            raise DewsDataError("trajectory has missing coordinates or times")
        if any((np.abs(a) > MAX_TIME_OR_ALTITUDE).any() for a in (arrays[0], arrays[3])):
            raise DewsDataError(f"trajectory times and altitudes must be finite and within +-{MAX_TIME_OR_ALTITUDE:g} "
                                "(seconds, metres)")
        if n[0] and (np.abs(arrays[1]).max() > 90 or np.abs(arrays[2]).max() > 180):
            raise DewsDataError("latitude must be within [-90, 90] and longitude within [-180, 180]")
        if n[0] > 1 and np.any(np.diff(arrays[0]) < 0):
            raise DewsDataError("trajectory times must be non-decreasing")
        for k, a in zip(("t", "lat", "lon", "alt"), arrays):
            a.setflags(write=False)
            object.__setattr__(self, k, a)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def restrict(self, j: float) -> "Trajectory":
        """``tr(tau, j)``: the points observed within the first ``j`` seconds (``t_i <= j``)."""
        n = int(np.searchsorted(self.t, j, side="right"))
        return replace(self, t=self.t[:n], lat=self.lat[:n], lon=self.lon[:n], alt=self.alt[:n])

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"flight_id": self.flight_id, "t": self.t, "lat": self.lat, "lon": self.lon,
                             "alt": self.alt, "drone_id": self.drone_id, "model": self.model,
                             "channel": self.channel})


def tr(tau: Trajectory, j: float) -> Trajectory:
    """Temporal restriction of section 2.3 (see :meth:`Trajectory.restrict`)."""
    return tau.restrict(j)


def _column(df: pd.DataFrame, key: str, required: bool = True) -> str | None:
    lower = {c.lower(): c for c in df.columns}
    for name in _ALIASES[key]:
        if name in lower:
            return lower[name]
    if required:
        raise DewsDataError(f"trajectory table lacks a {key!r} column (accepted names: {', '.join(_ALIASES[key])})")
    return None


def _channel(v) -> int:
    if isinstance(v, str):
        return 0 if v.strip().upper() == "RF" else 1
    return int(v) if pd.notna(v) else 0


def _from_frame(df: pd.DataFrame, source: str) -> list[Trajectory]:
    if len(df) == 0:
        raise DewsDataError(f"{source}: no trajectory points")
    ct, cla, clo, cal = (_column(df, k) for k in ("t", "lat", "lon", "alt"))
    cid, cmod, cch, cfl = (_column(df, k, required=False) for k in ("drone_id", "model", "channel", "flight_id"))
    groups = df.groupby(cfl, sort=False) if cfl else [(Path(source).stem, df)]
    out = []
    for fid, g in groups:
        t_raw = g[ct]
        start = None
        if pd.api.types.is_numeric_dtype(t_raw):
            t = t_raw.to_numpy(dtype=float)
        else:
            ts = pd.to_datetime(t_raw, errors="coerce", utc=True)
            if ts.isna().any():
                raise DewsDataError(f"{source}: flight {fid}: {int(ts.isna().sum())} unparsable timestamps")
            start = ts.min()
            t = (ts - start).dt.total_seconds().to_numpy()
        if np.isinf(t).any():  # before the shift to the first time: inf - inf would read as missing
            raise DewsDataError(f"{source}: flight {fid}: trajectory times must be finite")
        order = np.argsort(t, kind="stable")
        t = t[order] - t[order][0]
        vals = {k: pd.to_numeric(g[c], errors="coerce").to_numpy(dtype=float)[order]
                for k, c in (("lat", cla), ("lon", clo), ("alt", cal))}
        first = g.iloc[0]
        out.append(Trajectory(
            t=t, **vals,
            drone_id=str(first[cid]) if cid else "unknown",
            model=str(first[cmod]) if cmod else "Unknown model",
            channel=_channel(first[cch]) if cch else 0,
            flight_id=str(fid), start=start,
        ))
    return out


def _from_geojson(path: Path) -> list[Trajectory]:
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DewsDataError(f"{path}: not valid GeoJSON ({exc})") from None
    feats = data.get("features", [data]) if isinstance(data, dict) else []
    lines = [f for f in feats if (f.get("geometry") or {}).get("type") == "LineString"]
    if lines:  # one LineString per flight, coordinates [lon, lat, alt], properties.times
        out = []
        for i, f in enumerate(lines):
            coords = np.asarray(f["geometry"]["coordinates"], dtype=float)
            props = f.get("properties") or {}
            times = props.get("times") or props.get("t")
            if times is None or len(times) != len(coords) or coords.shape[1] < 3:
                raise DewsDataError(f"{path}: LineString {i} needs [lon, lat, alt] coordinates and equal-length properties.times")
            frame = pd.DataFrame({"t": times, "lon": coords[:, 0], "lat": coords[:, 1], "alt": coords[:, 2],
                                  "flight_id": props.get("flight_id", f"{path.stem}-{i}"),
                                  "drone_id": props.get("drone_id", "unknown"),
                                  "model": props.get("model", "Unknown model"),
                                  "channel": props.get("channel", 0)})
            out += _from_frame(frame, str(path))
        return out
    rows = []
    for f in feats:  # Point features with properties (time, alt, ...)
        g = f.get("geometry") or {}
        if g.get("type") != "Point":
            continue
        c = g["coordinates"]
        props = dict(f.get("properties") or {})
        props.setdefault("alt", c[2] if len(c) > 2 else np.nan)
        rows.append({"lon": c[0], "lat": c[1], **props})
    if not rows:
        raise DewsDataError(f"{path}: no Point or LineString features")
    return _from_frame(pd.DataFrame(rows), str(path))


def read_trajectories(path: str | Path, *, skip: tuple[str, ...] = ("scores.csv",)) -> list[Trajectory]:
    """Read flights from a CSV, Parquet or GeoJSON file, or from every such file in a folder.

    Tables: one row per point with columns t/timestamp, lat, lon, alt (aliases accepted) and
    optionally flight_id, drone_id/serial, model, channel. GeoJSON: LineStrings with
    ``properties.times``, or Points with time and alt properties. In a folder, files named in
    ``skip`` (the scores file) are not read.
    """
    p = Path(path)
    if p.is_dir():
        files = sorted(f for f in p.iterdir()
                       if f.suffix.lower() in (".csv", ".parquet", ".pq", ".geojson", ".json") and f.name not in skip)
        if not files:
            raise DewsDataError(f"{p}: no trajectory files (.csv, .parquet, .geojson)")
        return [t for f in files for t in read_trajectories(f)]
    if not p.is_file():
        raise DewsDataError(f"trajectory file {p} does not exist")
    suffix = p.suffix.lower()
    if suffix in (".geojson", ".json"):
        return _from_geojson(p)
    try:
        df = pd.read_parquet(p) if suffix in (".parquet", ".pq") else pd.read_csv(p)
    except Exception as exc:
        raise DewsDataError(f"cannot read trajectories from {p}: {exc}") from None
    return _from_frame(df, str(p))


def write_csv(trajectories: list[Trajectory], path: str | Path) -> Path:
    p = Path(path)
    pd.concat([t.to_frame() for t in trajectories]).to_csv(p, index=False)
    return p


def iter_windows(tau: Trajectory, windows) -> Iterator[tuple[float, Trajectory]]:
    for j in windows:
        yield j, tau.restrict(j)
