"""DEWS's classifier suite (dissertation section 2.4.3).

Every model is a scikit-learn :class:`~sklearn.pipeline.Pipeline`::

    constant-column removal -> median imputation (+ missing indicators)
    -> Pearson > 0.95 correlation filter -> seeded top-k mutual information
    -> [standardisation] -> classifier

Class imbalance is handled inside the pipeline: ``class_weight="balanced"`` where the classifier
supports it, otherwise :class:`RebalancedClassifier` (seeded random over-sampling of the minority
classes, fitted on the training rows only). Nothing is fitted on a whole table before a split.

The custom transformers and estimators here (:class:`ConstantColumnRemover`,
:class:`CorrelationFilter`, :class:`MutualInfoSelector`, :class:`RebalancedClassifier`,
:class:`WideAndDeepClassifier`) follow the scikit-learn API and pass
``sklearn.utils.estimator_checks.parametrize_with_checks``.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
from numbers import Integral, Real
from typing import Any, Callable

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, MetaEstimatorMixin, clone
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import (
    AdaBoostClassifier,
    ExtraTreesClassifier,
    GradientBoostingClassifier,
    RandomForestClassifier,
    RandomForestRegressor,
)
from sklearn.feature_selection import SelectorMixin
from sklearn.impute import SimpleImputer
from sklearn.linear_model import LogisticRegression
from sklearn.naive_bayes import GaussianNB
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, check_random_state, validate_data

from ._mi import mutual_info_continuous
from .config import CONFIG

__all__ = [
    "ConstantColumnRemover",
    "CorrelationFilter",
    "MutualInfoSelector",
    "RebalancedClassifier",
    "SCORE_MEMBER",
    "ThreatScoreClassifier",
    "WideAndDeepClassifier",
    "MODEL_NAMES",
    "make_model",
    "make_score_member",
    "make_suite",
    "param_grid",
    "selected_features",
]


# --------------------------------------------------------------------------- transformers


class _FittedSupportSelector(SelectorMixin, BaseEstimator):
    """A selector whose ``fit`` sets the boolean column mask ``support_``."""

    def _get_support_mask(self):
        check_is_fitted(self)
        return self.support_


class ConstantColumnRemover(_FittedSupportSelector):
    """Drop columns whose observed (non-missing) values are all equal.

    Missing values are ignored when deciding; an all-missing column is constant.

    Examples
    --------
    >>> import numpy as np
    >>> ConstantColumnRemover().fit_transform(np.array([[1., 2.], [1., 3.]]))
    array([[2.],
           [3.]])
    """

    _parameter_constraints: dict = {}

    def fit(self, X, y=None):
        X = validate_data(self, X, ensure_all_finite="allow-nan", dtype=np.float64)
        with np.errstate(invalid="ignore"), _quiet_nan():
            lo = np.nanmin(X, axis=0) if X.shape[0] else np.zeros(X.shape[1])
            hi = np.nanmax(X, axis=0) if X.shape[0] else np.zeros(X.shape[1])
        self.support_ = ~((lo == hi) | np.isnan(lo))
        return self

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = True
        return tags


class CorrelationFilter(_FittedSupportSelector):
    """Keep one feature of every pair whose absolute Pearson correlation exceeds ``threshold``.

    Columns are scanned left to right; a column is dropped if it correlates above the threshold
    with a column already kept. Constant columns have no correlation and are kept (remove them
    first with :class:`ConstantColumnRemover`).

    Parameters
    ----------
    threshold : float, default=0.95
        Absolute Pearson correlation above which the later column of a pair is dropped.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[1., 2., 0.], [2., 4., 1.], [3., 6.1, 0.]])
    >>> CorrelationFilter().fit(X).get_support().tolist()
    [True, False, True]
    """

    _parameter_constraints: dict = {"threshold": [Interval(Real, 0, 1, closed="both")]}

    def __init__(self, threshold: float = CONFIG.corr_threshold):
        self.threshold = threshold

    def fit(self, X, y=None):
        self._validate_params()
        X = validate_data(self, X, dtype=np.float64)
        n = X.shape[1]
        keep = np.ones(n, dtype=bool)
        if X.shape[0] > 1 and n > 1:
            Z = X - X.mean(axis=0)
            norm = np.sqrt((Z**2).sum(axis=0))
            ok = norm > 0
            Z[:, ok] /= norm[ok]
            C = np.clip(np.abs(Z.T @ Z), 0.0, 1.0)
            C[~ok, :] = 0.0
            C[:, ~ok] = 0.0
            for j in range(n):
                if not keep[j]:
                    continue
                later = np.arange(j + 1, n)
                drop = later[C[j, later] > self.threshold]
                keep[drop] = False
        self.support_ = keep
        return self


class MutualInfoSelector(_FittedSupportSelector):
    """Select the ``k`` features with the highest mutual information with the class (seeded).

    Parameters
    ----------
    k : int, default=20
        Number of features kept (all of them when there are fewer).
    n_neighbors : int, default=3
        Neighbours of the k-NN mutual-information estimator.
    random_state : int, RandomState or None, default=0
        Seed of the estimator's jitter, so that the same data select the same features.

    Attributes
    ----------
    scores_ : ndarray of shape (n_features,)
        Estimated mutual information of each feature.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.normal(size=(60, 3)); y = (X[:, 1] > 0).astype(int)
    >>> MutualInfoSelector(k=1).fit(X, y).get_support().tolist()
    [False, True, False]
    """

    _parameter_constraints: dict = {
        "k": [Interval(Integral, 1, None, closed="left")],
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
    }

    def __init__(self, k: int = 20, n_neighbors: int = 3, random_state: Any = 0):
        self.k = k
        self.n_neighbors = n_neighbors
        self.random_state = random_state

    def fit(self, X, y):
        self._validate_params()
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        n_neighbors = max(1, min(self.n_neighbors, X.shape[0] - 1))
        if X.shape[0] > 1 and np.unique(y).size > 1:
            # same estimator and seeding as sklearn's mutual_info_classif, vectorised
            self.scores_ = mutual_info_continuous(X, y, n_neighbors, self.random_state)
        else:
            self.scores_ = np.zeros(X.shape[1])
        k = min(self.k, X.shape[1])
        order = np.argsort(-self.scores_, kind="stable")
        mask = np.zeros(X.shape[1], dtype=bool)
        mask[order[:k]] = True
        self.support_ = mask
        return self

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags


class _quiet_nan:
    """Silence numpy's all-NaN-slice warning locally (never globally)."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.filterwarnings("ignore", message="All-NaN slice encountered")
        return self

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


