"""The geographic tensor F from DEWS's city model, and regions."""

import numpy as np
import pytest

from state import geo
from state.data import StateDataError


def test_tensor_channels_are_in_unit_range_and_aligned_with_the_city(city):
    region = geo.city_region(city)
    f = geo.region_tensor(city, region)
    assert f.shape == (len(geo.CHANNELS), 128, 128) and f.dtype == np.float32
    assert f.min() >= 0 and f.max() <= 1
    rows, cols = np.mgrid[0:128:7, 0:128:7]
    x, y = geo.pixel_to_xy(region, rows.ravel(), cols.ravel())
    inside, _ = city.nofly_distance(x, y)
    np.testing.assert_array_equal(f[0][rows, cols].ravel() > 0.5, inside)
    np.testing.assert_allclose(geo.asset_map(f)[rows, cols].ravel(), city.value_at(x, y), rtol=1e-5)


def test_pixel_rows_run_north_to_south(city):
    region = geo.city_region(city)
    _, y_top = geo.pixel_to_xy(region, 0, 0)
    _, y_bottom = geo.pixel_to_xy(region, 127, 0)
    assert y_top > y_bottom


def test_sub_regions_tile_the_city_square(city):
    whole = geo.city_region(city)
    parts = geo.sub_regions(city, 4)
    assert len(parts) == 16 and len({p.name for p in parts}) == 16
    assert sum(p.side_m ** 2 for p in parts) == pytest.approx(whole.side_m ** 2)
    assert min(p.x0 for p in parts) == whole.x0 and max(p.x0 + p.side_m for p in parts) == pytest.approx(whole.x0 + whole.side_m)


def test_parse_region_accepts_names_and_windows_and_refuses_outside(city):
    assert geo.parse_region(city, None).name == "all"
    assert geo.parse_region(city, "r1-2").name == "r1-2"
    assert geo.parse_region(city, "-1000,-1000,500").side_m == 500
    with pytest.raises(StateDataError, match="outside the city"):
        geo.parse_region(city, "2800,0,500")
    with pytest.raises(StateDataError, match="bad region"):
        geo.parse_region(city, "middle")
    with pytest.raises(StateDataError, match="positive"):
        geo.parse_region(city, "0,0,-5")
