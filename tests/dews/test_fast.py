"""The compiled single-row path (dews/_fast.py) against the plain scikit-learn pipelines."""

import pickle
import statistics
import time
import warnings

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import QuantileTransformer

from dews._fast import FastPipeline, compile_pipeline
from dews.data import labels
from dews.fusion import LateFusionClassifier
from dews.models import MODEL_NAMES, make_model, make_suite


def _plain_fused(fusion, X):
    """The fused probability from the plain pipelines' ``predict_proba`` (no compiled path)."""
    used = fusion.weights_ > 0
    S = np.column_stack([est.predict_proba(X)[:, list(est.classes_).index(fusion.classes_[1])]
                         for est, u in zip(fusion.estimators_, used) if u])
    return np.clip(S @ fusion.weights_[used], 0.0, 1.0)


def test_every_model_is_compiled_and_matches_the_plain_pipeline_row_by_row(hague, htp):
    _, _, X = hague
    _, fusion, _, _ = htp
    assert [type(f) for f in fusion._fast] == [FastPipeline] * len(MODEL_NAMES)
    for name, est, fast in zip(fusion.names_, fusion.estimators_, fusion._fast):
        for i in range(0, len(X), 3):  # training and test rows of the real table, one at a time
            row = X[i: i + 1]
            np.testing.assert_allclose(fast.predict_proba(row), est.predict_proba(row), rtol=0, atol=1e-12,
                                       err_msg=f"{name}, row {i}")
        np.testing.assert_allclose(fast.predict_proba(X), est.predict_proba(X), rtol=0, atol=1e-12, err_msg=name)


def test_fused_single_row_probability_equals_the_plain_suite(hague, htp):
    _, _, X = hague
    _, fusion, _, _ = htp
    for i in range(0, len(X), 2):
        row = X[i: i + 1]
        assert fusion.predict_proba(row)[0, 1] == pytest.approx(_plain_fused(fusion, row)[0], abs=1e-12)
    np.testing.assert_allclose(fusion.predict_proba(X)[:, 1], _plain_fused(fusion, X), rtol=0, atol=1e-12)
    # the pickled model rebuilds its compiled path on load (it is never stored)
    again = pickle.loads(pickle.dumps(fusion))
    assert "_fast" not in fusion.__getstate__() and len(again._fast) == len(fusion._fast)
    np.testing.assert_array_equal(again.predict_proba(X[:5]), fusion.predict_proba(X[:5]))


def test_missing_values_and_indicators_match_the_plain_pipeline(hague):
    df, cols, X = hague
    X = X[:150].copy()
    y = labels(df.threat_score[:150], 4)
    rng = np.random.default_rng(0)
    for c in ("h_mean", "sp_mean", "duration", "nf_d_min"):  # as in too-short windows
        X[rng.random(len(X)) < 0.2, cols.index(c)] = np.nan
    X[:, cols.index("h_std")] = np.nan  # all missing: dropped before imputation
    for name, pipe in make_suite():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            pipe.fit(X[:120], y[:120])
        fast = compile_pipeline(pipe)
        assert fast is not None, name
        for i in range(120, 150):
            row = X[i: i + 1]
            np.testing.assert_allclose(fast.predict_proba(row), pipe.predict_proba(row), rtol=0, atol=1e-12,
                                       err_msg=f"{name}, row {i}")


def test_unknown_steps_and_bad_rows_fall_back_to_scikit_learn():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(80, 4))
    y = (X[:, 0] > 0).astype(int)
    odd = Pipeline([("q", QuantileTransformer(n_quantiles=20)), ("m", LogisticRegression())]).fit(X, y)
    assert compile_pipeline(odd) is None
    assert compile_pipeline(LogisticRegression().fit(X, y)) is None
    # a pipeline that does not impute: a NaN reaching the forest is scikit-learn's business
    no_impute = Pipeline([("m", RandomForestClassifier(10, random_state=0))]).fit(X, y)
    fast = compile_pipeline(no_impute)
    row = X[:1].copy()
    row[0, 2] = np.nan
    np.testing.assert_array_equal(fast.predict_proba(row), no_impute.predict_proba(row))
    fusion = LateFusionClassifier([("lr", make_model("logistic_regression", k=3)), ("odd", odd)]).fit(X, y)
    assert isinstance(fusion._fast[0], FastPipeline) and fusion._fast[1] is None
    np.testing.assert_allclose(fusion.predict_proba(X[:3])[:, 1], _plain_fused(fusion, X[:3]), rtol=0, atol=1e-12)
    bad = X[:1].copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="infinity"):
        fusion.predict_proba(bad)
    with pytest.raises(ValueError, match="features"):
        fusion.predict_proba(X[:1, :3])


def test_single_row_fused_prediction_within_10_ms(hague, htp):
    """The issue's target: one fused prediction of one row <= 10 ms (min over repeats)."""
    _, _, X = hague
    _, fusion, _, _ = htp
    times = []
    for i in range(60):
        row = X[i: i + 1]
        t = time.perf_counter()
        fusion.predict_proba(row)
        times.append((time.perf_counter() - t) * 1e3)
    assert min(times) <= 10.0, (min(times), statistics.median(times))
