"""A city to protect: asset-value raster (values 1-100), no-fly-zone polygons, and the drone
capability catalogue keyed by model.

The raster lives in a local metric frame (``LocalProjection`` around the city centre), cell
size ``cell_m``. Assets can come from GeoJSON polygons with a ``value`` property (rasterised,
the highest value wins), no-fly zones from GeoJSON polygons. :func:`synthetic_city` builds a
small seeded city for tests and simulations; the capability catalogue is read from the real
Hague table (one row of specs per DJI model).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
import shapely
from shapely.geometry import Point, Polygon, box, shape
from shapely.strtree import STRtree

from .data import CAPABILITY_COLUMNS, DewsDataError, load_hague
from .geo import LocalProjection

__all__ = ["City", "synthetic_city", "capability_catalogue"]


def capability_catalogue(table: pd.DataFrame | None = None) -> dict[str, dict[str, float]]:
    """Model name -> capability specs (Table A.1), built from the real table."""
    df = load_hague() if table is None else table
    cat = {}
    for model, g in df.groupby("vehicle_model", sort=True):
        cat[str(model)] = {c: float(g[c].iloc[0]) for c in CAPABILITY_COLUMNS}
    return cat


@dataclass
class City:
    """Asset map + no-fly zones (local metres) + capability catalogue."""

    name: str
    projection: LocalProjection
    values: np.ndarray                # (ny, nx) asset values 1..100
    origin: tuple[float, float]       # (x0, y0) of cell (0, 0)'s lower-left corner, metres
    cell_m: float
    nofly: list[Polygon]              # in local metres
    catalogue: dict[str, dict[str, float]] = field(default_factory=dict)
    sites: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # name -> (x, y, value)

    @cached_property
    def _tree(self) -> STRtree | None:
        return STRtree(self.nofly) if self.nofly else None

    def disc_stats(self, radius_m: float) -> np.ndarray:
        """Cached per-cell asset statistics within ``radius_m`` (see ``features.asset``)."""
        cache = self.__dict__.setdefault("_disc_cache", {})
        if radius_m not in cache:
            from .features.asset import disc_stats

            cache[radius_m] = disc_stats(self.values, float(radius_m), self.cell_m)
        return cache[radius_m]

    def cells(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row, column and in-map mask of the raster cells under points (metres)."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.cell_m).astype(int)
        row = np.floor((np.asarray(y) - self.origin[1]) / self.cell_m).astype(int)
        ny, nx = self.values.shape
        ok = (row >= 0) & (row < ny) & (col >= 0) & (col < nx)
        return np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1), ok

    def value_at(self, x, y) -> np.ndarray:
        """Asset value under points (metres); 1 (lowest) outside the map."""
        r, c, ok = self.cells(x, y)
        return np.where(ok, self.values[r, c], 1.0)

    def nofly_distance(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(inside any zone, distance in metres to the nearest zone; 0 inside), via STRtree."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        if self._tree is None:
            return np.zeros(x.size, bool), np.full(x.size, np.nan)
        pts = shapely.points(x, y)
        _, dist = self._tree.query_nearest(pts, return_distance=True, all_matches=False)
        dist = np.asarray(dist, float)
        return dist <= 0.0, dist

    @classmethod
    def from_geojson(cls, assets: str | Path, nofly: str | Path | None = None, *, cell_m: float = 50.0,
                     name: str | None = None, catalogue: dict | None = None) -> "City":
        """Build a city from asset polygons (``properties.value`` 1-100) and no-fly polygons (lon/lat)."""
        def polys(path):
            try:
                data = json.loads(Path(path).read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise DewsDataError(f"cannot read GeoJSON {path}: {exc}") from None
            return [(shape(f["geometry"]), f.get("properties") or {}) for f in data.get("features", [])]

        aset = polys(assets)
        if not aset:
            raise DewsDataError(f"{assets}: no asset polygons")
        lon0, lat0 = np.mean([g.centroid.x for g, _ in aset]), np.mean([g.centroid.y for g, _ in aset])
        proj = LocalProjection(lat0, lon0)

        def to_xy(g):
            return shapely.transform(g, lambda c: np.c_[proj.to_xy(c[:, 1], c[:, 0])])

        aset_xy = [(to_xy(g), float(p.get("value", 1))) for g, p in aset]
        if any(not 1 <= v <= 100 for _, v in aset_xy):
            raise DewsDataError("asset values must lie in 1..100")
        x0, y0, x1, y1 = shapely.total_bounds([g for g, _ in aset_xy])
        nx, ny = int(np.ceil((x1 - x0) / cell_m)) + 1, int(np.ceil((y1 - y0) / cell_m)) + 1
        gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * cell_m, y0 + (np.arange(ny) + 0.5) * cell_m)
        values = np.ones((ny, nx))
        for g, v in sorted(aset_xy, key=lambda gv: gv[1]):
            values[shapely.contains_xy(g, gx, gy)] = v
        nf = [to_xy(g) for g, _ in polys(nofly)] if nofly else []
        return cls(name or Path(assets).stem, proj, values, (x0, y0), cell_m, nf,
                   catalogue if catalogue is not None else capability_catalogue())


def synthetic_city(seed: int = 0, *, size_m: float = 6000.0, cell_m: float = 50.0,
                   centre: tuple[float, float] = (52.08, 4.30)) -> City:
    """A small seeded city: low-value background, residential blocks, a centre, and high-value
    sites (government, police, hospital, utility), three of them ringed by no-fly zones."""
    rng = np.random.default_rng(seed)
    n = int(size_m / cell_m)
    half = size_m / 2
    gx, gy = np.meshgrid(-half + (np.arange(n) + 0.5) * cell_m, -half + (np.arange(n) + 0.5) * cell_m)
    r = np.hypot(gx, gy)
    values = 5 + 30 * np.exp(-(r / 1800.0) ** 2) + rng.uniform(0, 8, (n, n))
    blocks = rng.random((n // 4 + 1, n // 4 + 1)) < 0.35
    values += 15 * np.kron(blocks, np.ones((4, 4)))[:n, :n]
    kinds = [("government", 98), ("police", 90), ("hospital", 85), ("utility", 80), ("stadium", 70)]
    sites, nofly = {}, []
    for i, (kind, v) in enumerate(kinds):
        ang, dist = rng.uniform(0, 2 * np.pi), rng.uniform(600, 2000)
        sx, sy = dist * np.cos(ang), dist * np.sin(ang)
        sites[kind] = (float(sx), float(sy), float(v))
        values[np.hypot(gx - sx, gy - sy) < 120] = v
        if i < 3:
            nofly.append(Point(sx, sy).buffer(350.0))
    nofly.append(box(half - 900, -half, half, -half + 900))  # an airfield corner
    values = np.clip(values, 1, 100)
    return City("synthetic", LocalProjection(*centre), values, (-half, -half), cell_m, nofly,
                capability_catalogue(), sites)