# --------------------------------------------------------------------------- imbalance


def _estimator_has(attr: str) -> Callable[[Any], bool]:
    def check(self):
        if hasattr(self, "estimator_"):
            return hasattr(self.estimator_, attr)
        return hasattr(self.estimator, attr)

    return check


class RebalancedClassifier(MetaEstimatorMixin, ClassifierMixin, BaseEstimator):
    """Fit ``estimator`` on a class-balanced, seeded random over-sample of the training rows.

    For classifiers without ``class_weight`` (k-NN, naive Bayes, boosting, MLP): every class
    is over-sampled with replacement up to the size of the largest one. Only ``fit`` sees the
    resampled rows; prediction is untouched.

    Parameters
    ----------
    estimator : classifier
        The classifier to fit on the balanced sample.
    random_state : int, RandomState or None, default=0
        Seed of the over-sampling.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.neighbors import KNeighborsClassifier
    >>> X = np.r_[np.zeros((9, 1)), np.ones((1, 1))]; y = np.r_[np.zeros(9), 1]
    >>> RebalancedClassifier(KNeighborsClassifier(1)).fit(X, y).predict([[1.0]])
    array([1.])
    """

    _parameter_constraints: dict = {"estimator": [HasMethods(["fit", "predict"])], "random_state": ["random_state"]}

    def __init__(self, estimator, random_state: Any = 0):
        self.estimator = estimator
        self.random_state = random_state

    def fit(self, X, y):
        self._validate_params()
        X, y = validate_data(self, X, y, ensure_all_finite=False, dtype=None)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        counts = np.bincount(codes)
        rng = check_random_state(self.random_state)
        idx = [np.flatnonzero(codes == c) for c in range(len(self.classes_))]
        target = counts.max()
        parts = [
            np.r_[ix, rng.choice(ix, target - ix.size, replace=True)] if ix.size < target else ix
            for ix in idx
        ]
        rows = np.sort(np.concatenate(parts))
        self.estimator_ = clone(self.estimator).fit(X[rows], y[rows])
        return self

    def predict(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite=False, dtype=None)
        return self.estimator_.predict(X)

    @available_if(_estimator_has("predict_proba"))
    def predict_proba(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite=False, dtype=None)
        return self.estimator_.predict_proba(X)

    @available_if(_estimator_has("decision_function"))
    def decision_function(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite=False, dtype=None)
        return self.estimator_.decision_function(X)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        inner = clone(self.estimator).__sklearn_tags__()
        tags.input_tags.allow_nan = inner.input_tags.allow_nan
        tags.input_tags.sparse = False
        return tags


