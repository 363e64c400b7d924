"""Correlated altitude profiles (state/altitude.py): each waypoint keeps the released per-class
mean and std (log-normal), successive waypoints are AR(1)-correlated with the length fitted on the training
flights, and the generated flights spread within a flight as the real training flights do."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from state import altitude as al
from state.data import AltitudeProfiles


@pytest.fixture(scope="module")
def fitted():
    return al.fit_altitude_model()


@pytest.fixture(scope="module")
def training():
    return al.training_altitude_stats()


def _high_flat(std: float = 10.0) -> AltitudeProfiles:
    """A profile far above 0, so the clip at 0 never acts and the AR(1) shows unaltered."""
    x = np.array([0.0, 100.0])
    return AltitudeProfiles(x, {c: np.full(2, 1000.0) for c in (0, 1)}, {c: np.full(2, std) for c in (0, 1)})


def _lag1(series: np.ndarray, centre: float = 1000.0) -> float:
    """Pooled lag-1 autocorrelation about the profile's own mean (demeaning each short series
    would bias it low by about (1 + 4 phi) / m)."""
    z = series - centre
    return float((z[:, 1:] * z[:, :-1]).sum() / np.sqrt((z[:, 1:] ** 2).sum() * (z[:, :-1] ** 2).sum()))


def test_lag1_autocorrelation_is_the_fitted_one_and_independent_draws_have_none():
    model = al.AltitudeModel(_high_flat(), {0: 1.07, 1: 0.0})
    rng = np.random.default_rng(0)
    m = 25
    correlated = np.stack([al.sample_altitudes(model, 0, m, rng) for _ in range(800)])
    independent = np.stack([al.sample_altitudes(model, 1, m, rng) for _ in range(800)])
    assert _lag1(correlated) == pytest.approx(al.lag1_correlation(1.07, m), abs=0.02)
    assert abs(_lag1(independent)) < 0.1


def test_each_waypoint_keeps_the_released_mean_and_std():
    model = al.AltitudeModel(_high_flat(std=30.0), {0: 0.5, 1: 0.5})
    rng = np.random.default_rng(1)
    draws = np.stack([al.sample_altitudes(model, 0, 40, rng) for _ in range(3000)])
    np.testing.assert_allclose(draws.mean(axis=0)[[0, 20, 39]], 1000.0, atol=2.0)
    np.testing.assert_allclose(draws.std(axis=0)[[0, 20, 39]], 30.0, rtol=0.06)


def test_expected_within_variance_is_the_covariance_formula_and_the_monte_carlo_one():
    from state.data import load_altitude_profiles

    prof = load_altitude_profiles()
    for m, length in ((2, 0.5), (25, 1.07), (60, 0.17)):
        mean, std = al._mean_std(prof, 0, m)
        s = np.sqrt(np.log1p((std / mean) ** 2))  # the log-normal's log-scale std
        rho = al.lag1_correlation(length, m) ** np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
        cov = np.outer(mean, mean) * (np.exp(np.outer(s, s) * rho) - 1)
        direct = (((mean - mean.mean()) ** 2).sum() + np.trace(cov) - cov.sum() / m) / (m - 1)
        assert al.expected_within_variance(prof, 0, m, length) == pytest.approx(direct, rel=1e-9)
    rng = np.random.default_rng(2)
    model = al.AltitudeModel(prof, {0: 0.3, 1: 0.3})
    sampled = np.mean([np.var(al.sample_altitudes(model, 0, 30, rng), ddof=1) for _ in range(4000)])
    assert sampled == pytest.approx(al.expected_within_variance(prof, 0, 30, 0.3), rel=0.05)


def test_altitudes_are_positive_with_the_released_mean_and_std_even_near_the_ground():
    x = np.array([0.0, 100.0])
    prof = AltitudeProfiles(x, {c: np.full(2, 40.0) for c in (0, 1)}, {c: np.full(2, 60.0) for c in (0, 1)})
    draws = np.concatenate([al.sample_altitudes(al.AltitudeModel(prof, {0: 1.0, 1: 1.0}), 0, 10,
                                                np.random.default_rng(s)) for s in range(4000)])
    assert (draws > 0).all()
    assert draws.mean() == pytest.approx(40.0, rel=0.05) and draws.std() == pytest.approx(60.0, rel=0.1)


def _generated_spread(model, theta, records, draws=20, seed=0):
    """r.m.s. of the within-flight std and of last - first over flights of these record counts."""
    rng = np.random.default_rng(seed)
    series = [al.sample_altitudes(model, theta, int(m), rng) for m in records for _ in range(draws)]
    return (np.sqrt(np.mean([np.var(s, ddof=1) for s in series])),
            np.sqrt(np.mean([(s[-1] - s[0]) ** 2 for s in series])))


@pytest.mark.parametrize("theta", [0, 1])
def test_generated_flights_spread_within_a_flight_as_the_training_flights_do(fitted, training, theta):
    records, h_std = training[theta]
    within, _ = _generated_spread(fitted, theta, records)
    assert within == pytest.approx(np.sqrt(np.mean(h_std ** 2)), rel=0.05)


def test_independent_draws_spread_too_much_for_the_safe_training_flights(fitted, training):
    """What the fit fixes: independent draws give a safe flight the whole class's spread."""
    records, h_std = training[0]
    within, _ = _generated_spread(fitted.profiles, 0, records)
    assert within > 1.5 * np.sqrt(np.mean(h_std ** 2))


def test_the_start_to_end_change_a_moment_the_fit_never_saw_matches_the_training_flights(fitted):
    """L is fitted on h_std alone; h_end - h_start of the same flights checks it (safe class:
    independent draws overshoot it by more than a quarter)."""
    from dews.data import load_hague

    from state.data import load_shapes

    df = load_hague()
    shapes = load_shapes(table=df)
    records, _ = al.training_altitude_stats(df, shapes.ids[shapes.train])[0]
    rows = df[df["id"].isin(shapes.ids[shapes.train]) & (df["threat_score"] < 7) & (df["n_records"] >= 2)
              & np.isfinite(df["h_std"])]
    assert len(rows) == len(records)  # the same flights the fit used
    observed = np.sqrt(np.mean((rows["h_end"] - rows["h_start"]) ** 2))
    _, fitted_change = _generated_spread(fitted, 0, records)
    _, independent_change = _generated_spread(fitted.profiles, 0, records)
    assert fitted_change == pytest.approx(observed, rel=0.08)
    assert independent_change > 1.2 * observed


def test_a_class_spreading_like_independent_draws_gets_no_correlation():
    prof = _high_flat(std=10.0)
    assert al._fit_length_scale(prof, 0, np.array([20, 30]), np.array([12.0, 15.0])) == 0.0
    fitted = al._fit_length_scale(prof, 0, np.array([20, 30]), np.array([5.0, 5.0]))
    mean_var = np.mean([al.expected_within_variance(prof, 0, m, fitted) for m in (20, 30)])
    assert mean_var == pytest.approx(25.0, rel=1e-3)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), max_size=60), st.floats(-0.999, 0.999))
def test_ar1_filter_is_lfilter_bit_for_bit(shocks, phi):
    from scipy.signal import lfilter

    shocks = np.asarray(shocks, float)
    expected = lfilter([1.0], [1.0, -phi], shocks) if len(shocks) else np.zeros(0)
    assert al.ar1_filter(shocks, phi).tobytes() == np.asarray(expected, float).tobytes()
