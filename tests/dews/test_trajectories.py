"""Trajectory model, readers, features, simulation and streaming."""

import json

import numpy as np
import pandas as pd
import pytest

from dews.city import capability_catalogue, synthetic_city
from dews.data import DewsDataError, load_hague
from dews.features import FEATURE_ORDER, TRAJECTORY_COLUMNS, extract, extract_table
from dews.geo import haversine_m
from dews.simulate import BEHAVIOURS, simulate_flights
from dews.stream import Assessor
from dews.trajectory import Trajectory, read_trajectories, tr, write_csv


@pytest.fixture(scope="module")
def city():
    return synthetic_city(0)


@pytest.fixture(scope="module")
def sim(city):
    return simulate_flights(60, city=city, seed=1)


def _line(n=60, dt=12.0):
    t = np.arange(n) * dt
    return Trajectory(t, 52.08 + 1e-5 * t, 4.30 + 1e-5 * t, 40 + 0.1 * t, drone_id="d1", model="Mini 2")


def test_haversine_known_distance_and_zero():
    assert haversine_m(52.0, 4.0, 53.0, 4.0) == pytest.approx(111_195, rel=1e-3)
    assert haversine_m(52.0, 4.0, 52.0, 4.0) == 0.0


def test_temporal_restriction():
    tau = _line()
    part = tr(tau, 30)
    assert len(part) == 3 and part.t.max() <= 30
    assert len(tr(tau, 0)) == 1 and len(tr(tau, 1e9)) == len(tau)
    with pytest.raises(DewsDataError, match="non-decreasing"):
        Trajectory(np.array([0.0, 2, 1]), np.zeros(3), np.zeros(3), np.zeros(3))


def test_features_use_the_real_table_names(city):
    real = set(load_hague().columns)
    f = extract(_line(), city)
    base = [c for c in TRAJECTORY_COLUMNS if not c.startswith("av_")]
    assert set(base) <= real and set(FEATURE_ORDER) - set(TRAJECTORY_COLUMNS) <= real
    assert {"av_max", "av_r50_b1", "av_r1000_b10", "av_r250_mean", "av_r1000_std"} <= set(f)
    assert sum(f[f"h_b{k}"] for k in range(10)) == pytest.approx(1.0)
    assert sum(f[f"av_r250_b{k}"] for k in range(1, 11)) == pytest.approx(1.0)
    assert f["Weight"] == capability_catalogue()["Mini 2"]["Weight"]


def test_short_windows_give_explicit_missing_values(city):
    one = extract(tr(_line(), 5), city)  # a 5 s window, 12 s sampling: one point
    assert one["n_records"] == 1
    for c in ("duration", "distance", "sp_mean", "sp_std", "sp_b0", "h_std"):
        assert np.isnan(one[c]), c
    assert one["h_mean"] == 40.0
    repeated = Trajectory(np.zeros(3), np.full(3, 52.08), np.full(3, 4.3), np.full(3, 10.0))
    assert np.isnan(extract(repeated, city)["sp_mean"])  # dt = 0 guarded, no inf / zero


def test_readers_round_trip(tmp_path, sim):
    flights = sim.trajectories[:3]
    write_csv(flights, tmp_path / "f.csv")
    back = read_trajectories(tmp_path / "f.csv")
    assert [b.flight_id for b in back] == [f.flight_id for f in flights]
    np.testing.assert_allclose(back[1].lat, flights[1].lat)
    pd.read_csv(tmp_path / "f.csv").to_parquet(tmp_path / "f.parquet")
    assert len(read_trajectories(tmp_path / "f.parquet")) == 3
    f = flights[0]
    gj = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {
        "times": f.t.tolist(), "drone_id": f.drone_id, "model": f.model},
        "geometry": {"type": "LineString", "coordinates": np.c_[f.lon, f.lat, f.alt].tolist()}}]}
    (tmp_path / "g.geojson").write_text(json.dumps(gj))
    g = read_trajectories(tmp_path / "g.geojson")[0]
    np.testing.assert_allclose(g.alt, f.alt)
    assert len(read_trajectories(tmp_path)) == 3 + 3 + 1
    (tmp_path / "bad.csv").write_text("x,y\n1,2\n")
    with pytest.raises(DewsDataError, match="lacks a 't' column"):
        read_trajectories(tmp_path / "bad.csv")