# --------------------------------------------------------------------------- threat-score member


class ThreatScoreClassifier(ClassifierMixin, BaseEstimator):
    """A fusion member trained on the 1-10 threat score instead of the 0/1 label (issue 17).

    ``fit(X, score)`` fits ``estimator`` (a regressor) on the score itself, so that the member
    learns the order *within* each class (a 7 is nearer an 8 than a 2 is), which the label
    throws away. ``predict_proba`` gives ``sigmoid(prediction - (threshold - 0.5))`` for the
    class "score >= threshold" (column 1; classes are ``[0, 1]``): a probability that is 0.5
    half-way between the last negative and the first positive score. The late fusion passes it
    the threat score (``LateFusionClassifier.fit(X, y, threat_score=...)``), the others the label.

    Parameters
    ----------
    estimator : regressor
    threshold : int, default=8
        The threat score of the positive class (HTP ``>= 8``).

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LinearRegression
    >>> X = np.arange(10.0)[:, None]; s = np.arange(1.0, 11.0)
    >>> m = ThreatScoreClassifier(LinearRegression(), threshold=8).fit(X, s)
    >>> m.predict([[0.0], [9.0]]).tolist()
    [0, 1]
    """

    #: the late fusion fits this member on the threat score (``dews.fusion.fits_threat_score``)
    fits_threat_score = True

    _parameter_constraints: dict = {
        "estimator": [HasMethods(["fit", "predict"])],
        "threshold": [Interval(Real, None, None, closed="neither")],
    }

    def __init__(self, estimator, threshold: float = 8):
        self.estimator = estimator
        self.threshold = threshold

    def fit(self, X, y):
        self._validate_params()
        X, y = validate_data(self, X, y, ensure_all_finite=False, dtype=np.float64, y_numeric=True)
        self.classes_ = np.array([0, 1])
        self.estimator_ = clone(self.estimator).fit(X, y)
        return self

    def predict_proba(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite=False, dtype=np.float64)
        p = 1.0 / (1.0 + np.exp(-(self.estimator_.predict(X) - (self.threshold - 0.5))))
        return np.c_[1.0 - p, p]

    def predict(self, X):
        return self.classes_[(self.predict_proba(X)[:, 1] >= 0.5).astype(int)]


#: The name of the threat-score member in a suite (``make_score_member``).
SCORE_MEMBER = "threat_score_forest"


def make_score_member(threshold: int, *, random_state: int = CONFIG.seed) -> tuple[str, Pipeline]:
    """The threat-score member: the DEWS pipeline (top-30 mutual information with the score)
    ending in a random-forest regressor of the score behind :class:`ThreatScoreClassifier`."""
    pipe = make_model("random_forest", k=30, random_state=random_state)
    forest = RandomForestRegressor(n_estimators=200, min_samples_leaf=2, random_state=random_state)
    pipe.steps[-1] = ("model", ThreatScoreClassifier(forest, threshold=threshold))
    return SCORE_MEMBER, pipe


# --------------------------------------------------------------------------- wide and deep


