"""Late fusion on the real Hague table, chronological hold-out (earliest 75 % / rest).

The ``hague`` and ``htp`` fixtures (one 11-model hold-out fit, shared) are in conftest.py.
"""

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.naive_bayes import GaussianNB

from dews.config import CONFIG
from dews.evaluate import FUSION, prediction_runtime, relevance
from dews.fusion import LateFusionClassifier, _average_precision, bagged_weights, best_f1_threshold, greedy_weights


def test_greedy_weights_on_the_simplex_lattice():
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 200)
    good = np.clip(y + rng.normal(0, 0.3, 200), 0, 1)
    noise = rng.random(200)
    w = greedy_weights(np.c_[noise, good, noise], y, n_rounds=10)
    assert w.sum() == pytest.approx(1.0) and np.all(np.round(w * 10) == w * 10)
    assert w[1] == w.max()
    assert best_f1_threshold(np.array([0.1, 0.2, 0.8, 0.9]), np.array([0, 0, 1, 1])) == pytest.approx(0.8)


def test_bagged_weights_and_the_fast_average_precision():
    from sklearn.metrics import average_precision_score

    rng = np.random.default_rng(2)
    for k in range(200):  # the weight search's AP is scikit-learn's, bit for bit (ties included)
        y = (rng.random(60) < 0.2).astype(int)
        y[0] = 1
        s = rng.random(60) if k % 2 else np.round(rng.random(60), 1)
        assert _average_precision(y, s) == average_precision_score(y, s)
    y = rng.integers(0, 2, 200)
    good = np.clip(y + rng.normal(0, 0.3, 200), 0, 1)
    P = np.c_[rng.random(200), good, rng.random(200), np.clip(y + rng.normal(0, 0.6, 200), 0, 1)]
    w = bagged_weights(P, y, n_rounds=10, n_bags=8, random_state=0)
    assert w.sum() == pytest.approx(1.0) and w[1] == w.max() and (w >= 0).all()
    np.testing.assert_array_equal(w, bagged_weights(P, y, n_rounds=10, n_bags=8, random_state=0))
    # n_bags=0: one greedy walk over all models
    X = rng.normal(size=(120, 3))
    yy = (X[:, 0] + 0.5 * rng.normal(size=120) > 0.5).astype(int)
    est = [("lr", LogisticRegression()), ("nb", GaussianNB())]
    f = LateFusionClassifier(est, n_bags=0, threshold=0.5).fit(X, yy)
    ok = ~np.isnan(f.oof_scores_).any(axis=1)
    np.testing.assert_array_equal(f.weights_, greedy_weights(f.oof_scores_[ok], yy[ok]))
    assert f.threshold_ == 0.5
    g = LateFusionClassifier(est).fit(X, yy)  # defaults: bagged weights, inner-F1 threshold
    np.testing.assert_array_equal(g.weights_, bagged_weights(g.oof_scores_[ok], yy[ok]))
    assert g.threshold_ == best_f1_threshold(g.oof_scores_[ok] @ g.weights_, yy[ok])


def test_weights_come_from_inner_folds_of_the_training_rows_only():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 3))
    y = (X[:, 0] + 0.5 * rng.normal(size=120) > 0.8).astype(int)
    f = LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())], n_splits=3).fit(X, y)
    # the earliest block is never scored: inner folds only look forward in time
    assert np.isnan(f.oof_scores_[:30]).all() and not np.isnan(f.oof_scores_[30:]).any()
    # labels of rows after the training rows cannot matter: refit with extra future rows flipped
    X2, y2 = np.r_[X, X[:10]], np.r_[y, 1 - y[:10]]
    f2 = LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())], n_splits=3).fit(X2[:120], y2[:120])
    np.testing.assert_array_equal(f.weights_, f2.weights_)


def test_fusion_beats_logistic_regression_at_htp_on_the_real_table(htp):
    table, fusion, _, y = htp
    cut = int(round(len(y) * CONFIG.train_fraction))
    assert table.loc[FUSION, "n"] == len(y) - cut == 60
    assert table.loc[FUSION, "n_pos"] == 6
    assert table.loc[FUSION, "f1"] >= table.loc["logistic_regression", "f1"]
    assert table.loc[FUSION, "pr_auc"] > table.loc["logistic_regression", "pr_auc"]
    assert fusion.weights_.sum() == pytest.approx(1.0)
    assert len(table) == 12


def test_relevance_and_runtime(hague, htp):
    _, cols, X = hague
    _, fusion, _, _ = htp
    rel = relevance(fusion, cols)
    assert rel["f"].sum() == pytest.approx(1.0)
    assert set(rel["category"]) <= {"basic", "capability", "altitude", "speed", "nofly", "history"}
    rt = prediction_runtime(fusion, X, repeats=3)
    assert rt["single_row_ms"] > 0 and rt["batch_per_row_ms"] > 0


def test_a_fusion_pickled_before_bagging_still_describes_itself():
    """Model files written before n_bags existed load with the parameters they were fitted with."""
    from sklearn.base import clone

    from dews.fusion import LateFusionClassifier

    old = LateFusionClassifier(threshold=0.5)
    state = old.__getstate__()
    del state["n_bags"], state["random_state"]
    restored = LateFusionClassifier.__new__(LateFusionClassifier)
    restored.__setstate__(state)
    assert restored.get_params()["n_bags"] == 0 and restored.get_params()["threshold"] == 0.5
    assert clone(restored).n_bags == 0
