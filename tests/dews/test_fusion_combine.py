"""The late fusion's combine rules (issue 17): sum, logit and rank averaging of the members."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.linear_model import LogisticRegression
from sklearn.naive_bayes import GaussianNB
from sklearn.tree import DecisionTreeClassifier

from dews.fusion import COMBINE_RULES, LOGIT_CLIP, LateFusionClassifier, logit_columns, rank_columns
from dews.persist import SavedModel, load_model, save_model


def _members():
    return [("lr", LogisticRegression()), ("nb", GaussianNB()),
            ("tree", DecisionTreeClassifier(max_depth=3, random_state=0))]


@pytest.fixture(scope="module")
def toy():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(150, 4))
    y = (X[:, 0] + 0.8 * X[:, 1] + rng.normal(0, 0.8, 150) > 0.9).astype(int)
    return X, y


@pytest.fixture(scope="module")
def fitted(toy):
    X, y = toy
    return {rule: LateFusionClassifier(_members(), combine=rule, n_bags=5).fit(X, y) for rule in COMBINE_RULES}


@pytest.mark.parametrize("rule", COMBINE_RULES)
def test_with_combine_equals_fitting_with_that_rule(fitted, rule, toy):
    X, _ = toy
    other = fitted["sum"].with_combine(rule)
    direct = fitted[rule]
    np.testing.assert_array_equal(other.weights_, direct.weights_)
    assert other.threshold_ == direct.threshold_
    np.testing.assert_array_equal(other.predict_proba(X), direct.predict_proba(X))
    assert fitted["sum"].combine == "sum"  # the original is left as it was


def test_the_sum_rule_is_the_weighted_sum(fitted, toy):
    X, _ = toy
    f = fitted["sum"]
    M = f.model_scores(X, used_only=False)
    np.testing.assert_allclose(f.predict_proba(X)[:, 1], np.clip(M @ f.weights_, 0, 1), atol=1e-12)


def test_the_logit_rule_is_the_sigmoid_of_the_mean_logit(fitted, toy):
    X, _ = toy
    f = fitted["logit"]
    M = np.clip(f.model_scores(X, used_only=False), LOGIT_CLIP, 1 - LOGIT_CLIP)
    expected = 1 / (1 + np.exp(-(np.log(M / (1 - M)) @ f.weights_)))
    np.testing.assert_allclose(f.predict_proba(X)[:, 1], expected, atol=1e-12)


def test_the_rank_rule_places_scores_among_the_inner_out_of_fold_scores(fitted, toy):
    X, _ = toy
    f = fitted["rank"]
    P = f.oof_scores_[~np.isnan(f.oof_scores_).any(axis=1)]
    np.testing.assert_array_equal(f.rank_reference_, np.sort(P, axis=0))
    M = f.model_scores(X, used_only=False)
    brute = np.array([[(np.sum(P[:, j] < m) + 0.5 * np.sum(P[:, j] == m)) / len(P) for j, m in enumerate(row)]
                      for row in M])
    np.testing.assert_allclose(f.predict_proba(X)[:, 1], brute @ f.weights_, atol=1e-12)
    assert ((f.predict(X) == 1) == (f.predict_proba(X)[:, 1] >= f.threshold_)).all()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=1, max_size=30), st.lists(st.floats(0, 1), min_size=1, max_size=30))
def test_rank_columns_is_a_monotone_map_into_the_unit_interval(reference, values):
    ref = np.sort(np.array(reference))[:, None]
    v = np.sort(np.array(values))
    r = rank_columns(v[:, None], ref)[:, 0]
    assert ((0 <= r) & (r <= 1)).all() and (np.diff(r) >= 0).all()
    np.testing.assert_allclose(rank_columns(ref, ref).mean(), 0.5)  # the reference's own mid-ranks


def test_logit_columns_is_finite_and_odd():
    p = np.array([[0.0, 0.2, 0.5, 0.8, 1.0]])
    z = logit_columns(p)
    assert np.isfinite(z).all() and z[0, 2] == 0
    np.testing.assert_allclose(z, -logit_columns(1 - p), atol=1e-12)


def test_a_single_member_fusion_keeps_the_members_ranking(toy):
    X, y = toy
    for rule in COMBINE_RULES:
        f = LateFusionClassifier([("lr", LogisticRegression())], combine=rule, n_bags=0).fit(X, y)
        member = f.model_scores(X)[:, 0]
        fused = f.predict_proba(X)[:, 1]
        order = np.argsort(member, kind="stable")
        assert (np.diff(fused[order]) >= -1e-15).all(), rule


def test_contributions_are_the_weighted_transformed_members(fitted, toy):
    X, _ = toy
    for rule, f in fitted.items():
        C = f.contributions(f.model_scores(X, used_only=False))
        assert C.shape == (len(X), 3) and (C >= 0).all()
        assert (C[:, f.weights_ == 0] == 0).all()
        if rule in ("sum", "rank", "select"):  # these scores are the row sums of the contributions
            np.testing.assert_allclose(C.sum(axis=1), f.fuse(f.model_scores(X, used_only=False)), atol=1e-12)


def test_an_unknown_rule_is_refused(toy):
    X, y = toy
    with pytest.raises(ValueError, match="combine"):
        LateFusionClassifier(_members(), combine="max").fit(X, y)


@pytest.mark.parametrize("rule", ["logit", "rank", "stack", "select"])
def test_model_file_round_trip_keeps_the_rule_and_its_reference(fitted, rule, toy, tmp_path):
    X, _ = toy
    f = fitted[rule]
    path = save_model(SavedModel(f, [f"f{i}" for i in range(4)], "threat_score", 8), tmp_path / "m.dews")
    back = load_model(path).estimator
    assert back.combine == rule
    np.testing.assert_array_equal(back.predict_proba(X), f.predict_proba(X))
    np.testing.assert_array_equal(back.predict(X), f.predict(X))


@pytest.mark.parametrize("rule", [r for r in COMBINE_RULES if r not in ("stack", "select")])  # these fit weights
def test_equal_weighting_gives_every_member_the_same_weight(fitted, rule, toy):
    X, y = toy
    direct = LateFusionClassifier(_members(), combine=rule, n_bags=5, weighting="equal").fit(X, y)
    np.testing.assert_array_equal(direct.weights_, np.full(3, 1 / 3))
    other = fitted["sum"].with_combine(rule, "equal")
    assert other.threshold_ == direct.threshold_
    np.testing.assert_array_equal(other.predict_proba(X), direct.predict_proba(X))
