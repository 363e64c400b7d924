"""Stacking (``combine="stack"``) and the member trained on the threat score (issue 17):
the meta-learner sees only out-of-fold member scores, its threshold comes from its own
out-of-fold scores, both are deterministic under a seed and survive a model file."""

import numpy as np
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LinearRegression, LogisticRegression
from sklearn.naive_bayes import GaussianNB

from dews.fusion import (LateFusionClassifier, best_f1_threshold, fits_threat_score, logit_columns,
                         stack_oof_scores, stack_weights)
from dews.models import SCORE_MEMBER, ThreatScoreClassifier, make_score_member
from dews.persist import SavedModel, load_model, save_model
from dews.splits import chrono_splits


class Memorizer(ClassifierMixin, BaseEstimator):
    """Knows the label of every row it was fitted on (by the row id in column 0) and nothing
    else: 1 or 0 for a seen row, 0.5 for an unseen one. A meta-learner that saw in-sample
    scores would lean on it; one that sees only out-of-fold scores sees a constant 0.5."""

    def fit(self, X, y):
        self.classes_ = np.unique(y)
        self.seen_ = {float(i): int(v == self.classes_[-1]) for i, v in zip(X[:, 0], y)}
        return self

    def predict_proba(self, X):
        p = np.array([self.seen_.get(float(i), 0.5) for i in X[:, 0]])
        return np.c_[1 - p, p]

    def predict(self, X):
        return self.classes_[(self.predict_proba(X)[:, 1] >= 0.5).astype(int)]


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(5)
    n = 160
    Z = rng.normal(size=(n, 3))
    score = np.clip(np.round(5 + 2 * Z[:, 0] + Z[:, 1] + rng.normal(0, 1, n)), 1, 10)
    X = np.c_[np.arange(n, dtype=float), Z]  # column 0: the row id (the memorizer's key)
    return X, (score >= 7).astype(int), score


def _members():
    return [("lr", LogisticRegression()), ("nb", GaussianNB())]


def test_the_meta_learner_never_sees_a_rows_own_fold_score(toy):
    X, y, _ = toy
    f = LateFusionClassifier([*_members(), ("memo", Memorizer())], combine="stack").fit(X, y)
    scored = ~np.isnan(f.oof_scores_).any(axis=1)
    # out of fold, the memorizer only ever said 0.5: its logit 0 earns an L2 coefficient of exactly 0
    assert (f.oof_scores_[scored, 2] == 0.5).all() and f.weights_[2] == 0
    # the coefficients are the meta-learner's on the out-of-fold logits, nothing else
    w, b = stack_weights(logit_columns(f.oof_scores_[scored]), y[scored])
    np.testing.assert_array_equal(f.weights_, w)
    assert f.stack_intercept_ == b
    # the check can fail: on in-sample scores the memorizer would dominate
    inside = np.c_[f.oof_scores_[scored, :2], y[scored]]
    leaked, _ = stack_weights(logit_columns(inside), y[scored])
    assert leaked[2] > 5 * max(abs(leaked[0]), abs(leaked[1]))


def test_the_threshold_comes_from_the_meta_learners_own_out_of_fold_scores(toy):
    X, y, _ = toy
    f = LateFusionClassifier(_members(), combine="stack").fit(X, y)
    scored = ~np.isnan(f.oof_scores_).any(axis=1)
    T, ys = logit_columns(f.oof_scores_[scored]), y[scored]
    oof, rows = stack_oof_scores(T, ys, f.n_splits)
    for train, test in chrono_splits(ys, f.n_splits):  # each fold's scores: a meta fitted on earlier rows
        w, b = stack_weights(T[train], ys[train])
        np.testing.assert_array_equal(oof[np.isin(rows, test)], 1 / (1 + np.exp(-(T[test] @ w + b))))
        assert train.max() < test.min()
    assert f.threshold_ == best_f1_threshold(oof, ys[rows])
    assert ((f.predict(X) == 1) == (f.predict_proba(X)[:, 1] >= f.threshold_)).all()


