import pickle

import numpy as np
import pytest
from sklearn.feature_selection import mutual_info_classif
from sklearn.linear_model import LogisticRegression

from dews._mi import mutual_info_continuous
from dews.data import as_feature_matrix, feature_columns, labels, load_hague
from dews.models import (
    MODEL_NAMES,
    ConstantColumnRemover,
    CorrelationFilter,
    MutualInfoSelector,
    RebalancedClassifier,
    WideAndDeepClassifier,
    make_model,
    make_suite,
    param_grid,
    selected_features,
)


def test_constant_columns_removed_nan_aware():
    X = np.array([[1.0, 2.0, np.nan], [1.0, 3.0, np.nan], [np.nan, 4.0, np.nan]])
    assert ConstantColumnRemover().fit(X).get_support().tolist() == [False, True, False]


def test_correlation_filter_keeps_first_of_each_correlated_pair():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=100), rng.normal(size=100)
    X = np.c_[a, 2 * a + 0.01 * rng.normal(size=100), b, -b, a + b]
    assert CorrelationFilter(0.95).fit(X).get_support().tolist() == [True, False, True, False, True]
    assert CorrelationFilter(1.0).fit(X).get_support().all()


def test_mutual_information_matches_sklearn_and_is_seeded():
    df = load_hague()
    X = as_feature_matrix(df, feature_columns(df))
    X = X[:, X.std(axis=0) > 0]
    y = labels(df.threat_score, 8)
    ours = mutual_info_continuous(X, y, 3, random_state=0)
    np.testing.assert_allclose(ours, mutual_info_classif(X, y, random_state=0), atol=1e-12)
    s1 = MutualInfoSelector(k=10, random_state=3).fit(X, y).get_support()
    s2 = MutualInfoSelector(k=10, random_state=3).fit(X, y).get_support()
    assert s1.sum() == 10 and (s1 == s2).all()


def test_rebalanced_classifier_oversamples_minority():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(110, 2))
    y = np.r_[np.zeros(100), np.ones(10)]
    X[y == 1] += 1.5
    plain = LogisticRegression().fit(X, y).predict(X).sum()
    balanced = RebalancedClassifier(LogisticRegression(), random_state=0).fit(X, y).predict(X).sum()
    assert balanced > plain


def test_wide_and_deep_state_holds_weight_arrays_and_is_seeded():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(80, 4))
    y = (X[:, 0] + X[:, 1] > 0).astype(int)
    m = WideAndDeepClassifier(epochs=80, random_state=5).fit(X, y)
    m2 = pickle.loads(pickle.dumps(m))
    np.testing.assert_array_equal(m.predict_proba(X), m2.predict_proba(X))
    m3 = WideAndDeepClassifier(epochs=80, random_state=5).fit(X, y)
    np.testing.assert_array_equal(m.predict_proba(X), m3.predict_proba(X))
    assert (m.predict(X) == y).mean() > 0.9
    weights = m.__getstate__()["net_"]
    assert all(isinstance(w, np.ndarray) and w.dtype == np.float64 for w in weights.values())


def test_wide_and_deep_reads_torch_bytes_only_for_a_trusted_format1_file():
    import io

    import torch

    from dews.models import legacy_torch_weights

    rng = np.random.default_rng(2)
    X = rng.normal(size=(40, 3))
    m = WideAndDeepClassifier(epochs=20).fit(X, (X[:, 0] > 0).astype(int))
    buf = io.BytesIO()
    torch.save(m.net_.state_dict(), buf)
    old_state = {**m.__getstate__(), "net_": buf.getvalue()}  # what format-1 files hold
    fresh = WideAndDeepClassifier.__new__(WideAndDeepClassifier)
    with pytest.raises(ValueError, match="trusted format-1"):
        fresh.__setstate__(dict(old_state))
    with legacy_torch_weights():
        fresh.__setstate__(dict(old_state))
    np.testing.assert_array_equal(fresh.predict_proba(X), m.predict_proba(X))


def test_suite_has_the_eleven_models_with_grids():
    assert len(MODEL_NAMES) == 11
    suite = make_suite()
    assert [n for n, _ in suite] == list(MODEL_NAMES)
    for name, pipe in suite:
        assert [s for s, _ in pipe.steps[:4]] == ["constant", "impute", "correlation", "mutual_info"]
        pipe.set_params(**{k: v[0] for k, v in param_grid(name).items()})  # grid keys exist
    with pytest.raises(ValueError, match="unknown model"):
        make_model("xgboost")


def test_pipeline_handles_missing_values_and_reports_selected_features():
    df = load_hague()
    cols = feature_columns(df)
    X = as_feature_matrix(df, cols)[:120]
    X[::7, cols.index("h_mean")] = np.nan  # explicit missing values, e.g. too-short windows
    y = labels(df.threat_score[:120], 4)
    pipe = make_model("logistic_regression", k=12).fit(X, y)
    names = selected_features(pipe, cols)
    assert len(names) == 12
    assert all(n in cols or n.startswith("missingindicator_") for n in names)
    assert np.isfinite(pipe.predict_proba(X)).all()


def test_fast_ensembles_predict_exactly_like_sklearn():
    from sklearn.ensemble import AdaBoostClassifier, ExtraTreesClassifier, RandomForestClassifier

    from dews.models import FastAdaBoostClassifier, FastExtraTreesClassifier, FastRandomForestClassifier

    rng = np.random.default_rng(0)
    X = rng.normal(size=(150, 6))
    y = (X[:, 0] + X[:, 1] ** 2 > 0.5).astype(int)
    for fast, slow in ((FastRandomForestClassifier(50, random_state=0), RandomForestClassifier(50, random_state=0)),
                       (FastExtraTreesClassifier(50, random_state=0), ExtraTreesClassifier(50, random_state=0)),
                       (FastAdaBoostClassifier(n_estimators=30, random_state=0), AdaBoostClassifier(n_estimators=30, random_state=0))):
        fast.fit(X, y)
        slow.fit(X, y)
        np.testing.assert_array_equal(fast.predict_proba(X), slow.predict_proba(X))
        np.testing.assert_array_equal(fast.predict(X[:1]), slow.predict(X[:1]))
    y3 = np.digitize(X[:, 0], [-0.5, 0.5])
    np.testing.assert_array_equal(FastAdaBoostClassifier(n_estimators=20, random_state=0).fit(X, y3).predict_proba(X),
                                  AdaBoostClassifier(n_estimators=20, random_state=0).fit(X, y3).predict_proba(X))
