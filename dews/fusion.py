"""Late fusion of the suite (section 2.4.3): ``y(t) = sum_i w_i M_i(t)``.

The weights ``w_i`` are chosen by nested time-series cross-validation *on the training rows
only*: each base model is refitted on the earlier part of every inner ``TimeSeriesSplit`` fold
and scored on the later part, and the weights maximise the PR-AUC (average precision) of the
pooled inner out-of-fold fused scores. The search runs over the simplex lattice with step
``1 / n_rounds`` by greedy forward selection with replacement (Caruana et al., 2004): a full grid
over 11 weights is out of reach, the greedy walk visits the lattice points that matter. The
decision threshold is the one that maximises F1 on the same inner out-of-fold scores. Finally
every base model is refitted on all training rows.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import Any

import numpy as np
from sklearn import config_context
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.metrics import average_precision_score, precision_recall_curve
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.multiclass import check_classification_targets, type_of_target
from sklearn.utils.validation import check_is_fitted, validate_data

from .config import CONFIG
from .splits import chrono_splits

__all__ = ["LateFusionClassifier", "greedy_weights", "best_f1_threshold"]


def _positive_proba(estimator, X, positive) -> np.ndarray:
    proba = estimator.predict_proba(X)
    classes = list(estimator.classes_)
    if positive not in classes:
        return np.zeros(len(X))
    return proba[:, classes.index(positive)]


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
    counts = np.zeros(n_models, dtype=int)
    total = np.zeros(len(y))
    for r in range(1, n_rounds + 1):
        best, best_j = -np.inf, 0
        for j in range(n_models):
            score = average_precision_score(y, (total + P[:, j]) / r)
            if score > best + 1e-12:
                best, best_j = score, j
        counts[best_j] += 1
        total += P[:, best_j]
    return counts / counts.sum()


def best_f1_threshold(scores: np.ndarray, y: np.ndarray, default: float = 0.5) -> float:
    """Score threshold with the highest F1 (``score >= threshold`` is positive)."""
    if np.unique(y).size < 2:
        return default
    precision, recall, thresholds = precision_recall_curve(y, scores)
    f1 = np.where(precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-12), 0)
    i = int(np.argmax(f1[:-1]))
    return float(thresholds[i])


class LateFusionClassifier(ClassifierMixin, BaseEstimator):
    """Weighted sum of the positive-class probabilities of a suite of binary classifiers.

    Parameters
    ----------
    estimators : list of (str, classifier) or None, default=None
        Base models; ``None`` means the 11 DEWS pipelines of :func:`dews.models.make_suite`.
    n_splits : int, default=3
        Inner ``TimeSeriesSplit`` folds (on training rows, in time order) for the weights.
    n_rounds : int, default=20
        Lattice resolution of the weight search (weights are multiples of ``1/n_rounds``).
    threshold : float or "f1", default=0.5
        Decision threshold on the fused score: fixed, or tuned for F1 on the inner folds
        (then ``predict`` may differ from the argmax of ``predict_proba``, as with
        scikit-learn's ``FixedThresholdClassifier``).

    Attributes
    ----------
    estimators_ : list of fitted classifiers (all refitted on all training rows)
    weights_ : ndarray of shape (n_estimators,)
    threshold_ : float
    oof_scores_ : ndarray, inner out-of-fold probabilities (rows x models), NaN where unscored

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
        "threshold": [StrOptions({"f1"}), Interval(Real, 0, 1, closed="both")],
    }

    def __init__(
        self,
        estimators: list[tuple[str, Any]] | None = None,
        n_splits: int = CONFIG.inner_splits,
        n_rounds: int = 20,
        threshold: str | float = 0.5,
    ):
        self.estimators = estimators
        self.n_splits = n_splits
        self.n_rounds = n_rounds
        self.threshold = threshold

    def _base(self) -> list[tuple[str, Any]]:
        if self.estimators is None:
            from .models import make_suite

            return make_suite()
        return list(self.estimators)

    def fit(self, X, y):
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
        P = np.full((len(y), len(base)), np.nan)
        for train, test in chrono_splits(yb, self.n_splits):
            for j, (_, est) in enumerate(base):
                model = clone(est).fit(X[train], y[train])
                P[test, j] = _positive_proba(model, X[test], positive)
        scored = ~np.isnan(P).any(axis=1)
        self.oof_scores_ = P
        if scored.sum() and np.unique(yb[scored]).size == 2:
            self.weights_ = greedy_weights(P[scored], yb[scored], self.n_rounds)
            fused = P[scored] @ self.weights_
            self.threshold_ = (
                best_f1_threshold(fused, yb[scored]) if self.threshold == "f1" else float(self.threshold)
            )
        else:  # too few rows or positives for inner folds: equal weights
            self.weights_ = np.full(len(base), 1.0 / len(base))
            self.threshold_ = 0.5 if self.threshold == "f1" else float(self.threshold)
        # every model is refitted (their single scores are reported); only w_i > 0 ones predict
        self.estimators_ = [clone(est).fit(X, y) for _, est in base]
        return self

    def model_scores(self, X, used_only: bool = True) -> np.ndarray:
        """Positive-class probability of each base model (NaN for zero-weight ones if ``used_only``)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite="allow-nan", dtype=np.float64)
        out = np.full((X.shape[0], len(self.estimators_)), np.nan)
        # X was checked above (no infinities); when it has no NaN either, the base models'
        # repeated finiteness checks are skipped (a quarter of a single-row prediction)
        with config_context(assume_finite=not np.isnan(X).any()):
            for j, est in enumerate(self.estimators_):
                if self.weights_[j] > 0 or not used_only:
                    out[:, j] = _positive_proba(est, X, self.classes_[1])
        return out

    def decision_function(self, X) -> np.ndarray:
        """Fused score ``sum_i w_i M_i(x)`` in [0, 1], shifted by the decision threshold."""
        return self._fused(X) - self.threshold_

    def _fused(self, X) -> np.ndarray:
        S = self.model_scores(X)
        used = self.weights_ > 0
        return S[:, used] @ self.weights_[used]

    def predict_proba(self, X) -> np.ndarray:
        s = np.clip(self._fused(X), 0.0, 1.0)
        return np.c_[1.0 - s, s]

    def predict(self, X) -> np.ndarray:
        check_is_fitted(self)
        return self.classes_[(self._fused(X) >= self.threshold_).astype(int)]

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.classifier_tags.multi_class = False
        from sklearn.utils import get_tags

        tags.input_tags.allow_nan = all(get_tags(e).input_tags.allow_nan for _, e in self._base())
        return tags
