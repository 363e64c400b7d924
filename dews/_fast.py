"""Exact fast prediction for fitted DEWS pipelines (the single-row path of the fusion).

A scikit-learn ``Pipeline.predict_proba`` on one row spends most of its time in per-step input
validation (``check_array``, feature-name and fitted-state checks, tags), not in arithmetic.
:func:`compile_pipeline` turns a fitted pipeline into

* a *column program*: the composition of the fitted selectors (constant removal, correlation
  filter, mutual information), the median imputation with its missing indicators and the
  standardisation, i.e. for each classifier input one source column of the raw row, whether
  it is the value or its missing indicator, the imputation fill value and the affine scaling;
* a *kernel* for the fitted classifier: the trees of the forests, AdaBoost and gradient
  boosting flattened into arrays and walked for all trees at once; the Platt-scaled SVM;
  :class:`~dews.models.RebalancedClassifier` unwrapped (prediction never resamples); every
  other classifier through its own ``predict_proba`` under
  ``sklearn.config_context(assume_finite=True, skip_parameter_validation=True)``.

Every step reproduces scikit-learn's arithmetic in the same order (the trees compare the row
cast to float32 against the float64 thresholds, ensemble sums are sequential as scikit-learn's
accumulation is), so the probabilities equal the plain pipeline's; ``tests/dews/test_fast.py``
checks them on real rows. Anything the compiler does not know returns ``None`` (the caller
uses the plain pipeline), and rows for which a kernel's preconditions fail (a NaN reaching a
classifier) go through the plain pipeline too, so errors and warnings stay scikit-learn's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from sklearn import config_context
from sklearn.base import is_classifier
from sklearn.calibration import CalibratedClassifierCV
from sklearn.dummy import DummyClassifier
from sklearn.ensemble import (
    AdaBoostClassifier,
    ExtraTreesClassifier,
    GradientBoostingClassifier,
    RandomForestClassifier,
)
from sklearn.feature_selection import SelectorMixin
from sklearn.impute import SimpleImputer
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.tree import DecisionTreeClassifier
from sklearn.utils import get_tags
from sklearn.utils._tags import Tags

__all__ = ["FastPipeline", "compile_pipeline", "fast_context"]

Kernel = Callable[[np.ndarray], np.ndarray]


def fast_context():
    """The configuration under which the compiled paths call scikit-learn: inputs were
    validated once at the fusion level, so finiteness and parameter checks are skipped."""
    return config_context(assume_finite=True, skip_parameter_validation=True)


# --------------------------------------------------------------------------- column program


class _Program:
    """Raw row -> classifier input: gather, missing indicators, imputation, scaling."""

    def __init__(self, n_in: int):
        self.n_in = n_in
        self.src = np.arange(n_in)           # raw column of each output column
        self.indicator = np.zeros(n_in, bool)  # output is isnan(raw[src]) instead of the value
        self.fill = np.full(n_in, np.nan)    # imputation value (NaN: not imputed)
        self.imputed = False                 # an imputer has run (values below are raw)
        self.scaled = False
        self.mean: np.ndarray | None = None
        self.scale: np.ndarray | None = None
        self.nan_ok = True                   # NaN in the raw row is fine before the imputer

    def select(self, mask: np.ndarray) -> bool:
        if self.scaled:  # a selector after scaling: keep it simple, not compiled
            return False
        idx = np.flatnonzero(mask)
        self.src, self.indicator, self.fill = self.src[idx], self.indicator[idx], self.fill[idx]
        return idx.size > 0

    def impute(self, imp: SimpleImputer) -> bool:
        if (self.imputed or self.scaled or self.indicator.any() or imp.keep_empty_features
                or not (isinstance(imp.missing_values, float) and np.isnan(imp.missing_values))):
            return False
        stats = np.asarray(imp.statistics_)
        if stats.dtype.kind != "f" or stats.shape != self.src.shape:
            return False
        valid = ~np.isnan(stats)  # scikit-learn drops columns without observed values
        src = self.src[valid]
        fill = stats[valid].astype(np.float64)
        ind = np.zeros(src.size, bool)
        if imp.add_indicator:
            feats = np.asarray(imp.indicator_.features_)
            src = np.r_[src, self.src[feats]]
            fill = np.r_[fill, np.full(feats.size, np.nan)]
            ind = np.r_[ind, np.ones(feats.size, bool)]
        self.src, self.fill, self.indicator = src, fill, ind
        self.imputed = True
        return src.size > 0

    def standardise(self, sc: StandardScaler) -> bool:
        if self.scaled:
            return False
        self.scaled = True
        self.mean = np.asarray(sc.mean_, np.float64) if sc.with_mean else None
        self.scale = np.asarray(sc.scale_, np.float64) if sc.with_std else None
        return True

    def finish(self) -> None:
        self._value_cols = np.flatnonzero(~self.indicator & ~np.isnan(self.fill))
        self._ind_cols = np.flatnonzero(self.indicator)
        self._fill = self.fill[self._value_cols]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        Z = X[:, self.src]  # a copy (fancy indexing)
        if self._ind_cols.size:
            Z[:, self._ind_cols] = np.isnan(Z[:, self._ind_cols])
        if self._value_cols.size:
            sub = Z[:, self._value_cols]
            miss = np.isnan(sub)
            if miss.any():
                sub[miss] = np.broadcast_to(self._fill, sub.shape)[miss]
                Z[:, self._value_cols] = sub
        if self.mean is not None:  # StandardScaler: X -= mean_; X /= scale_
            Z -= self.mean
        if self.scale is not None:
            Z /= self.scale
        return Z


# --------------------------------------------------------------------------- tree kernels


class _Trees:
    """Trees flattened into one node array each, walked for all trees (and rows) at once.

    Leaves loop to themselves (threshold +inf, both children the leaf), so after ``depth``
    steps every walk stands on its leaf. A row goes left when its float32 value is
    ``<= threshold``, exactly as scikit-learn's ``Tree.apply`` on float32 input.
    """

    def __init__(self, trees: list):
        lefts, rights, feats, thrs, roots = [], [], [], [], []
        offset = 0
        self.depth = 0
        for t in trees:
            n = t.node_count
            left = t.children_left.astype(np.intp)
            right = t.children_right.astype(np.intp)
            leaf = left == -1
            own = np.arange(n)
            lefts.append(np.where(leaf, own, left) + offset)
            rights.append(np.where(leaf, own, right) + offset)
            feats.append(np.where(leaf, 0, t.feature).astype(np.intp))
            thrs.append(np.where(leaf, np.inf, t.threshold))
            roots.append(offset)
            offset += n
            self.depth = max(self.depth, int(t.max_depth))
        self.left, self.right = np.concatenate(lefts), np.concatenate(rights)
        self.feature, self.threshold = np.concatenate(feats), np.concatenate(thrs)
        self.roots = np.asarray(roots, np.intp)

    def leaves(self, X: np.ndarray) -> np.ndarray:
        """Leaf node (global index) of every row in every tree, shape (n_rows, n_trees)."""
        X = np.asarray(X, dtype=np.float32).astype(np.float64)
        nodes = np.broadcast_to(self.roots, (X.shape[0], self.roots.size))
        rows = np.arange(X.shape[0])[:, None]
        for _ in range(self.depth):
            go_left = X[rows, self.feature[nodes]] <= self.threshold[nodes]
            nodes = np.where(go_left, self.left[nodes], self.right[nodes])
        return nodes


def _stack_values(trees: list, n_classes: int) -> np.ndarray:
    return np.concatenate([t.value[:, 0, :n_classes] for t in trees]).astype(np.float64)


def _sequential_sum(parts: np.ndarray) -> np.ndarray:
    """Sum over axis 1 left to right (``np.cumsum`` is sequential; ``sum`` would be pairwise)."""
    return np.cumsum(parts, axis=1)[:, -1]


def _forest_kernel(forest) -> Kernel | None:
    if forest.n_outputs_ != 1:
        return None
    trees = [e.tree_ for e in forest.estimators_]
    walk, n = _Trees(trees), forest.n_classes_
    values = _stack_values(trees, n)

    def kernel(Z):  # acc = 0; acc += tree.predict(X)[:, :n] per tree; acc / n_trees
        return _sequential_sum(values[walk.leaves(Z)]) / len(trees)

    return kernel


def _tree_kernel(tree: DecisionTreeClassifier) -> Kernel | None:
    if tree.n_outputs_ != 1:
        return None
    walk, values = _Trees([tree.tree_]), _stack_values([tree.tree_], tree.n_classes_)
    return lambda Z: values[walk.leaves(Z)[:, 0]]


def _adaboost_kernel(ada) -> Kernel | None:
    n_classes = ada.n_classes_
    if n_classes < 2 or not all(isinstance(e, DecisionTreeClassifier) for e in ada.estimators_):
        return None
    trees = [e.tree_ for e in ada.estimators_]
    walk = _Trees(trees)
    parts = []  # per node: SAMME vote of the tree when the row ends in this node
    for est, t, w in zip(ada.estimators_, trees, ada.estimator_weights_):
        if t.n_outputs != 1:
            return None
        label = est.classes_.take(np.argmax(t.value[:, 0, :], axis=1))
        match = label[:, None] == ada.classes_[None, :]
        parts.append(np.where(match, w, -1 / (n_classes - 1) * w))
    votes = np.concatenate(parts)
    total = ada.estimator_weights_.sum()

    def kernel(Z):
        pred = _sequential_sum(votes[walk.leaves(Z)])
        pred /= total
        if n_classes == 2:
            pred[:, 0] *= -1
            pred = pred.sum(axis=1)
        return ada._compute_proba_from_decision(pred, n_classes)

    return kernel


def _gradient_boosting_kernel(gb) -> Kernel | None:
    init = gb.init_
    if not (init == "zero" or (isinstance(init, DummyClassifier) and init.strategy == "prior")):
        return None  # a prior is the same for every row; another init estimator is not
    if gb.estimators_.shape[1] != 1:
        return None  # binary only (one tree per stage)
    trees = [e.tree_ for e in gb.estimators_[:, 0]]
    walk = _Trees(trees)
    # predict_stages: raw += learning_rate * value, stage after stage
    scaled = np.concatenate([gb.learning_rate * t.value[:, 0, 0] for t in trees])
    with fast_context():
        init_raw = gb._raw_predict_init(np.zeros((1, gb.n_features_in_), np.float32))[0, 0]

    def kernel(Z):
        leaves = walk.leaves(Z)
        parts = np.concatenate([np.full((leaves.shape[0], 1), init_raw), scaled[leaves]], axis=1)
        return gb._loss.predict_proba(_sequential_sum(parts))

    return kernel


# --------------------------------------------------------------------------- other kernels


def _sigmoid_calibrated_kernel(cal: CalibratedClassifierCV) -> Kernel | None:
    from sklearn.calibration import _SigmoidCalibration

    if len(cal.calibrated_classifiers_) != 1 or len(cal.classes_) != 2:
        return None
    cc = cal.calibrated_classifiers_[0]
    if cc.method != "sigmoid" or len(cc.calibrators) != 1 or not isinstance(cc.calibrators[0], _SigmoidCalibration):
        return None
    est = cc.estimator
    if not hasattr(est, "decision_function") or len(est.classes_) != 2:
        return None
    a, b = cc.calibrators[0].a_, cc.calibrators[0].b_
    from scipy.special import expit

    def kernel(Z):
        with fast_context():
            dec = est.decision_function(Z)
        proba = np.zeros((Z.shape[0], 2))
        proba[:, 1] = expit(-(a * dec + b))
        proba[:, 0] = 1.0 - proba[:, 1]
        proba[(1.0 < proba) & (proba <= 1.0 + 1e-5)] = 1.0
        return proba  # CalibratedClassifierCV's mean over its one calibrated classifier: itself

    return kernel


def _generic_kernel(est) -> Kernel:
    def kernel(Z):
        with fast_context():
            return est.predict_proba(Z)

    return kernel


def _kernel(est) -> tuple[Kernel | None, bool]:
    """The classifier's kernel and whether it needs finite input (the tree walks do)."""
    from .models import RebalancedClassifier

    if isinstance(est, RebalancedClassifier):  # prediction never resamples
        inner = est.estimator_
        if not np.array_equal(getattr(inner, "classes_", None), est.classes_):
            return None, True
        return _kernel(inner)
    kind = type(est)
    if issubclass(kind, (RandomForestClassifier, ExtraTreesClassifier)):
        return _forest_kernel(est), True
    if kind is DecisionTreeClassifier:
        return _tree_kernel(est), True
    if issubclass(kind, AdaBoostClassifier):
        return _adaboost_kernel(est), True
    if issubclass(kind, GradientBoostingClassifier):
        return _gradient_boosting_kernel(est), True
    if isinstance(est, CalibratedClassifierCV):
        return _sigmoid_calibrated_kernel(est) or _generic_kernel(est), not _allows_nan(est)
    if is_classifier(est) and hasattr(est, "predict_proba"):
        return _generic_kernel(est), not _allows_nan(est)
    return None, True


