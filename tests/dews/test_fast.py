"""The compiled single-row path (dews/_fast.py) against the plain scikit-learn pipelines."""

import pickle
import warnings

import numpy as np
import pytest
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import QuantileTransformer, StandardScaler
from sklearn.svm import SVC

from dews._fast import FastPipeline, compile_pipeline
from dews.data import labels
from dews.fusion import LateFusionClassifier
from dews.models import MODEL_NAMES, WideAndDeepClassifier, make_model, make_suite

#: The numpy kernel each model of the suite must compile to (none runs scikit-learn's predict).
KERNELS = {
    "logistic_regression": "_logistic_kernel",
    "knn": "_knn_kernel",
    "svm": "_sigmoid_calibrated_kernel",
    "decision_tree": "_tree_kernel",
    "random_forest": "_forest_kernel",
    "gradient_boosting": "_gradient_boosting_kernel",
    "naive_bayes": "_gaussian_nb_kernel",
    "adaboost": "_adaboost_kernel",
    "extra_trees": "_forest_kernel",
    "mlp": "_mlp_kernel",
    "wide_and_deep": "_wide_and_deep_kernel",
}


def _closure(fn) -> dict:
    return dict(zip(fn.__code__.co_freevars, (c.cell_contents for c in fn.__closure__ or ())))


def _kernel_maker(fast: FastPipeline) -> str:
    """The function of dews/_fast.py that built the compiled kernel (the SVM's: and its decision)."""
    name = fast._kernel.__qualname__.split(".")[0]
    if name == "_sigmoid_calibrated_kernel":
        name += "+" + _closure(fast._kernel)["decision"].__qualname__.split(".")[0]
    return name


def _expected_kernel(name: str) -> str:
    return KERNELS[name] + ("+_svc_decision" if name == "svm" else "")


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
    assert [_kernel_maker(f) for f in fusion._fast] == [_expected_kernel(n) for n in fusion.names_]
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
        assert _kernel_maker(fast) == _expected_kernel(name)
        for i in range(120, 150):
            row = X[i: i + 1]
            np.testing.assert_allclose(fast.predict_proba(row), pipe.predict_proba(row), rtol=0, atol=1e-12,
                                       err_msg=f"{name}, row {i}")
        np.testing.assert_allclose(fast.predict_proba(X), pipe.predict_proba(X), rtol=0, atol=1e-12, err_msg=name)


def _perturbed_rows(X, rng, n=120):
    """Real rows with columns scaled (sign flips, far outside the training range), shuffled
    between rows, replaced by noise, or missing."""
    rows = X[rng.integers(0, len(X), n)].copy()
    rows *= rng.choice([1.0, -1.0, 0.5, 3.0, 50.0, 1e4], size=rows.shape)
    swap = rng.random(rows.shape) < 0.2
    rows[swap] = rng.permutation(rows, axis=0)[swap]
    noise = rng.random(rows.shape) < 0.1
    rows[noise] = rng.normal(0, 1e3, size=noise.sum())
    rows[rng.random(rows.shape) < 0.05] = np.nan
    return rows


def test_kernels_match_scikit_learn_on_perturbed_and_extreme_rows(hague, htp):
    _, _, X = hague
    _, fusion, _, _ = htp
    rng = np.random.default_rng(7)
    P = _perturbed_rows(X, rng)
    for name, est, fast in zip(fusion.names_, fusion.estimators_, fusion._fast):
        for i in range(len(P)):
            row = P[i: i + 1]
            np.testing.assert_allclose(fast.predict_proba(row), est.predict_proba(row), rtol=0, atol=1e-12,
                                       err_msg=f"{name}, perturbed row {i}")
        np.testing.assert_allclose(fast.predict_proba(P), est.predict_proba(P), rtol=0, atol=1e-12, err_msg=name)
    # values whose squares overflow, or that are infinite in float32 (the trees), take
    # scikit-learn's path: its result (and overflow warnings), or its error
    for value in (1e39, -1e200):
        row = X[:1].copy()
        row[0, :] = value
        for name, est, fast in zip(fusion.names_, fusion.estimators_, fusion._fast):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                try:
                    expected = est.predict_proba(row)
                except ValueError as err:
                    with pytest.raises(ValueError, match=str(err)[:20]):
                        fast.predict_proba(row)
                else:
                    np.testing.assert_allclose(fast.predict_proba(row), expected, rtol=0, atol=1e-12,
                                               err_msg=f"{name}, {value}")


def _small_problem(n=90, d=6, seed=3):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    y = (X[:, 0] + 0.5 * X[:, 1] + 0.3 * rng.normal(size=n) > 0.4).astype(int)
    return X, y, rng


