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


def _synthetic_rows(table, n=12, seed=0):
    """Rows shaped like a generated flight's: context columns NaN / at one fill value."""
    from state.adapters import CONTEXT_COLUMNS

    rng = np.random.default_rng(seed)
    X = table.X_train[rng.choice(len(table.y_train), n)].copy()
    ctx = [j for j, c in enumerate(table.columns) if c in CONTEXT_COLUMNS]
    X[:, ctx] = np.nan
    return X, np.r_[np.ones(n // 2, int), np.zeros(n - n // 2, int)], ctx


@given(st.integers(0, 2**16))
def test_real_context_comes_from_a_real_training_flight_of_the_same_class(seed):
    from state.adapters import with_real_context

    table = real_table()
    X, y, ctx = _synthetic_rows(table, seed=seed)
    filled = with_real_context(X, y, table, np.random.default_rng(seed))
    others = [j for j in range(X.shape[1]) if j not in ctx]
    np.testing.assert_array_equal(filled[:, others], X[:, others])  # the trajectory columns stay STATE's
    donors = {c: {tuple(r) for r in table.X_train[table.y_train == c][:, ctx]} for c in (0, 1)}
    for row, c in zip(filled[:, ctx], y):
        assert tuple(row) in donors[c]
    assert not np.isnan(filled[:, ctx]).any()


def test_train_folds_mix_scores_real_rows_only_and_refits_on_both():
    """Synthetic rows in the training part of every inner fold and of the final fit, never
    scored: the fusion's out-of-fold scores (weights, threshold) are the real rows' alone."""
    table = real_table()
    X, y, _ = _synthetic_rows(table, n=40)
    seen = []
    from state import adapters

    real_fit = adapters.WithExtraRows.fit

    def recorded(self, X_fit, y_fit):
        seen.append(len(X_fit))
        return real_fit(self, X_fit, y_fit)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(adapters.WithExtraRows, "fit", recorded)
        mixed = fit_real_classifier(table, models=("logistic_regression",), extra=(X, y), mix="train-folds")
    fusion = mixed.fusion
    assert fusion.oof_scores_.shape[0] == len(table.y_train)  # scored rows: real ones only
    assert seen[-1] == len(table.y_train)  # the final refit gets the real rows (and adds the extra)
    assert all(n <= len(table.y_train) for n in seen)
    appended = fit_real_classifier(table, models=("logistic_regression",), extra=(X, y), mix="appended")
    assert appended.fusion.oof_scores_.shape[0] == len(table.y_train) + len(y)
    with pytest.raises(ValueError, match="unknown mix"):
        fit_real_classifier(table, models=("logistic_regression",), extra=(X, y), mix="shuffled")


def test_with_extra_rows_fits_its_estimator_on_the_given_rows_then_the_extra_ones():
    from sklearn.base import BaseEstimator, ClassifierMixin, clone

    from state.adapters import WithExtraRows

    class Recording(ClassifierMixin, BaseEstimator):
        def fit(self, X, y):
            self.X_, self.y_, self.classes_ = X, y, np.unique(y)
            return self

        def predict_proba(self, X):
            return np.full((len(X), 2), 0.5)

    X, y = np.arange(6.0).reshape(3, 2), np.array([0, 1, 0])
    Xe, ye = np.full((2, 2), np.nan), np.array([1, 1])
    wrapped = clone(WithExtraRows(Recording(), Xe, ye)).fit(X, y)
    np.testing.assert_array_equal(wrapped.estimator_.X_, np.vstack([X, Xe]))
    np.testing.assert_array_equal(wrapped.estimator_.y_, [0, 1, 0, 1, 1])
    assert list(wrapped.classes_) == [0, 1] and wrapped.predict_proba(X).shape == (3, 2)