class WideAndDeepClassifier(ClassifierMixin, BaseEstimator):
    """A small wide-and-deep network (torch) behind the scikit-learn classifier API.

    The wide part is a linear layer on the standardised inputs, the deep part an MLP with ReLU;
    their logits are summed and trained with (class-weighted) cross-entropy by full-batch Adam,
    in float64 on one CPU thread, seeded. Its state (pickle, skops) holds the weights as float64
    numpy arrays; ``torch.save`` bytes from format-1 model files are restored with
    ``torch.load(..., weights_only=True)`` under :func:`legacy_torch_weights` only.

    Parameters
    ----------
    hidden : tuple of int, default=(32, 16)
        Widths of the deep part.
    epochs : int, default=150
        Full-batch training epochs.
    learning_rate : float, default=0.01
    weight_decay : float, default=1e-3
        L2 penalty (Adam's weight decay).
    class_weight : {"balanced"}, dict or None, default="balanced"
        Class weights of the loss; "balanced" handles class imbalance.
    random_state : int or None, default=0
        Seed of the initialisation.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.r_[np.zeros((10, 2)), np.ones((10, 2))]; y = np.r_[np.zeros(10), np.ones(10)]
    >>> WideAndDeepClassifier(epochs=50).fit(X, y).predict([[1.0, 1.0]])
    array([1.])
    """

    _parameter_constraints: dict = {
        "hidden": [tuple, list],
        "epochs": [Interval(Integral, 1, None, closed="left")],
        "learning_rate": [Interval(Real, 0, None, closed="neither")],
        "weight_decay": [Interval(Real, 0, None, closed="left")],
        "class_weight": [StrOptions({"balanced"}), dict, None],
        "random_state": [Interval(Integral, 0, None, closed="left"), None],
    }

    def __init__(
        self,
        hidden: tuple[int, ...] = (32, 16),
        epochs: int = 150,
        learning_rate: float = 0.01,
        weight_decay: float = 1e-3,
        class_weight: str | None = "balanced",
        random_state: int | None = 0,
    ):
        self.hidden = hidden
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.class_weight = class_weight
        self.random_state = random_state

    def _build(self, n_in: int, n_out: int):
        import torch
        from torch import nn

        class _Net(nn.Module):
            def __init__(self, n_in: int, hidden: tuple[int, ...], n_out: int):
                super().__init__()
                self.wide = nn.Linear(n_in, n_out)
                layers: list[nn.Module] = []
                prev = n_in
                for h in hidden:
                    layers += [nn.Linear(prev, int(h)), nn.ReLU()]
                    prev = int(h)
                layers.append(nn.Linear(prev, n_out))
                self.deep = nn.Sequential(*layers)

            def forward(self, x):
                return self.wide(x) + self.deep(x)

        return _Net(n_in, tuple(self.hidden), n_out).to(torch.float64)

    def fit(self, X, y):
        import torch

        self._validate_params()
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        if self.classes_.size < 2:
            raise ValueError(
                "WideAndDeepClassifier needs samples of at least 2 classes in the data, "
                f"but the data contains only one class: {self.classes_[0]!r}"
            )
        torch.set_num_threads(1)
        self.mean_ = X.mean(axis=0)
        scale = X.std(axis=0)
        self.scale_ = np.where(scale > 0, scale, 1.0)
        Xs = torch.from_numpy((X - self.mean_) / self.scale_)
        target = torch.from_numpy(codes.astype(np.int64))
        n_classes = self.classes_.size
        if self.class_weight == "balanced":
            counts = np.bincount(codes, minlength=n_classes).astype(np.float64)
            w = torch.from_numpy(len(codes) / (n_classes * counts))
        elif isinstance(self.class_weight, dict):
            w = torch.tensor([float(self.class_weight.get(c, 1.0)) for c in self.classes_], dtype=torch.float64)
        else:
            w = None
        seed = 0 if self.random_state is None else int(self.random_state)
        gen_state = torch.random.get_rng_state()
        torch.manual_seed(seed)
        net = self._build(X.shape[1], n_classes)
        torch.random.set_rng_state(gen_state)
        opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=self.weight_decay)
        loss_fn = torch.nn.CrossEntropyLoss(weight=w)
        net.train()
        for _ in range(self.epochs):
            opt.zero_grad()
            loss = loss_fn(net(Xs), target)
            loss.backward()
            opt.step()
        self.loss_ = float(loss.detach())
        net.eval()
        self.net_ = net
        return self

    def predict_proba(self, X):
        import torch

        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        torch.set_num_threads(1)
        with torch.no_grad():
            logits = self.net_(torch.from_numpy((X - self.mean_) / self.scale_))
            return torch.softmax(logits, dim=1).numpy()

    def predict(self, X):
        check_is_fitted(self)
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def __getstate__(self):
        # the weights as plain float64 arrays (model files hold no torch pickle)
        state = self.__dict__.copy()
        if "net_" in state:
            state["net_"] = {name: t.detach().cpu().numpy().copy() for name, t in self.net_.state_dict().items()}
        return state

    def __setstate__(self, state):
        weights = state.get("net_")
        self.__dict__.update(state)
        if weights is None:
            return
        import torch

        if isinstance(weights, bytes):  # format-1 model files: torch.save bytes
            if not _LEGACY_WEIGHTS.get():
                raise ValueError("torch-pickled weights are read only from a trusted format-1 model file")
            weights = torch.load(io.BytesIO(weights), weights_only=True)
        elif isinstance(weights, dict) and all(isinstance(w, np.ndarray) for w in weights.values()):
            weights = {str(k): torch.from_numpy(np.ascontiguousarray(w, dtype=np.float64)) for k, w in weights.items()}
        else:
            raise ValueError("WideAndDeepClassifier weights must be a mapping of arrays")
        net = self._build(int(self.n_features_in_), int(self.classes_.size))
        net.load_state_dict(weights)  # refuses missing, extra or mis-shaped weights
        net.eval()
        self.net_ = net


