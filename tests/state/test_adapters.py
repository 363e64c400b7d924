"""STATE's adapters: DEWS scoring of generated flights, airspace-norm checks, Wilson shares."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from state.adapters import (AIRSPACE_RULES, airspace_violations, dews_scores, fit_real_classifier, flight_features,
                            real_table, share_interval)


def test_wilson_interval_matches_hand_computed_values():
    share, lo, hi = share_interval(5, 10)
    assert share == 0.5 and lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    z2 = 1.959963984540054**2
    assert share_interval(0, 10) == pytest.approx((0.0, 0.0, z2 / (10 + z2)))
    assert share_interval(10, 10)[1] == pytest.approx(10 / (10 + z2))
    assert all(math.isnan(v) for v in share_interval(0, 0))


@given(st.integers(1, 10_000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_brackets_the_share_inside_0_1(kn):
    share, lo, hi = share_interval(*kn)
    assert 0.0 <= lo <= share <= hi <= 1.0


def _flight(city, alt, *, flight_id="f", x0=-2500.0):
    from dews.trajectory import Trajectory

    x = np.linspace(x0, x0 + 200.0, 11)
    lat, lon = city.projection.to_latlon(x, np.full_like(x, -2500.0))
    return Trajectory(t=np.arange(11) * 20.0, lat=lat, lon=lon, alt=np.full(11, float(alt)), flight_id=flight_id)


def test_airspace_check_finds_the_altitude_rule_and_any_is_the_union(city):
    flights = [_flight(city, 50, flight_id="low"), _flight(city, 200, flight_id="high")]
    hits = airspace_violations(flights, city)
    assert set(hits) == set(AIRSPACE_RULES)
    assert hits["altitude"].tolist() == [False, True]
    assert not hits["speed"].any()  # 10 m in 20 s
    union = np.any([hits[r] for r in AIRSPACE_RULES if r != "any"], axis=0)
    assert hits["any"].tolist() == union.tolist()


@pytest.fixture(scope="module")
def classifier():
    return fit_real_classifier(models=("logistic_regression",))


def test_real_table_split_is_dews_chronological_hold_out():
    table = real_table()
    assert (len(table.y_train), len(table.y_test)) == (181, 60)
    assert int(table.y_train.sum() + table.y_test.sum()) == 35  # threat_score >= 7, as STATE's labels


def test_flight_features_are_dews_own_features_in_the_classifier_order(city, classifier):
    from dews.features import extract

    tau = _flight(city, 80)
    X = flight_features([tau], city, classifier.columns)
    assert X.shape == (1, len(classifier.columns))
    own = extract(tau, city)
    for j, c in enumerate(classifier.columns):
        if c in own:
            assert X[0, j] == pytest.approx(own[c], nan_ok=True)
        else:  # history features: a synthetic flight has no past
            assert math.isnan(X[0, j])


def test_dews_decision_is_the_fusion_threshold_on_its_probability(city, classifier):
    flights = [_flight(city, alt, flight_id=str(alt)) for alt in (10, 60, 110, 300)]
    prob, decided = dews_scores(classifier, flights, city)
    assert ((0 <= prob) & (prob <= 1)).all()
    assert decided.tolist() == (prob >= classifier.fusion.threshold_).astype(int).tolist()
