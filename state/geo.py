"""The geographic tensor ``F`` of a region (seed section 3.4.1), rasterised at 128x128 from
DEWS's city model (``dews.city``: the built-in city, a synthetic one, an OSM extract).

DEWS's city carries an asset-value raster (1-100) and no-fly polygons, nothing else, so the
channels are what that model can give (docs/state.md says what each stands in for):

0. ``nfz``: 1 inside a no-fly zone (cell centre), else 0.
1. ``population``: a smoothed asset map (Gaussian, 300 m), a stand-in for population density,
   which the city model does not hold (built-up value is densest where people are).
2. ``asset``: asset value / 100.
3. ``street``: 1 on OSM road cells (value ``dews.city.OSM_ROAD`` in an OSM city); all 0 in the
   synthetic city, which has no streets.
4. ``land_use``: the OSM valuation class of the cell (background, road, building, civic,
   health/commercial, critical site) scaled to 0..1.

The unseen-region protocol splits a city into ``k x k`` square sub-regions (:func:`sub_regions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .data import GRID, StateDataError

__all__ = ["CHANNELS", "Region", "city_region", "parse_region", "pixel_to_xy", "region_tensor", "sub_region_names",
           "sub_regions"]

CHANNELS = ("nfz", "population", "asset", "street", "land_use")
POPULATION_SIGMA_M = 300.0
_LAND_USE_EDGES = np.array([5.0 + 1e-9, 15.0 + 1e-9, 40.0 + 1e-9, 55.0 + 1e-9, 80.0 - 1e-9])


@dataclass(frozen=True)
class Region:
    """A square window of a city: lower-left corner (metres, the city's local frame) and side."""

    name: str
    x0: float
    y0: float
    side_m: float

    @property
    def cell_m(self) -> float:
        return self.side_m / GRID


def city_region(city) -> Region:
    """The largest square of the city's mapped area, centred."""
    x0, y0, x1, y1 = city.extent
    side = min(x1 - x0, y1 - y0)
    return Region("all", (x0 + x1 - side) / 2, (y0 + y1 - side) / 2, side)


def sub_region_names(k: int = 4) -> list[str]:
    """``rROW-COL`` for the ``k x k`` sub-regions, row by row (row 0 = south)."""
    return [f"r{i}-{j}" for i in range(k) for j in range(k)]


def sub_regions(city, k: int = 4) -> list[Region]:
    """The city's square split into ``k x k`` sub-regions named ``rROW-COL`` (row 0 = south)."""
    whole = city_region(city)
    side = whole.side_m / k
    return [Region(name, whole.x0 + (n % k) * side, whole.y0 + (n // k) * side, side)
            for n, name in enumerate(sub_region_names(k))]


def parse_region(city, spec: str | None, *, k: int = 4) -> Region:
    """``None``/``all`` (the whole city), a sub-region name ``rI-J``, or ``X0,Y0,SIDE`` in metres;
    a window reaching outside the city's mapped area is refused in words."""
    if spec in (None, "", "all"):
        return city_region(city)
    named = {r.name: r for r in sub_regions(city, k)}
    if spec in named:
        return named[spec]
    try:
        x0, y0, side = (float(v) for v in spec.split(","))
    except ValueError:
        raise StateDataError(f"bad region {spec!r}: use all, a sub-region r0-0 .. r{k - 1}-{k - 1}, "
                             "or X0,Y0,SIDE in metres") from None
    ex0, ey0, ex1, ey1 = city.extent
    if not (np.isfinite([x0, y0, side]).all() and side > 0):
        raise StateDataError(f"bad region {spec!r}: the corner must be finite and the side positive")
    if x0 < ex0 or y0 < ey0 or x0 + side > ex1 or y0 + side > ey1:
        raise StateDataError(f"region {spec!r} lies outside the city {city.name!r} "
                             f"(x {ex0:.0f}..{ex1:.0f}, y {ey0:.0f}..{ey1:.0f} m)")
    return Region(spec, x0, y0, side)


def pixel_to_xy(region: Region, rows, cols) -> tuple[np.ndarray, np.ndarray]:
    """Centres of pixels (row 0 = north edge, as images are drawn) in the city's metres."""
    c = region.cell_m
    x = region.x0 + (np.asarray(cols, float) + 0.5) * c
    y = region.y0 + region.side_m - (np.asarray(rows, float) + 0.5) * c
    return x, y


def region_tensor(city, region: Region) -> np.ndarray:
    """``F`` of ``region``: float32 (len(CHANNELS), 128, 128), each channel in [0, 1]."""
    import shapely
    from scipy.ndimage import gaussian_filter

    from dews.city import OSM_ROAD

    rows, cols = np.mgrid[0:GRID, 0:GRID]
    x, y = pixel_to_xy(region, rows, cols)
    asset = city.value_at(x.ravel(), y.ravel()).reshape(GRID, GRID)
    nfz = np.zeros((GRID, GRID))
    if city.nofly:
        nfz = shapely.contains_xy(shapely.union_all(city.nofly), x, y).astype(float)
    population = gaussian_filter(asset, POPULATION_SIGMA_M / region.cell_m, mode="nearest")
    street = (asset == OSM_ROAD).astype(float) if city.mapped is not None else np.zeros_like(asset)
    land_use = np.digitize(asset, _LAND_USE_EDGES) / len(_LAND_USE_EDGES)
    return np.stack([nfz, population / 100.0, asset / 100.0, street, land_use]).astype(np.float32)


def asset_map(tensor: np.ndarray) -> np.ndarray:
    """The asset values (1..100) of a tensor from :func:`region_tensor` (for JSD-AV)."""
    return np.asarray(tensor)[CHANNELS.index("asset")] * 100.0