_LEGACY_WEIGHTS = contextvars.ContextVar("dews_legacy_torch_weights", default=False)


@contextlib.contextmanager
def legacy_torch_weights():
    """Within: a :class:`WideAndDeepClassifier` may restore ``torch.save`` bytes (with
    ``torch.load(..., weights_only=True)``). Only the trusted format-1 reader enters it."""
    token = _LEGACY_WEIGHTS.set(True)
    try:
        yield
    finally:
        _LEGACY_WEIGHTS.reset(token)


# --------------------------------------------------------------------------- fast ensembles


class FastRandomForestClassifier(RandomForestClassifier):
    """``RandomForestClassifier`` whose ``predict_proba`` sums the trees' leaf values in one
    loop instead of one joblib task per tree: identical results, ~10x faster on a single row."""

    def predict_proba(self, X):
        return _forest_proba(self, X) if self.n_outputs_ == 1 else super().predict_proba(X)


class FastExtraTreesClassifier(ExtraTreesClassifier):
    """``ExtraTreesClassifier`` with the fast single-output ``predict_proba`` (identical results)."""

    def predict_proba(self, X):
        return _forest_proba(self, X) if self.n_outputs_ == 1 else super().predict_proba(X)


def _forest_proba(forest, X) -> np.ndarray:
    check_is_fitted(forest)
    X = forest._validate_X_predict(X)
    n = forest.n_classes_
    acc = np.zeros((X.shape[0], n), dtype=np.float64)
    for tree in forest.estimators_:  # same order and arithmetic as sklearn's accumulation
        acc += tree.tree_.predict(X)[:, :n]
    return acc / len(forest.estimators_)


class FastAdaBoostClassifier(AdaBoostClassifier):
    """``AdaBoostClassifier`` (SAMME) whose ``decision_function`` validates the input once and
    reads each tree directly: identical results, several times faster on a single row."""

    def decision_function(self, X):
        check_is_fitted(self)
        first = self.estimators_[0]
        if not isinstance(first, DecisionTreeClassifier) or self.n_classes_ < 2:
            return super().decision_function(X)
        X = self._check_X(X)
        X = first._validate_X_predict(X, True)
        n_classes = self.n_classes_
        classes = self.classes_[:, np.newaxis]
        pred = sum(
            np.where((est.classes_.take(np.argmax(est.tree_.predict(X), axis=1)) == classes).T,
                     w, -1 / (n_classes - 1) * w)
            for est, w in zip(self.estimators_, self.estimator_weights_)
        )
        pred /= self.estimator_weights_.sum()
        if n_classes == 2:
            pred[:, 0] *= -1
            return pred.sum(axis=1)
        return pred


# --------------------------------------------------------------------------- the suite

#: The 11 classifiers of section 2.4.3, in the dissertation's order.
MODEL_NAMES = (
    "logistic_regression",
    "knn",
    "svm",
    "decision_tree",
    "random_forest",
    "gradient_boosting",
    "naive_bayes",
    "adaboost",
    "extra_trees",
    "mlp",
    "wide_and_deep",
)

_SCALED = {"logistic_regression", "knn", "svm", "mlp", "naive_bayes"}


