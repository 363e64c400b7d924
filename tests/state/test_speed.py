"""Generated flights' time stamps: a real training flight's segment speeds, log-normal."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from state.speed import SpeedModel, default_speed_model, fit_speed_model


@settings(max_examples=20, deadline=None)
@given(st.floats(0.0005, 0.01), st.floats(0.1, 1.5), st.integers(0, 2**16))
def test_segment_speeds_have_the_donor_flights_mean_and_std(mean, cv, seed):
    model = SpeedModel({1: np.array([[mean, cv * mean]])})
    step = np.full(40000, 30.0)
    t = model.timestamps(step, 1, np.random.default_rng(seed))
    speed_kms = step / np.diff(t) / 1000
    assert t[0] == 0 and (np.diff(t) > 0).all()
    assert speed_kms.mean() == pytest.approx(mean, rel=0.05)
    assert speed_kms.std() == pytest.approx(cv * mean, rel=0.12)


def test_each_flight_takes_one_donor_of_its_own_class():
    model = SpeedModel({0: np.array([[0.001, 0.0]]), 1: np.array([[0.004, 0.0], [0.008, 0.0]])})
    rng = np.random.default_rng(0)
    step = np.full(5, 10.0)
    assert np.allclose(step / np.diff(model.timestamps(step, 0, rng)), 1.0)  # 0.001 km/s = 1 m/s
    seen = {round(float(np.mean(step / np.diff(model.timestamps(step, 1, rng)))), 6) for _ in range(40)}
    assert seen == {4.0, 8.0}


def test_a_class_without_real_flights_falls_back_to_the_seed_mean_speed():
    t = SpeedModel({0: np.zeros((0, 2))}).timestamps(np.array([8.36 / 3.6]), 0, np.random.default_rng(0))
    assert t[-1] == pytest.approx(1.0)


def test_the_default_model_reads_the_training_flights_only():
    from dews.data import load_hague

    from state.data import load_shapes

    model = default_speed_model()
    shapes = load_shapes()
    df = load_hague()
    test_ids = shapes.ids[shapes.test]
    only_test = fit_speed_model(train_ids=test_ids)
    assert sum(len(v) for v in model.flights.values()) <= len(shapes.train)
    assert len(model.flights[1]) > 10 and len(model.flights[0]) > 100
    # every donor is a training flight's (sp_mean, sp_std) row, none a test flight's
    train_rows = df[df["id"].astype(int).isin(shapes.ids[shapes.train])][["sp_mean", "sp_std"]].to_numpy(float)
    pairs = {tuple(r) for r in train_rows}
    assert all(tuple(r) in pairs for c in (0, 1) for r in model.flights[c])
    assert sum(len(v) for v in only_test.flights.values()) <= len(test_ids)