def test_stacking_is_the_meta_learners_probability(toy):
    X, y, _ = toy
    f = LateFusionClassifier(_members(), combine="stack").fit(X, y)
    z = logit_columns(f.model_scores(X, used_only=False)) @ f.weights_ + f.stack_intercept_
    np.testing.assert_allclose(f.predict_proba(X)[:, 1], 1 / (1 + np.exp(-z)), atol=1e-12)


def _seeded(seed):
    forest = RandomForestClassifier(n_estimators=20, random_state=seed)
    return [*_members(), ("rf", forest), make_score_member(7, random_state=seed)]


def test_stacking_with_the_score_member_is_deterministic_under_a_seed(toy):
    X, y, score = toy
    a, b = (LateFusionClassifier(_seeded(1), combine="stack", random_state=1).fit(X, y, threat_score=score)
            for _ in range(2))
    np.testing.assert_array_equal(a.weights_, b.weights_)
    assert a.threshold_ == b.threshold_ and a.stack_intercept_ == b.stack_intercept_
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))


def test_the_score_member_is_fitted_on_the_threat_score(toy):
    X, y, score = toy
    f = LateFusionClassifier([*_members(), make_score_member(7)], n_bags=3).fit(X, y, threat_score=score)
    member = f.estimators_[2]
    assert f.names_[2] == SCORE_MEMBER and fits_threat_score(member) and not fits_threat_score(f.estimators_[0])
    predicted = member.steps[-1][1].estimator_.predict(member[:-1].transform(X))
    assert len(np.unique(predicted)) > 2 and np.corrcoef(predicted, score)[0, 1] > 0.5  # the score, not 0/1
    assert not np.isnan(f.oof_scores_[~np.isnan(f.oof_scores_[:, 0]), 2]).any()
    with pytest.raises(ValueError, match="threat_score"):
        LateFusionClassifier([*_members(), make_score_member(7)]).fit(X, y)
    with pytest.raises(ValueError, match="threat_score"):
        LateFusionClassifier([*_members(), make_score_member(7)]).fit(X, y, threat_score=score[:-1])


def test_threat_score_classifier_is_a_sigmoid_around_the_threshold():
    X = np.arange(10.0)[:, None]
    m = ThreatScoreClassifier(LinearRegression(), threshold=8).fit(X, X[:, 0] + 1)
    p = m.predict_proba(np.array([[6.5]]))  # predicted score 7.5: half-way between 7 and 8
    np.testing.assert_allclose(p, [[0.5, 0.5]])
    assert list(m.classes_) == [0, 1] and m.predict(np.array([[9.0]]))[0] == 1


def test_with_members_equals_fitting_those_members(toy):
    X, y, score = toy
    full = LateFusionClassifier([*_members(), make_score_member(7)], n_bags=0).fit(X, y, threat_score=score)
    part = full.with_members(["lr", "nb"])
    direct = LateFusionClassifier(_members(), n_bags=0).fit(X, y)
    np.testing.assert_array_equal(part.weights_, direct.weights_)
    assert part.threshold_ == direct.threshold_ and part.names_ == ["lr", "nb"]
    np.testing.assert_array_equal(part.predict_proba(X), direct.predict_proba(X))
    with pytest.raises(ValueError, match="not members"):
        full.with_members(["lr", "svm"])


@pytest.mark.parametrize("combine", ["stack", "rank"])
def test_model_file_round_trip_with_the_score_member(toy, tmp_path, combine):
    X, y, score = toy
    f = LateFusionClassifier([*_members(), make_score_member(7)], combine=combine, n_bags=3).fit(
        X, y, threat_score=score)
    path = save_model(SavedModel(f, [f"f{i}" for i in range(X.shape[1])], "threat_score", 7), tmp_path / "m.dews")
    back = load_model(path).estimator
    assert back.combine == combine and back.names_ == f.names_
    np.testing.assert_array_equal(back.predict_proba(X), f.predict_proba(X))
    np.testing.assert_array_equal(back.predict(X), f.predict(X))