def _classifier(name: str, seed: int):
    if name == "logistic_regression":
        return LogisticRegression(C=1.0, class_weight="balanced", max_iter=2000)
    if name == "knn":
        return RebalancedClassifier(KNeighborsClassifier(n_neighbors=7), random_state=seed)
    if name == "svm":
        # Platt scaling on internal folds of the training rows (SVC(probability=True) is deprecated)
        return CalibratedClassifierCV(SVC(C=1.0, class_weight="balanced"), method="sigmoid", cv=3, ensemble=False)
    if name == "decision_tree":
        return DecisionTreeClassifier(max_depth=4, class_weight="balanced", random_state=seed)
    if name == "random_forest":
        return FastRandomForestClassifier(
            n_estimators=200, min_samples_leaf=2, class_weight="balanced_subsample", random_state=seed
        )
    if name == "gradient_boosting":
        return RebalancedClassifier(
            GradientBoostingClassifier(n_estimators=100, max_depth=2, random_state=seed), random_state=seed
        )
    if name == "naive_bayes":
        return RebalancedClassifier(GaussianNB(), random_state=seed)
    if name == "adaboost":
        return RebalancedClassifier(FastAdaBoostClassifier(n_estimators=100, random_state=seed), random_state=seed)
    if name == "extra_trees":
        return FastExtraTreesClassifier(
            n_estimators=200, min_samples_leaf=2, class_weight="balanced_subsample", random_state=seed
        )
    if name == "mlp":
        return RebalancedClassifier(
            MLPClassifier(
                hidden_layer_sizes=(32,), alpha=1.0, solver="lbfgs", max_iter=300, random_state=seed
            ),
            random_state=seed,
        )
    if name == "wide_and_deep":
        return WideAndDeepClassifier(random_state=seed)
    raise ValueError(f"unknown model {name!r}; choose from {', '.join(MODEL_NAMES)}")


def make_model(name: str, *, k: int = 20, random_state: int = CONFIG.seed) -> Pipeline:
    """One DEWS pipeline: drop constants, impute, correlation filter, top-k MI, [scale], model.

    >>> make_model("knn").steps[-1][0]
    'model'
    """
    steps: list[tuple[str, Any]] = [
        ("constant", ConstantColumnRemover()),  # first: also drops all-missing columns
        ("impute", SimpleImputer(strategy="median", add_indicator=True)),
        ("correlation", CorrelationFilter(CONFIG.corr_threshold)),
        ("mutual_info", MutualInfoSelector(k=k, random_state=random_state)),
    ]
    if name in _SCALED:
        steps.append(("scale", StandardScaler()))
    steps.append(("model", _classifier(name, random_state)))
    return Pipeline(steps)


#: Default top-k per model: distinct subsets make the suite diverse (section 2.4.3).
DEFAULT_K = {
    "logistic_regression": 15,
    "knn": 10,
    "svm": 15,
    "decision_tree": 20,
    "random_forest": 30,
    "gradient_boosting": 20,
    "naive_bayes": 10,
    "adaboost": 20,
    "extra_trees": 30,
    "mlp": 15,
    "wide_and_deep": 20,
}


def make_suite(
    names: tuple[str, ...] | list[str] = MODEL_NAMES, *, random_state: int = CONFIG.seed
) -> list[tuple[str, Pipeline]]:
    """The named pipelines of the suite, each with its default top-k."""
    return [(n, make_model(n, k=DEFAULT_K.get(n, 20), random_state=random_state)) for n in names]


def param_grid(name: str) -> dict[str, list]:
    """Small hyper-parameter grid of each model, searched on training folds only."""
    k = [10, 20, 40]
    model_grid: dict[str, list] = {
        "logistic_regression": {"model__C": [0.1, 1.0]},
        "knn": {"model__estimator__n_neighbors": [5, 11]},
        "svm": {"model__estimator__C": [0.3, 3.0]},
        "decision_tree": {"model__max_depth": [3, 6]},
        "random_forest": {"model__min_samples_leaf": [1, 3]},
        "gradient_boosting": {"model__estimator__learning_rate": [0.05, 0.2]},
        "naive_bayes": {},
        "adaboost": {"model__estimator__learning_rate": [0.5, 1.0]},
        "extra_trees": {"model__min_samples_leaf": [1, 3]},
        "mlp": {"model__estimator__alpha": [0.1, 3.0]},
        "wide_and_deep": {"model__weight_decay": [1e-3, 1e-1]},
    }[name]
    return {"mutual_info__k": k, **model_grid}


def selected_features(pipeline: Pipeline, columns: list[str]) -> list[str]:
    """Names of the input columns a fitted pipeline feeds to its classifier.

    Missing-value indicators are reported as ``missingindicator_<column>``.
    """
    names = np.asarray(columns, dtype=object)
    for _, step in pipeline.steps[:-1]:
        names = step.get_feature_names_out(names)
    return [str(n) for n in names]