def test_simulation_has_all_behaviours_and_threat_follows_behaviour(city):
    s = simulate_flights(150, city=city, seed=2)
    assert set(s.behaviours) == set(BEHAVIOURS)
    by = pd.DataFrame({"b": s.behaviours, "s": s.scores}).groupby("b").s.mean()
    assert by[["attack", "incursion"]].min() > by[["hover", "survey"]].max()
    assert s.scores.min() >= 1 and s.scores.max() <= 10
    dts = np.concatenate([np.diff(t.t) for t in s.trajectories])
    assert 8 < np.median(dts) < 18 and dts.std() > 1  # irregular, ~12.7 s median like the real tracks


def test_extract_table_history_uses_only_the_past(sim):
    df = extract_table(sim.trajectories, sim.city, scores=sim.scores)
    assert df["cross_sim_k0"].isna().iloc[0] and not df["cross_sim_k0"].isna().iloc[-1]
    changed = sim.scores.copy()
    changed[-1] = 11 - changed[-1]
    df2 = extract_table(sim.trajectories, sim.city, scores=changed)
    cols = [c for c in df.columns if "threat_k" in c]
    pd.testing.assert_frame_equal(df[cols], df2[cols])


def test_assessor_matches_batch_features(sim):
    tau = sim.trajectories[5]
    a = Assessor(None, sim.city, drone_model=tau.model, channel=tau.channel)
    for p in zip(tau.t, tau.lat, tau.lon, tau.alt):
        a.update(p)
    batch = extract(tau, sim.city)
    live = a.features()
    for c in TRAJECTORY_COLUMNS:
        assert live[c] == pytest.approx(batch[c], rel=1e-6, abs=1e-9, nan_ok=True), c


def test_norm_features_from_the_engine(sim):
    from dews.data import feature_category
    from dews.features.norm import COLUMNS, norm_features

    kinds = np.array(sim.behaviours)
    rows = [norm_features(t, sim.city) for t in sim.trajectories]
    assert all(set(r) == set(COLUMNS) for r in rows)
    assert {feature_category(c) for c in COLUMNS} == {"norm"}
    nofly = np.array([r["norm_nofly_count"] for r in rows])
    assert nofly[kinds == "incursion"].mean() > nofly[kinds == "hover"].mean()
    clean = [r for r in rows if r["norm_any_count"] == 0]
    assert clean and all(np.isnan(r["norm_any_first_s"]) and r["norm_any_share"] == 0 for r in clean)
    df = extract_table(sim.trajectories[:5], sim.city, scores=sim.scores[:5], norms=True)
    assert "norm_site_share" in df.columns


def test_city_from_geojson_and_catalogue(tmp_path):
    def square(lon, lat, d):
        return [[[lon - d, lat - d], [lon + d, lat - d], [lon + d, lat + d], [lon - d, lat + d], [lon - d, lat - d]]]

    assets = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"value": 20}, "geometry": {"type": "Polygon", "coordinates": square(4.30, 52.08, 0.01)}},
        {"type": "Feature", "properties": {"value": 95}, "geometry": {"type": "Polygon", "coordinates": square(4.30, 52.08, 0.001)}}]}
    nofly = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": square(4.305, 52.08, 0.001)}}]}
    (tmp_path / "a.geojson").write_text(json.dumps(assets))
    (tmp_path / "n.geojson").write_text(json.dumps(nofly))
    from dews.city import City

    c = City.from_geojson(tmp_path / "a.geojson", tmp_path / "n.geojson", cell_m=25)
    x, y = c.projection.to_xy(np.array([52.08, 52.087, 52.08]), np.array([4.30, 4.30, 4.305]))
    np.testing.assert_array_equal(c.value_at(x, y), [95, 20, 20])
    inside, dist = c.nofly_distance(x, y)
    assert inside.tolist() == [False, False, True] and dist[0] == pytest.approx(4.004 * 68.6, rel=0.05)
    cat = capability_catalogue()
    assert len(cat) == 18 and cat["Mavic 3"]["MaxFlightTime"] > 0