# --------------------------------------------------------------------------- pipelines


class FastPipeline:
    """A compiled fitted pipeline: ``predict_proba(X)`` for a validated float64 array.

    ``X`` must already have the pipeline's width and no infinities (the fusion checks that
    once per call); NaN is handled as the pipeline handles it.
    """

    def __init__(self, pipeline: Pipeline, program: _Program, kernel: Kernel, finite_only: bool):
        self.pipeline = pipeline
        self.classes_ = pipeline.classes_
        self._program, self._kernel, self._finite_only = program, kernel, finite_only

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        if not self._program.nan_ok and np.isnan(X).any():
            return self._slow(X)
        Z = self._program(X)
        finite = np.isfinite(Z)
        if not finite.all() and (self._finite_only or np.isinf(Z).any()):
            return self._slow(X)  # scikit-learn raises (or handles it) as it does
        return self._kernel(Z)

    def _slow(self, X):
        return self.pipeline.predict_proba(X)


def _allows_nan(est) -> bool:
    tags = get_tags(est)
    return isinstance(tags, Tags) and bool(tags.input_tags.allow_nan)


def compile_pipeline(pipeline: Any) -> FastPipeline | None:
    """Compile a fitted pipeline of DEWS's step types; ``None`` when it cannot be compiled."""
    if not isinstance(pipeline, Pipeline) or not hasattr(pipeline, "n_features_in_"):
        return None
    try:
        program = _Program(int(pipeline.n_features_in_))
        for _, step in pipeline.steps[:-1]:
            if step is None or step == "passthrough":
                continue
            if isinstance(step, SelectorMixin) and type(step).transform is SelectorMixin.transform:
                ok = program.select(np.asarray(step.get_support(), bool))
            elif type(step) is SimpleImputer:
                ok = program.impute(step)
            elif type(step) is StandardScaler:
                ok = program.standardise(step)
            else:
                ok = False
            if not ok:
                return None
            if not program.imputed and not _allows_nan(step):
                program.nan_ok = False
        program.finish()
        kernel, finite_only = _kernel(pipeline.steps[-1][1])
    except (AttributeError, TypeError, ValueError, IndexError):
        return None  # a step whose fitted state is not what this compiler knows
    if kernel is None:
        return None
    return FastPipeline(pipeline, program, kernel, finite_only)
