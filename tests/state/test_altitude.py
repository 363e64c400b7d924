"""Correlated altitude profiles (state/altitude.py): each waypoint keeps the released per-class
N(mean, std), successive waypoints are AR(1)-correlated with the length fitted on the training
flights, and the generated flights spread within a flight as the real training flights do."""

import numpy as np
import pytest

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


def test_each_waypoint_keeps_the_released_normal_marginal():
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
        lag = np.abs(np.subtract.outer(np.arange(m), np.arange(m)))
        cov = np.outer(std, std) * al.lag1_correlation(length, m) ** lag
        direct = (((mean - mean.mean()) ** 2).sum() + np.trace(cov) - cov.sum() / m) / (m - 1)
        assert al.expected_within_variance(prof, 0, m, length) == pytest.approx(direct, rel=1e-9)
    model = al.AltitudeModel(_high_flat(std=20.0), {0: 0.3, 1: 0.3})
    rng = np.random.default_rng(2)
    sampled = np.mean([np.var(al.sample_altitudes(model, 0, 30, rng), ddof=1) for _ in range(4000)])
    assert sampled == pytest.approx(al.expected_within_variance(model.profiles, 0, 30, 0.3), rel=0.05)


def _generated_spread(model, theta, records, draws=20, seed=0):
    """r.m.s. of the within-flight std over flights of these record counts."""
    rng = np.random.default_rng(seed)
    series = [al.sample_altitudes(model, theta, int(m), rng) for m in records for _ in range(draws)]
    return np.sqrt(np.mean([np.var(s, ddof=1) for s in series]))


@pytest.mark.parametrize("theta", [0, 1])
def test_generated_flights_spread_within_a_flight_as_the_training_flights_do(fitted, training, theta):
    records, h_std = training[theta]
    within = _generated_spread(fitted, theta, records)
    assert within == pytest.approx(np.sqrt(np.mean(h_std ** 2)), rel=0.12)


def test_independent_draws_spread_too_much_for_the_safe_training_flights(fitted, training):
    """What the fit fixes: independent draws give a safe flight the whole class's spread."""
    records, h_std = training[0]
    within = _generated_spread(fitted.profiles, 0, records)
    assert within > 1.5 * np.sqrt(np.mean(h_std ** 2))


def test_a_class_spreading_like_independent_draws_gets_no_correlation():
    prof = _high_flat(std=10.0)
    assert al._fit_length_scale(prof, 0, np.array([20, 30]), np.array([12.0, 15.0])) == 0.0
    fitted = al._fit_length_scale(prof, 0, np.array([20, 30]), np.array([5.0, 5.0]))
    mean_var = np.mean([al.expected_within_variance(prof, 0, m, fitted) for m in (20, 30)])
    assert mean_var == pytest.approx(25.0, rel=1e-3)