@pytest.mark.parametrize("model", [
    KNeighborsClassifier(5),
    KNeighborsClassifier(4, algorithm="brute"),  # scikit-learn's GEMM distances, other rounding
    KNeighborsClassifier(3, algorithm="ball_tree", metric="minkowski", p=2),
    CalibratedClassifierCV(SVC(C=3.0, gamma=0.3), method="sigmoid", cv=3, ensemble=False),
    WideAndDeepClassifier(hidden=(), epochs=30),
    WideAndDeepClassifier(hidden=(8, 4, 3), epochs=30),
], ids=repr)
def test_kernel_variants_match_scikit_learn(model):
    X, y, rng = _small_problem()
    pipe = Pipeline([("scale", StandardScaler()), ("model", model)]).fit(X[:60], y[:60])
    fast = compile_pipeline(pipe)
    assert "_generic_kernel" not in _kernel_maker(fast) and "_sklearn_decision" not in _kernel_maker(fast)
    R = np.r_[X[60:], 30 * rng.normal(size=(20, X.shape[1])), 1e-3 * rng.normal(size=(5, X.shape[1]))]
    for i in range(len(R)):
        np.testing.assert_allclose(fast.predict_proba(R[i: i + 1]), pipe.predict_proba(R[i: i + 1]),
                                   rtol=0, atol=1e-12, err_msg=f"row {i}")
    np.testing.assert_allclose(fast.predict_proba(R), pipe.predict_proba(R), rtol=0, atol=1e-12)


def test_svm_decision_kernel_has_scikit_learn_sign_and_value(htp):
    _, fusion, _, _ = htp
    fast = fusion._fast[fusion.names_.index("svm")]
    svc = fusion.estimators_[fusion.names_.index("svm")].steps[-1][1].calibrated_classifiers_[0].estimator
    Z = np.random.default_rng(2).normal(0, 2, size=(50, svc.n_features_in_))
    decision = _closure(fast._kernel)["decision"]
    np.testing.assert_allclose(decision(Z), svc.decision_function(Z), rtol=1e-13, atol=1e-13)


def _spy(est):
    """Count the calls of ``est.predict_proba`` (an instance attribute shadows the method)."""
    calls = []
    method = est.predict_proba

    def spy(Z):
        calls.append(len(Z))
        return method(Z)

    est.predict_proba = spy
    return calls


def test_knn_ties_at_the_kth_neighbour_fall_back_to_scikit_learn():
    # the query (0, 0): neighbours at squared distances 1, 4, then 9 twice
    X = np.array([[1.0, 0], [0, 2], [3, 0], [0, -3], [10, 10], [11, 10], [10, 11]])
    for tied_labels, falls_back in (((0, 1), True), ((1, 1), False)):
        y = np.array([0, 0, *tied_labels, 1, 1, 0])
        pipe = Pipeline([("model", KNeighborsClassifier(3))]).fit(X, y)
        fast = compile_pipeline(pipe)
        assert _kernel_maker(fast) == "_knn_kernel"
        queries = np.array([[0.0, 0.0], [0.9, 0.1], [0.0, 0.0]])  # tie, clear, tie (batch)
        calls = _spy(pipe.steps[-1][1])
        got = fast.predict_proba(queries)
        assert calls == ([1, 1] if falls_back else []), tied_labels
        pipe.steps[-1][1].__dict__.pop("predict_proba")
        np.testing.assert_array_equal(got, pipe.predict_proba(queries))
        np.testing.assert_array_equal(fast.predict_proba(queries[:1]), pipe.predict_proba(queries[:1]))


def test_oversampled_duplicates_at_the_boundary_need_no_fallback(htp, hague):
    _, _, X = hague
    _, fusion, _, _ = htp
    j = fusion.names_.index("knn")
    knn = fusion.estimators_[j].steps[-1][1].estimator_
    assert len(np.unique(knn._fit_X, axis=0)) < len(knn._fit_X)  # RebalancedClassifier's copies
    calls = _spy(knn)
    try:
        fusion._fast[j].predict_proba(X)  # training rows sit on their own copies
    finally:
        knn.__dict__.pop("predict_proba")
    assert sum(calls) < len(X) // 10, calls


def test_configurations_without_a_kernel_keep_scikit_learn_prediction():
    X, y, _ = _small_problem()
    y3 = np.digitize(X[:, 0], [-0.5, 0.5])
    cases = [
        (KNeighborsClassifier(5, weights="distance"), y, "_generic_kernel"),
        (KNeighborsClassifier(5, metric="manhattan"), y, "_generic_kernel"),
        (CalibratedClassifierCV(SVC(kernel="poly"), cv=3, ensemble=False), y,
         "_sigmoid_calibrated_kernel+_sklearn_decision"),
        (LogisticRegression(), y3, "_generic_kernel"),  # multinomial: scikit-learn's softmax
    ]
    for model, target, maker in cases:
        pipe = Pipeline([("scale", StandardScaler()), ("model", model)]).fit(X, target)
        fast = compile_pipeline(pipe)
        assert _kernel_maker(fast) == maker, model
        np.testing.assert_allclose(fast.predict_proba(X[:20]), pipe.predict_proba(X[:20]), rtol=0, atol=1e-12)


def test_wide_and_deep_with_an_unknown_structure_is_not_reimplemented():
    from torch import nn

    X, y, _ = _small_problem()
    pipe = Pipeline([("model", WideAndDeepClassifier(hidden=(4,), epochs=5))]).fit(X, y)
    net = pipe.steps[-1][1].net_
    net.deep[1] = nn.Tanh()  # same weights, another activation
    fast = compile_pipeline(pipe)
    assert _kernel_maker(fast) == "_generic_kernel"
    np.testing.assert_allclose(fast.predict_proba(X[:5]), pipe.predict_proba(X[:5]), rtol=0, atol=1e-12)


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
