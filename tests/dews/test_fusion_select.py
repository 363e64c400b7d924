"""Greedy ensemble selection with early stopping (``combine="select"``, issue 17, round 4):
the selection never ranks its inner out-of-fold rows worse than its best member, falls back to
that member when nothing pays, is chosen from out-of-fold scores only (each from a model fitted
on earlier rows), and survives a model file."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import average_precision_score
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from dews.cli import main
from dews.config import CONFIG
from dews.data import hague_path
from dews.fusion import LateFusionClassifier, best_f1_threshold, select_weights
from dews.models import make_score_member
from dews.persist import SavedModel, load_model, save_model


class Memorizer(ClassifierMixin, BaseEstimator):
    """Knows the label of every row it was fitted on (by the row id in column 0): 1 or 0 for a
    seen row, 0.5 for a row later than all of them, 0.25 for an unseen earlier one. Its
    out-of-fold scores are all 0.5 exactly when each comes from a model fitted on earlier rows
    only; a selection that saw its in-sample scores would keep it alone."""

    def fit(self, X, y):
        self.classes_ = np.unique(y)
        self.seen_ = {float(i): float(v == self.classes_[-1]) for i, v in zip(X[:, 0], y)}
        self.last_seen_ = float(np.max(X[:, 0]))
        return self

    def predict_proba(self, X):
        p = np.array([self.seen_.get(float(i), 0.5 if i > self.last_seen_ else 0.25) for i in X[:, 0]])
        return np.c_[1 - p, p]

    def predict(self, X):
        return self.classes_[(self.predict_proba(X)[:, 1] >= 0.5).astype(int)]


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(11)
    n = 160
    Z = rng.normal(size=(n, 3))
    score = np.clip(np.round(5 + 2 * Z[:, 0] + Z[:, 1] + rng.normal(0, 1, n)), 1, 10)
    X = np.c_[np.arange(n, dtype=float), Z]  # column 0: the row id (the test members' key)
    return X, (score >= 7).astype(int), score


def _members():
    return [("lr", LogisticRegression()), ("nb", GaussianNB()),
            ("tree", DecisionTreeClassifier(max_depth=3, random_state=0))]


def _copies(w):
    """The whole copy counts behind weights ``counts / total`` (``total <= 20``)."""
    total = next(k for k in range(1, 21) if np.allclose(w * k, np.round(w * k)))
    return np.round(w * total).astype(int)


# scores on a grid of quarters: sums of copies are exact, so ties are the same however summed
_columns = st.integers(1, 5).flatmap(lambda k: st.tuples(
    arrays(np.float64, (24, k), elements=st.sampled_from([0.0, 0.25, 0.5, 0.75, 1.0])),
    arrays(np.int64, 24, elements=st.integers(0, 1)).filter(lambda y: 0 < y.sum() < 24)))


@settings(max_examples=80, deadline=None)
@given(_columns, st.sampled_from([0.0, 0.01, 0.1]))
def test_the_selection_never_ranks_below_its_best_member(data, min_gain):
    P, y = data
    w = select_weights(P, y, 20, min_gain)
    assert np.isclose(w.sum(), 1) and (w >= 0).all()
    copies = _copies(w)
    assert copies.sum() <= 20 and np.allclose(copies / copies.sum(), w)
    best = max(average_precision_score(y, P[:, j]) for j in range(P.shape[1]))
    assert average_precision_score(y, P @ copies) >= best


@settings(max_examples=60, deadline=None)
@given(_columns)
def test_with_nothing_worth_adding_the_selection_is_the_first_best_member(data):
    P, y = data
    single = [average_precision_score(y, P[:, j]) for j in range(P.shape[1])]
    first = int(np.argmax(single))
    np.testing.assert_array_equal(select_weights(P, y, 20, np.inf), np.eye(P.shape[1])[first])


def test_a_second_member_is_added_only_when_it_pays():
    # each column finds a different half of the positives: their mean finds all of them
    y = np.array([1, 1, 0, 0, 1, 1, 0, 0])
    P = np.array([[.9, .1], [.8, .2], [.1, .3], [.2, .4], [.3, .9], [.35, .8], [.4, .1], [.5, .2]])
    assert average_precision_score(y, P.mean(axis=1)) > max(average_precision_score(y, P[:, j]) for j in (0, 1))
    # column 0 first (the better alone), column 1 once (AP 1), then nothing can gain: stop
    np.testing.assert_array_equal(select_weights(P, y, 20, 0.01), [0.5, 0.5])
    np.testing.assert_array_equal(select_weights(P, y, 20, 1.0), [1, 0])  # a gain of 1 is never reached


def test_one_class_or_no_member_is_handled():
    P = np.random.default_rng(0).random((10, 3))
    np.testing.assert_array_equal(select_weights(P, np.zeros(10)), np.full(3, 1 / 3))
    assert select_weights(P[:, :0], np.r_[np.zeros(5), np.ones(5)]).shape == (0,)


def test_the_fusion_selects_on_the_inner_out_of_fold_scores(toy):
    X, y, _ = toy
    f = LateFusionClassifier(_members(), combine="select").fit(X, y)
    scored = ~np.isnan(f.oof_scores_).any(axis=1)
    P = f.oof_scores_[scored]
    np.testing.assert_array_equal(f.weights_, select_weights(P, y[scored], f.n_rounds, CONFIG.select_min_gain))
    assert f.threshold_ == best_f1_threshold(P @ f.weights_, y[scored])
    M = f.model_scores(X, used_only=False)
    np.testing.assert_allclose(f.predict_proba(X)[:, 1], np.clip(M @ f.weights_, 0, 1), atol=1e-12)
    assert ((f.predict(X) == 1) == (f.fuse(M) >= f.threshold_)).all()
    # bagging and weighting do not apply: the same selection whatever they say
    other = LateFusionClassifier(_members(), combine="select", n_bags=0, weighting="equal").fit(X, y)
    np.testing.assert_array_equal(other.weights_, f.weights_)


def test_inner_scores_come_only_from_models_fitted_on_earlier_rows(toy):
    X, y, _ = toy
    f = LateFusionClassifier([*_members(), ("memo", Memorizer())], combine="select").fit(X, y)
    scored = ~np.isnan(f.oof_scores_).any(axis=1)
    # every scored row was later than all the rows its model saw: the memorizer said 0.5, a
    # constant (chance-level) ranking, and is never selected
    assert scored.sum() > 50 and (f.oof_scores_[scored, 3] == 0.5).all() and f.weights_[3] == 0
    # the check can fail: on in-sample scores the memorizer ranks perfectly and is all that is kept
    inside = np.c_[f.oof_scores_[scored, :3], y[scored]]
    np.testing.assert_array_equal(select_weights(inside, y[scored]), [0, 0, 0, 1])


def test_with_combine_select_equals_fitting_with_it(toy):
    X, y, score = toy
    members = [*_members(), make_score_member(7)]
    direct = LateFusionClassifier(members, combine="select").fit(X, y, threat_score=score)
    other = LateFusionClassifier(members, n_bags=3).fit(X, y, threat_score=score).with_combine("select")
    np.testing.assert_array_equal(other.weights_, direct.weights_)
    assert other.threshold_ == direct.threshold_
    np.testing.assert_array_equal(other.predict_proba(X), direct.predict_proba(X))


def test_model_file_round_trip_is_exact(toy, tmp_path):
    X, y, score = toy
    f = LateFusionClassifier([*_members(), make_score_member(7)], combine="select").fit(X, y, threat_score=score)
    path = save_model(SavedModel(f, [f"f{i}" for i in range(X.shape[1])], "threat_score", 7), tmp_path / "m.dews")
    back = load_model(path).estimator
    assert back.combine == "select" and back.names_ == f.names_
    np.testing.assert_array_equal(back.weights_, f.weights_)
    assert back.threshold_ == f.threshold_
    np.testing.assert_array_equal(back.predict_proba(X), f.predict_proba(X))
    np.testing.assert_array_equal(back.predict(X), f.predict(X))


def test_fit_selects_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "m.dews"
    capsys.readouterr()
    assert main(["fit", "--table", str(hague_path()), "--threshold", "MTP", "--time-column", "t_start",
                 "--models", "logistic_regression,naive_bayes", "--fusion-combine", "select",
                 "--out", str(out), "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    saved = load_model(out)
    assert saved.estimator.combine == "select" and saved.meta["fusion_combine"] == "select"
    assert sum(summary["weights"].values()) == pytest.approx(1.0)
