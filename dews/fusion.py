"""Late fusion of the suite (section 2.4.3): ``y(t) = sum_i w_i M_i(t)``.

The weights ``w_i`` are chosen by nested time-series cross-validation *on the training rows
only*: each base model is refitted on the earlier part of every inner ``TimeSeriesSplit`` fold
and scored on the later part, and the weights maximise the PR-AUC (average precision) of the
pooled inner out-of-fold fused scores. The search runs over the simplex lattice with step
``1 / n_rounds`` by greedy forward selection with replacement (Caruana et al., 2004): a full grid
over 11 weights is out of reach, the greedy walk visits the lattice points that matter. With a
dozen inner positives (HTP) one greedy walk over-fits the inner folds, so by default the walk is
*bagged* (Caruana et al., 2004, section 4.2): it runs on ``n_bags`` seeded random halves of the
model library and the weights are averaged. The decision threshold is by default the one that
maximises F1 on the same inner out-of-fold fused scores (``threshold="f1"``). Finally every
base model is refitted on all training rows.

How the members' probabilities are combined is ``combine``: ``"sum"`` (the weighted sum of the
probabilities, section 2.4.3), ``"logit"`` (the sigmoid of the weighted mean of their logits) or
``"rank"`` (the weighted mean of their mid-ranks among the inner out-of-fold scores of the same
member). The weights are searched on the transformed columns, so that the walk maximises the
average precision of the score that is actually output; the threshold is chosen afterwards on
that score, separately from the ranking.

``"stack"`` is stacking (Wolpert, 1992) on the same inner out-of-fold scores: a logistic
regression (L2, ``C = CONFIG.stack_c``) on the members' logits, fitted on rows whose member
scores all come from models fitted on *earlier* rows only, never on the row itself; the fused
score is its probability. Its decision threshold is chosen on the meta-learner's own
out-of-fold scores (chronological folds of the scored rows: fitted on the earlier ones, scored
on the later), for F1, so that neither the ranking nor the threshold is fitted to a score the
meta-learner was trained on.

``"select"`` is greedy ensemble selection with replacement (Caruana et al., 2004), unbagged,
with early stopping (:func:`select_weights`): it starts from the member with the highest inner
out-of-fold PR-AUC and adds a member copy only while that raises the PR-AUC by at least
``CONFIG.select_min_gain``; the fused score is the weighted sum of the probabilities. Selecting
one member is "the single best member", so on the inner rows the selection ranks at least as
well as its best member. The threshold is chosen for F1 on the selection's inner out-of-fold
scores, as for ``"sum"``.

A member may be trained on the 1-10 threat score instead of the 0/1 label
(:class:`dews.models.ThreatScoreClassifier`): ``fit(X, y, threat_score=s)`` gives it ``s``
where the others get ``y``, in the inner folds and in the final refit alike.
"""

from __future__ import annotations

import copy
from numbers import Integral, Real
from typing import Any

import numpy as np
from sklearn import config_context
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import average_precision_score, precision_recall_curve
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets, type_of_target
from sklearn.utils.validation import check_is_fitted, check_random_state, validate_data

from .config import COMBINE_RULES, CONFIG
from .splits import chrono_splits

__all__ = ["COMBINE_RULES", "LateFusionClassifier", "bagged_weights", "best_f1_threshold", "fits_threat_score",
           "greedy_weights", "logit_columns", "rank_columns", "select_weights", "stack_oof_scores",
           "stack_weights"]

#: Probabilities are clipped to [LOGIT_CLIP, 1 - LOGIT_CLIP] before the logit: a tree model's
#: 0 or 1 would otherwise be an infinite vote (at 1e-3 one member's vote is at most +-6.9).
LOGIT_CLIP = 1e-3


def logit_columns(P: np.ndarray) -> np.ndarray:
    """``log(p / (1 - p))`` of every entry, ``p`` clipped to ``[LOGIT_CLIP, 1 - LOGIT_CLIP]``."""
    p = np.clip(P, LOGIT_CLIP, 1.0 - LOGIT_CLIP)
    return np.log(p) - np.log1p(-p)


def rank_columns(P: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Mid-rank of each entry of column ``j`` among the sorted ``reference[:, j]``, in [0, 1]:
    the share of reference values below it plus half the share equal to it (an empirical CDF
    that a new row can be placed in without refitting anything)."""
    n = reference.shape[0]
    out = np.empty(P.shape, dtype=np.float64)
    for j in range(P.shape[1]):
        ref = reference[:, j]
        out[:, j] = (np.searchsorted(ref, P[:, j], "left") + np.searchsorted(ref, P[:, j], "right")) / (2.0 * n)
    return out


def fits_threat_score(estimator) -> bool:
    """Whether a member (a classifier or a pipeline ending in one) is trained on the threat
    score rather than on the label (:class:`dews.models.ThreatScoreClassifier`)."""
    final = estimator.steps[-1][1] if hasattr(estimator, "steps") else estimator
    return bool(getattr(final, "fits_threat_score", False))


def _positive_proba(estimator, X, positive) -> np.ndarray:
    proba = estimator.predict_proba(X)
    if fits_threat_score(estimator):  # classes 0/1 = below/above the threat threshold
        return proba[:, 1]
    classes = list(estimator.classes_)
    if positive not in classes:
        return np.zeros(len(X))
    return proba[:, classes.index(positive)]


def _average_precision(y: np.ndarray, score: np.ndarray) -> float:
    """``average_precision_score(y, score)`` for 0/1 ``y`` with a positive, bit for bit the same
    arithmetic as scikit-learn's but without its input checks (the weight search calls it
    thousands of times)."""
    if not y.any():
        return float(average_precision_score(y, score))
    order = np.argsort(score, kind="stable")[::-1]
    s = score[order]
    ends = np.r_[np.flatnonzero(np.diff(s)), s.size - 1]  # last row of each distinct score
    tps = np.cumsum(y[order].astype(np.float64))[ends]
    fps = 1 + ends.astype(np.float64) - tps
    precision = np.r_[(tps / (tps + fps))[::-1], 1.0]
    recall = np.r_[(tps / tps[-1])[::-1], 0.0]
    return float(max(0.0, -np.sum(np.diff(recall) * precision[:-1])))


def _greedy_counts(P: np.ndarray, y: np.ndarray, n_rounds: int) -> np.ndarray:
    y = (np.asarray(y) == np.max(y)).astype(int)
    counts = np.zeros(P.shape[1], dtype=int)
    total = np.zeros(len(y))
    for r in range(1, n_rounds + 1):
        best, best_j = -np.inf, 0
        for j in range(P.shape[1]):
            score = _average_precision(y, (total + P[:, j]) / r)
            if score > best + 1e-12:
                best, best_j = score, j
        counts[best_j] += 1
        total += P[:, best_j]
    return counts


def greedy_weights(P: np.ndarray, y: np.ndarray, n_rounds: int = 20) -> np.ndarray:
    """Weights on the simplex lattice (step ``1/n_rounds``) maximising average precision.

    ``P`` has one column of positive-class probabilities per model. Ties go to the earlier
    model, so the result is deterministic.
    """
    n_models = P.shape[1]
    if n_models == 0:
        return np.zeros(0)
    if np.unique(y).size < 2:
        return np.full(n_models, 1.0 / n_models)
    counts = _greedy_counts(P, y, n_rounds)
    return counts / counts.sum()


def select_weights(
    P: np.ndarray, y: np.ndarray, n_rounds: int = 20, min_gain: float = CONFIG.select_min_gain,
) -> np.ndarray:
    """Greedy ensemble selection with replacement and early stopping, maximising average
    precision: start from the best single column (the first of ties), then add the column whose
    extra copy gives the best average precision of the mean (the first of ties) while that
    raises it by at least ``min_gain``, up to ``n_rounds`` copies. Returns counts / total.

    Unlike :func:`greedy_weights`, which always takes ``n_rounds`` steps, a step that does not
    pay is never taken, so the selection's average precision on ``P`` is never below the best
    single column's, and with nothing worth adding it *is* that column (weight 1).
    """
    n_models = P.shape[1]
    if n_models == 0:
        return np.zeros(0)
    if np.unique(y).size < 2:
        return np.full(n_models, 1.0 / n_models)
    y = (np.asarray(y) == np.max(y)).astype(int)
    counts = np.zeros(n_models, dtype=int)
    singles = [_average_precision(y, P[:, j]) for j in range(n_models)]
    first = int(np.argmax(singles))  # argmax: the first of ties
    counts[first], total, current = 1, P[:, first].copy(), singles[first]
    for copies in range(2, n_rounds + 1):
        scores = [_average_precision(y, (total + P[:, j]) / copies) for j in range(n_models)]
        best = int(np.argmax(scores))
        if scores[best] - current < min_gain:
            break
        counts[best] += 1
        total += P[:, best]
        current = scores[best]
    return counts / counts.sum()


def bagged_weights(
    P: np.ndarray, y: np.ndarray, n_rounds: int = 20, n_bags: int = CONFIG.fusion_bags, model_fraction: float = 0.5,
    random_state: Any = 0,
) -> np.ndarray:
    """Bagged ensemble selection: the mean of :func:`greedy_weights` over ``n_bags`` seeded
    random subsets of the models (each model drawn with probability ``model_fraction``, at
    least one per bag). Averaging the walks damps the over-fitting of a single greedy walk to
    few positives; the weights are multiples of ``1/(n_rounds * n_bags)`` summing to 1."""
    n_models = P.shape[1]
    if n_models == 0:
        return np.zeros(0)
    if np.unique(y).size < 2:
        return np.full(n_models, 1.0 / n_models)
    rng = check_random_state(random_state)
    counts = np.zeros(n_models, dtype=int)
    for _ in range(n_bags):
        bag = rng.random_sample(n_models) < model_fraction
        if not bag.any():
            bag[rng.randint(n_models)] = True
        counts[bag] += _greedy_counts(P[:, bag], y, n_rounds)
    return counts / counts.sum()


def best_f1_threshold(scores: np.ndarray, y: np.ndarray, default: float = 0.5) -> float:
    """Score threshold with the highest F1 (``score >= threshold`` is positive)."""
    if np.unique(y).size < 2:
        return default
    precision, recall, thresholds = precision_recall_curve(y, scores)
    f1 = np.where(precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-12), 0)
    i = int(np.argmax(f1[:-1]))
    return float(thresholds[i])


def stack_weights(T: np.ndarray, y: np.ndarray, C: float = CONFIG.stack_c) -> tuple[np.ndarray, float]:
    """Coefficients and intercept of the stacking meta-learner: an L2 logistic regression of
    ``y`` on the columns ``T`` (the members' out-of-fold logits). lbfgs is deterministic."""
    meta = LogisticRegression(C=C, max_iter=1000).fit(T, y)
    return meta.coef_[0].astype(np.float64), float(meta.intercept_[0])


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def stack_oof_scores(T: np.ndarray, y: np.ndarray, n_splits: int, C: float = CONFIG.stack_c) -> tuple[np.ndarray, np.ndarray]:
    """The meta-learner's out-of-fold scores: on chronological folds of the rows of ``T``, it
    is fitted on the earlier rows and scores the later ones. Returns (scores, rows scored)."""
    scores, rows = [], []
    for train, test in chrono_splits(y, n_splits):
        w, b = stack_weights(T[train], y[train], C)
        scores.append(_sigmoid(T[test] @ w + b))
        rows.append(test)
    if not rows:
        return np.zeros(0), np.zeros(0, dtype=int)
    return np.concatenate(scores), np.concatenate(rows)


class LateFusionClassifier(ClassifierMixin, BaseEstimator):
    """Weighted sum of the positive-class probabilities of a suite of binary classifiers.

    Parameters
    ----------
    estimators : list of (str, classifier) or None, default=None
        Base models; ``None`` means the 11 DEWS pipelines of :func:`dews.models.make_suite`.
    n_splits : int, default=3
        Inner ``TimeSeriesSplit`` folds (on training rows, in time order) for the weights.
    n_rounds : int, default=20
        Lattice resolution of each greedy walk (weights are multiples of ``1/n_rounds``, or of
        ``1/(n_rounds * n_bags)`` when bagged).
    n_bags : int, default=25
        Bagged ensemble selection: the greedy walk runs on ``n_bags`` random halves of the
        models and the weights are averaged (:func:`bagged_weights`); 0 is one greedy walk over
        all models (:func:`greedy_weights`).
    threshold : float or "f1", default="f1"
        Decision threshold on the fused score: tuned for F1 on the inner out-of-fold fused
        scores, or fixed (then ``predict`` may differ from the argmax of ``predict_proba``, as
        with scikit-learn's ``FixedThresholdClassifier``).
    random_state : int, RandomState or None, default=0
        Seed of the bags.
    weighting : {"search", "equal"}, default=CONFIG.fusion_weighting
        ``"search"``: the (bagged) greedy weights above; ``"equal"``: ``1 / n`` for every member
        (nothing fitted to the few inner positives; the threshold is still chosen on them).
    combine : {"sum", "logit", "rank", "stack", "select"}, default=CONFIG.fusion_combine
        How the members' probabilities are combined (module docstring); the weights are searched
        on the combined columns and the threshold is chosen on the combined score. ``"stack"``:
        the weights are a logistic regression's coefficients on the members' out-of-fold logits
        (``weighting`` and ``n_bags`` do not apply), plus ``stack_intercept_``. ``"select"``:
        greedy ensemble selection with early stopping (:func:`select_weights`) on the
        probabilities, summed as ``"sum"`` (``weighting`` and ``n_bags`` do not apply).

    Attributes
    ----------
    estimators_ : list of fitted classifiers (all refitted on all training rows)
    weights_ : ndarray of shape (n_estimators,)
    threshold_ : float
    oof_scores_ : ndarray, inner out-of-fold probabilities (rows x models), NaN where unscored
    rank_reference_ : ndarray (scored rows x models), each column sorted; only with ``combine="rank"``
    stack_intercept_ : float, the meta-learner's intercept; only with ``combine="stack"``

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LogisticRegression
    >>> from sklearn.naive_bayes import GaussianNB
    >>> rng = np.random.default_rng(0); X = rng.normal(size=(80, 2)); y = (X[:, 0] > 0).astype(int)
    >>> f = LateFusionClassifier([("lr", LogisticRegression()), ("nb", GaussianNB())]).fit(X, y)
    >>> round(float(f.weights_.sum()), 6)
    1.0
    """

    _parameter_constraints: dict = {
        "estimators": [list, None],
        "n_splits": [Interval(Integral, 2, None, closed="left")],
        "n_rounds": [Interval(Integral, 1, None, closed="left")],
        "n_bags": [Interval(Integral, 0, None, closed="left")],
        "threshold": [StrOptions({"f1"}), Interval(Real, 0, 1, closed="both")],
        "random_state": ["random_state"],
        "combine": [StrOptions(set(COMBINE_RULES))],
        "weighting": [StrOptions({"search", "equal"})],
    }

    def __init__(
        self,
        estimators: list[tuple[str, Any]] | None = None,
        n_splits: int = CONFIG.inner_splits,
        n_rounds: int = 20,
        n_bags: int = CONFIG.fusion_bags,
        threshold: str | float = "f1",
        random_state: Any = CONFIG.seed,
        combine: str = CONFIG.fusion_combine,
        weighting: str = CONFIG.fusion_weighting,
    ):
        self.estimators = estimators
        self.n_splits = n_splits
        self.n_rounds = n_rounds
        self.n_bags = n_bags
        self.threshold = threshold
        self.random_state = random_state
        self.combine = combine
        self.weighting = weighting

    def _base(self) -> list[tuple[str, Any]]:
        if self.estimators is None:
            from .models import make_suite

            return make_suite()
        return list(self.estimators)

    def fit(self, X, y, threat_score=None):
        """Fit the members on inner chronological folds, choose the combination, refit them.

        ``threat_score`` (one number per row, e.g. the 1-10 score the label was thresholded
        from) is the target of the members that :func:`fits_threat_score`; it is needed only
        when there are such members."""
        self._validate_params()
        X, y = validate_data(self, X, y, ensure_all_finite="allow-nan", dtype=np.float64)
        check_classification_targets(y)
        y_type = type_of_target(y, input_name="y", raise_unknown=True)
        if y_type not in ("binary", "multiclass") or np.unique(y).size > 2:
            raise ValueError(f"Only binary classification is supported. The type of the target is {y_type}.")
        self.classes_ = np.unique(y)
        if self.classes_.size < 2:
            raise ValueError("LateFusionClassifier needs samples of both classes; the data has one class")
        positive = self.classes_[1]
        base = self._base()
        self.names_ = [name for name, _ in base]
        yb = (y == positive).astype(int)
        targets = [self._target(est, y, threat_score) for _, est in base]
        P = np.full((len(y), len(base)), np.nan)
        for train, test in chrono_splits(yb, self.n_splits):
            for j, (_, est) in enumerate(base):
                model = clone(est).fit(X[train], targets[j][train])
                P[test, j] = _positive_proba(model, X[test], positive)
        self.oof_scores_, self.oof_labels_ = P, yb
        self._choose_combination()
        # every model is refitted (their single scores are reported); only w_i != 0 ones predict
        self.estimators_ = [clone(est).fit(X, t) for (_, est), t in zip(base, targets)]
        self._compile()
        return self

    @staticmethod
    def _target(estimator, y: np.ndarray, threat_score) -> np.ndarray:
        """What a member is fitted on: the label, or the threat score for a score member."""
        if not fits_threat_score(estimator):
            return y
        if threat_score is None:
            raise ValueError("a member is trained on the threat score: pass fit(X, y, threat_score=...)")
        score = np.asarray(threat_score, dtype=np.float64)
        if score.shape != (len(y),) or not np.isfinite(score).all():
            raise ValueError(f"threat_score must be {len(y)} finite numbers, one per row")
        return score

    def _choose_combination(self) -> None:
        """Weights and threshold (and the rank reference) from the inner out-of-fold scores."""
        P, yb = self.oof_scores_, self.oof_labels_
        scored = ~np.isnan(P).any(axis=1)
        if self.combine == "rank":
            # without scored rows every member votes at 0.5 (below: rank 0, above: 1)
            self.rank_reference_ = np.sort(P[scored], axis=0) if scored.any() else np.full((1, P.shape[1]), 0.5)
        if scored.sum() and np.unique(yb[scored]).size == 2 and self.combine == "stack":
            self._choose_stack(self._transform(P[scored]), yb[scored])
        elif scored.sum() and np.unique(yb[scored]).size == 2:
            T = self._transform(P[scored])
            if self.combine == "select":  # neither weighting nor bagging applies
                self.weights_ = select_weights(T, yb[scored], self.n_rounds, CONFIG.select_min_gain)
            elif getattr(self, "weighting", "search") == "equal":
                self.weights_ = np.full(P.shape[1], 1.0 / P.shape[1])
            elif self.n_bags:
                self.weights_ = bagged_weights(T, yb[scored], self.n_rounds, self.n_bags,
                                               random_state=self.random_state)
            else:
                self.weights_ = greedy_weights(T, yb[scored], self.n_rounds)
            fused = self._link(T @ self.weights_)
            self.threshold_ = (
                best_f1_threshold(fused, yb[scored]) if self.threshold == "f1" else float(self.threshold)
            )
        else:  # too few rows or positives for inner folds: equal weights
            self.weights_ = np.full(P.shape[1], 1.0 / P.shape[1])
            self.threshold_ = 0.5 if self.threshold == "f1" else float(self.threshold)
            if self.combine == "stack":  # the sigmoid of the mean logit, as "logit" would be
                self.stack_intercept_ = 0.0

    def _choose_stack(self, T: np.ndarray, y: np.ndarray) -> None:
        """Stacking: the meta-learner on all scored rows gives the ranking; the threshold is
        chosen for F1 on its out-of-fold scores (its in-sample scores when no fold is usable)."""
        self.weights_, self.stack_intercept_ = stack_weights(T, y, CONFIG.stack_c)
        if self.threshold != "f1":
            self.threshold_ = float(self.threshold)
            return
        oof, rows = stack_oof_scores(T, y, self.n_splits, CONFIG.stack_c)
        if rows.size and np.unique(y[rows]).size == 2:
            self.threshold_ = best_f1_threshold(oof, y[rows])
        else:
            self.threshold_ = best_f1_threshold(_sigmoid(T @ self.weights_ + self.stack_intercept_), y)

    def with_combine(self, combine: str, weighting: str | None = None) -> "LateFusionClassifier":
        """A copy of this fitted fusion with another ``combine`` rule: the same fitted members
        and inner out-of-fold scores, weights and threshold chosen again. Equal to fitting with
        ``combine`` from the start (tested), without refitting a model."""
        self._check_fitted()
        if "oof_labels_" not in self.__dict__:
            raise ValueError("this fusion was fitted before with_combine existed (no oof_labels_); refit it")
        other = copy.copy(self)
        other.combine = combine
        if weighting is not None:
            other.weighting = weighting
        other._validate_params()
        other.__dict__.pop("rank_reference_", None)
        other.__dict__.pop("stack_intercept_", None)
        other._choose_combination()
        return other

    def with_members(self, names) -> "LateFusionClassifier":
        """A copy of this fitted fusion restricted to the named members (in this fusion's
        order): their fitted models and inner out-of-fold scores, weights and threshold chosen
        again (the bags' random draws differ from a fit with these members alone)."""
        self._check_fitted()
        if "oof_labels_" not in self.__dict__:
            raise ValueError("this fusion was fitted before with_members existed (no oof_labels_); refit it")
        unknown = sorted(set(names) - set(self.names_))
        if unknown:
            raise ValueError(f"not members of this fusion: {', '.join(unknown)}")
        keep = [j for j, n in enumerate(self.names_) if n in set(names)]
        other = copy.copy(self)
        other.names_ = [self.names_[j] for j in keep]
        other.estimators_ = [self.estimators_[j] for j in keep]
        base = self._base()
        other.estimators = [base[j] for j in keep]
        other.oof_scores_ = self.oof_scores_[:, keep]
        for attr in ("rank_reference_", "stack_intercept_", "_fast"):
            other.__dict__.pop(attr, None)
        other._choose_combination()
        other._compile()
        return other

    def _compile(self) -> None:
        from ._fast import compile_pipeline

        self._fast = [compile_pipeline(est) for est in self.estimators_]

    def __getstate__(self):
        state = dict(super().__getstate__())  # object.__getstate__ may return __dict__ itself
        state.pop("_fast", None)  # derived from estimators_: rebuilt on load, never stored
        return state

    def __setstate__(self, state):
        # Files written before bagging fused with one unbagged walk: say so, so that
        # get_params() and clone() work on them and describe what they do.
        state = {"n_bags": 0, "random_state": CONFIG.seed, "combine": "sum", "weighting": "search", **state}
        super().__setstate__(state)
        if "estimators_" in self.__dict__:
            self._compile()

    def _check_fitted(self) -> None:
        # check_is_fitted asks for the tags first, and ours ask every base pipeline for
        # theirs: ~0.1 ms, a quarter of a fused single-row prediction. Fitted is cheap to see.
        if "estimators_" not in self.__dict__:
            check_is_fitted(self)

    def _checked(self, X) -> np.ndarray:
        """``X`` as float64, validated once for all base models.

        A plain 2-D float64 ndarray of the fitted width (the single-row case of
        ``Assessor.update`` and ``guardian dews predict``) is checked here in a few
        microseconds; anything else goes through scikit-learn's ``validate_data``.
        """
        if (type(X) is np.ndarray and X.dtype == np.float64 and X.ndim == 2 and X.shape[0] > 0
                and X.shape[1] == self.n_features_in_ and not hasattr(self, "feature_names_in_")
                and not np.isinf(X).any()):
            return X
        return validate_data(self, X, reset=False, ensure_all_finite="allow-nan", dtype=np.float64)

    def model_scores(self, X, used_only: bool = True) -> np.ndarray:
        """Positive-class probability of each base model (NaN for zero-weight ones if ``used_only``)."""
        self._check_fitted()
        X = self._checked(X)
        out = np.full((X.shape[0], len(self.estimators_)), np.nan)
        positive = self.classes_[1]
        fast = getattr(self, "_fast", None) or [None] * len(self.estimators_)
        wanted = [j for j in range(len(self.estimators_)) if self.weights_[j] != 0 or not used_only]
        if all(fast[j] is not None for j in wanted):
            # the compiled pipelines (dews/_fast.py) give the plain pipelines' probabilities
            # without their per-step validation; entering a config_context would cost more
            # than one of their kernels
            for j in wanted:
                out[:, j] = _positive_proba(fast[j], X, positive)
            return out
        # X was checked above (no infinities); without NaN either, the plain pipelines'
        # repeated finiteness checks are skipped.
        with config_context(assume_finite=not np.isnan(X).any()):
            for j in wanted:
                out[:, j] = _positive_proba(fast[j] or self.estimators_[j], X, positive)
        return out

    def decision_function(self, X) -> np.ndarray:
        """Fused score ``sum_i w_i M_i(x)`` in [0, 1], shifted by the decision threshold."""
        return self._fused(X) - self.threshold_

    def _fused(self, X) -> np.ndarray:
        return self.fuse(self.model_scores(X))

    def _transform(self, S: np.ndarray) -> np.ndarray:
        """The members' probabilities as the columns that are averaged (``combine``)."""
        combine = getattr(self, "combine", "sum")
        if combine in ("logit", "stack"):
            return logit_columns(S)
        if combine == "rank":
            return rank_columns(S, self.rank_reference_)
        return S

    def _link(self, mean: np.ndarray) -> np.ndarray:
        """The weighted mean of the transformed columns as the fused score in [0, 1] (the plain
        sum is left unclipped, as it always was; ``predict_proba`` clips it)."""
        combine = getattr(self, "combine", "sum")
        if combine == "stack":
            return _sigmoid(mean + self.stack_intercept_)
        return _sigmoid(mean) if combine == "logit" else mean

    def _transformed_members(self, S: np.ndarray) -> np.ndarray:
        """:meth:`_transform` of the columns with ``w_i != 0`` (the others, which need not have
        been scored, are 0; only stacking has negative weights)."""
        used = self.weights_ != 0
        T = np.zeros(S.shape)
        if self.combine == "rank":  # the reference has a column per member, zero weights included
            T[:, used] = rank_columns(S[:, used], self.rank_reference_[:, used])
        else:
            T[:, used] = self._transform(S[:, used])
        return T

    def fuse(self, S: np.ndarray) -> np.ndarray:
        """The fused score from a :meth:`model_scores` matrix (for ``combine="sum"``
        ``sum_i w_i M_i``, unclipped; zero-weight columns are ignored, so ``used_only=False``
        scores give the same result)."""
        used = self.weights_ != 0  # the sum over the used columns only, as before (same bits)
        return self._link(self._transformed_members(S)[:, used] @ self.weights_[used])

    def contributions(self, S: np.ndarray) -> np.ndarray:
        """How much each member weighs in each row's fused score: ``|w_i T(M_i)|`` (``T`` the
        ``combine`` transform: the probability, its logit or its rank), 0 for zero weights."""
        return np.abs(self._transformed_members(S) * self.weights_)

    def predict_proba(self, X) -> np.ndarray:
        s = np.clip(self._fused(X), 0.0, 1.0)
        return np.c_[1.0 - s, s]

    def predict(self, X) -> np.ndarray:
        self._check_fitted()
        return self.classes_[(self._fused(X) >= self.threshold_).astype(int)]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        from sklearn.utils import get_tags

        tags.input_tags.allow_nan = all(get_tags(e).input_tags.allow_nan for _, e in self._base())
        return tags
