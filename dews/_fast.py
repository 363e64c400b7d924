"""Exact fast prediction for fitted DEWS pipelines (the single-row path of the fusion).

A scikit-learn ``Pipeline.predict_proba`` on one row spends most of its time in per-step input
validation (``check_array``, feature-name and fitted-state checks, tags), not in arithmetic.
:func:`compile_pipeline` turns a fitted pipeline into

* a *column program*: the composition of the fitted selectors (constant removal, correlation
  filter, mutual information), the median imputation with its missing indicators and the
  standardisation, i.e. for each classifier input one source column of the raw row, whether
  it is the value or its missing indicator, the imputation fill value and the affine scaling;
* a *kernel* for the fitted classifier, in numpy: the trees of the forests, AdaBoost and
  gradient boosting flattened into arrays and walked for all trees at once; k nearest
  neighbours by brute force (rows whose k-th neighbour ties with the next one go through
  scikit-learn); the Platt-scaled SVM with libsvm's RBF decision function; Gaussian naive
  Bayes; the MLP's and the binary logistic regression's forward pass; the torch
  :class:`~dews.models.WideAndDeepClassifier` from its weights copied into float64 arrays;
  :class:`~dews.models.RebalancedClassifier` unwrapped (prediction never resamples). Any other
  classifier, or one of these configured otherwise (another metric, weighting, kernel or
  layer structure), runs its own ``predict_proba`` under
  ``sklearn.config_context(assume_finite=True, skip_parameter_validation=True)``.

Every step reproduces scikit-learn's arithmetic in the same order (the trees compare the row
cast to float32 against the float64 thresholds, ensemble sums and distances are sequential
as scikit-learn's and libsvm's loops are), so the probabilities equal the plain pipeline's,
bit for bit where numpy and the compiled libraries round alike and within an ulp or two
otherwise (libsvm's fused multiply-adds, torch's matrix products); ``tests/dews/test_fast.py``
checks them on real and perturbed rows to 1e-12. Anything the compiler does not know returns
``None`` (the caller uses the plain pipeline), and rows for which a kernel's preconditions
fail (a NaN reaching a classifier, a value whose square would overflow) go through the
plain pipeline too, so errors and warnings stay scikit-learn's.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.special import expit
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
from sklearn.linear_model import LogisticRegression
from sklearn.naive_bayes import GaussianNB
from sklearn.neighbors import KNeighborsClassifier
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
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
        miss = np.isnan(Z)
        if not miss.any():  # the common row: indicators 0, nothing to impute
            if self._ind_cols.size:
                Z[:, self._ind_cols] = 0.0
        else:
            if self._ind_cols.size:
                Z[:, self._ind_cols] = miss[:, self._ind_cols]
            if self._value_cols.size:
                sub, m = Z[:, self._value_cols], miss[:, self._value_cols]
                sub[m] = np.broadcast_to(self._fill, sub.shape)[m]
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

    The nodes are renumbered, internal nodes first and sorted by feature (``order`` maps new
    to old numbers; the per-node arrays of the kernels are permuted by it), so that one row
    tests every internal node in a few vectorised operations (its values repeated per
    feature, compared with the thresholds) and then takes one gather per level: for a single
    row that is several times faster than the per-level walk, whose numpy calls each touch
    only one node per tree.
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
        left, right = np.concatenate(lefts), np.concatenate(rights)
        internal = left != np.arange(offset)
        feature = np.concatenate(feats)
        inner = np.flatnonzero(internal)
        self.order = np.r_[inner[np.argsort(feature[inner], kind="stable")], np.flatnonzero(~internal)]
        renumber = np.empty(offset, np.intp)
        renumber[self.order] = np.arange(offset)
        self.left, self.right = renumber[left[self.order]], renumber[right[self.order]]
        self.feature = feature[self.order]
        self.threshold = np.concatenate(thrs)[self.order]
        self.roots = renumber[np.asarray(roots, np.intp)]
        n_int = int(internal.sum())
        self._per_feature = np.bincount(self.feature[:n_int])  # internal nodes testing each feature
        self._tests = (self.threshold[:n_int], self.left[:n_int], self.right[:n_int])
        self._leaf_loop = np.arange(n_int, offset)

    def leaves(self, X: np.ndarray) -> np.ndarray:
        """Leaf node (global index) of every row in every tree, shape (n_rows, n_trees)."""
        X = np.asarray(X, dtype=np.float32).astype(np.float64)
        if X.shape[0] == 1:
            return self._row_leaves(X[0])[None, :]
        nodes = np.broadcast_to(self.roots, (X.shape[0], self.roots.size))
        rows = np.arange(X.shape[0])[:, None]
        for _ in range(self.depth):
            go_left = X[rows, self.feature[nodes]] <= self.threshold[nodes]
            nodes = np.where(go_left, self.left[nodes], self.right[nodes])
        return nodes

    def _row_leaves(self, x: np.ndarray) -> np.ndarray:
        threshold, left, right = self._tests
        values = np.repeat(x[:self._per_feature.size], self._per_feature)  # = x[feature]
        step = np.concatenate([np.where(values <= threshold, left, right), self._leaf_loop])
        nodes = self.roots
        for _ in range(self.depth):
            nodes = step[nodes]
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
    values = _stack_values(trees, n)[walk.order]

    def kernel(Z):  # acc = 0; acc += tree.predict(X)[:, :n] per tree; acc / n_trees
        return _sequential_sum(values[walk.leaves(Z)]) / len(trees)

    return kernel


def _tree_kernel(tree: DecisionTreeClassifier) -> Kernel | None:
    if tree.n_outputs_ != 1:
        return None
    walk = _Trees([tree.tree_])
    values = _stack_values([tree.tree_], tree.n_classes_)[walk.order]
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
    votes = np.concatenate(parts)[walk.order]
    total = ada.estimator_weights_.sum()

    def kernel(Z):
        pred = _sequential_sum(votes[walk.leaves(Z)])
        pred /= total
        if n_classes == 2:  # decision_function, then _compute_proba_from_decision
            pred[:, 0] *= -1
            pred = pred.sum(axis=1)
            return _softmax_rows(np.vstack([-pred, pred]).T / 2)
        return _softmax_rows(pred / (n_classes - 1))

    return kernel


def _softmax_rows(X: np.ndarray) -> np.ndarray:
    """``sklearn.utils.extmath.softmax(X, copy=False)`` for numpy, in place."""
    X -= X.max(axis=1).reshape(-1, 1)
    np.exp(X, out=X)
    X /= X.sum(axis=1).reshape(-1, 1)
    return X


def _gradient_boosting_kernel(gb) -> Kernel | None:
    init = gb.init_
    if not (init == "zero" or (isinstance(init, DummyClassifier) and init.strategy == "prior")):
        return None  # a prior is the same for every row; another init estimator is not
    if gb.estimators_.shape[1] != 1:
        return None  # binary only (one tree per stage)
    trees = [e.tree_ for e in gb.estimators_[:, 0]]
    walk = _Trees(trees)
    # predict_stages: raw += learning_rate * value, stage after stage
    scaled = np.concatenate([gb.learning_rate * t.value[:, 0, 0] for t in trees])[walk.order]
    with fast_context():
        init_raw = gb._raw_predict_init(np.zeros((1, gb.n_features_in_), np.float32))[0, 0]

    def kernel(Z):
        leaves = walk.leaves(Z)
        parts = np.concatenate([np.full((leaves.shape[0], 1), init_raw), scaled[leaves]], axis=1)
        return gb._loss.predict_proba(_sequential_sum(parts))

    return kernel


# --------------------------------------------------------------------------- other kernels

# Rows with a larger value go through scikit-learn: the numpy kernels square and multiply
# their inputs, and ``4e300`` times a few thousand features still does not overflow.
_HUGE = 1e150
# The trees compare float32 values; beyond this a value is infinite in float32 and
# scikit-learn's validation (not a kernel) decides what happens.
_F32_MAX = float(np.finfo(np.float32).max)
_CHUNK = 1 << 20  # elements of the (rows, features, points) temporaries per step


def _squared_distances(Z: np.ndarray, PT: np.ndarray) -> np.ndarray:
    """``(rows, points)`` squared euclidean distances to the points, given transposed
    (``PT``: features x points), summed feature by feature from the left as the C loops of
    scikit-learn's neighbour trees and of libsvm do (``d += t * t``; a compiler may fuse that
    multiply-add, a difference of an ulp). numpy reduces the middle axis of the
    ``(rows, features, points)`` squares in that order, all points at once (for a single
    point it may pair the terms instead: again an ulp)."""
    out = np.empty((Z.shape[0], PT.shape[1]))
    step = max(1, _CHUNK // max(PT.size, 1))
    for s in range(0, Z.shape[0], step):
        t = Z[s:s + step, :, None] - PT
        t *= t
        np.add.reduce(t, axis=1, out=out[s:s + step])
    return out


def _knn_kernel(knn: KNeighborsClassifier) -> Kernel | None:
    """Brute-force k nearest neighbours with uniform votes, as ``predict_proba``.

    The votes depend on *which* k points are nearest only where the k-th and (k+1)-th
    distances (nearly) tie: the over-sampling duplicates rows, which is harmless as copies
    share their label, but distinct points of different labels at the boundary are picked by
    scikit-learn's traversal order, so such rows go through scikit-learn.
    """
    P, codes, k = knn._fit_X, np.asarray(knn._y), int(knn.n_neighbors)
    if (knn.weights != "uniform" or knn.effective_metric_ != "euclidean" or knn.effective_metric_params_
            or knn.outputs_2d_ or type(P) is not np.ndarray or P.dtype != np.float64 or not k < len(P)):
        return None
    labels, PT = np.arange(len(knn.classes_)), np.ascontiguousarray(P.T)
    reach = float((P * P).sum(axis=1).max())

    def kernel(Z):
        D = _squared_distances(Z, PT)
        part = np.argpartition(D, k, axis=1)[:, :k + 1]
        near, first = part[:, :k], np.take_along_axis(D, part, 1)
        kth, after = first[:, :k].max(axis=1), first[:, k]
        proba = (codes[near][:, :, None] == labels).sum(axis=1) / k  # votes / sum of votes
        # An ample bound on the rounding of squared distances, also of scikit-learn's brute
        # path (|x|^2 - 2 x.y + |y|^2): 1e-9 (kth + |x|^2 + max |y|^2), as |x|^2 <= 2 kth + 2 reach.
        tol = 3e-9 * (kth + reach)
        for r in np.flatnonzero(~(after - kth > tol)):
            band = ~(np.abs(D[r] - kth[r]) > tol[r])  # the points that could be the k-th
            if np.unique(codes[band]).size > 1:
                with fast_context():
                    proba[r] = knn.predict_proba(Z[r:r + 1])[0]
        return proba

    return kernel


def _svc_decision(svc) -> Kernel | None:
    """``SVC.decision_function`` (binary, RBF) as libsvm computes it: the kernel values
    ``exp(-gamma * |x - sv|^2)``, their sum weighted by libsvm's ``_dual_coef_`` in support
    vector order minus ``rho = -_intercept_``, and scikit-learn's binary sign flip."""
    if (type(svc) is not SVC or svc.kernel != "rbf" or svc._sparse or svc._impl != "c_svc"
            or len(svc.classes_) != 2):
        return None
    sv_t = np.ascontiguousarray(np.asarray(svc.support_vectors_, np.float64).T)
    coef = np.asarray(svc._dual_coef_, np.float64)[0]
    intercept, gamma = float(svc._intercept_[0]), float(svc._gamma)

    def decision(Z):
        K = np.exp(-gamma * _squared_distances(Z, sv_t))
        return -(_sequential_sum(K * coef) + intercept)

    return decision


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
    decision = _svc_decision(est) or _sklearn_decision(est)

    def kernel(Z):
        proba = np.zeros((Z.shape[0], 2))
        proba[:, 1] = expit(-(a * decision(Z) + b))
        proba[:, 0] = 1.0 - proba[:, 1]
        proba[(1.0 < proba) & (proba <= 1.0 + 1e-5)] = 1.0
        return proba  # CalibratedClassifierCV's mean over its one calibrated classifier: itself

    return kernel


def _sklearn_decision(est) -> Kernel:
    def decision(Z):
        with fast_context():
            return est.decision_function(Z)

    return decision


def _gaussian_nb_kernel(nb: GaussianNB) -> Kernel:
    """``GaussianNB.predict_proba``: the joint log likelihood term by term as
    ``_joint_log_likelihood`` builds it, then scikit-learn's ``_logsumexp`` and ``exp``."""
    theta, var = np.asarray(nb.theta_), np.asarray(nb.var_)
    log_prior = np.log(nb.class_prior_)
    norm = np.array([-0.5 * np.sum(np.log(2.0 * np.pi * v)) for v in var])

    def kernel(Z):
        # ((X - theta_i) ** 2 / var_i).sum(axis=1) for every class at once: same sums per row
        spread = np.sum(((Z[:, None, :] - theta) ** 2) / var, axis=2)
        jll = log_prior + (norm - 0.5 * spread)
        return np.exp(jll - _logsumexp_rows(jll)[:, None])

    return kernel


def _logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """``sklearn.utils._array_api._logsumexp(a, axis=1)`` for numpy, step by step."""
    top = a.max(axis=1, keepdims=True)
    at_top = a == top
    rest = a.copy()
    rest[at_top] = -np.inf
    m = at_top.sum(axis=1, keepdims=True, dtype=a.dtype)
    s = np.exp(rest - np.where(np.isfinite(top), top, 0)).sum(axis=1, keepdims=True)
    s = np.where(s == 0, s, s / m)
    return (np.log1p(s) + np.log(m) + top)[:, 0]


def _mlp_kernel(mlp: MLPClassifier) -> Kernel | None:
    """``MLPClassifier._forward_pass_fast`` (matrix product, bias, in-place activation) and
    ``predict_proba``'s ``[1 - p, p]`` for one logistic output."""
    from sklearn.neural_network._base import ACTIVATIONS

    if mlp.activation not in ACTIVATIONS or mlp.out_activation_ not in ACTIVATIONS:
        return None
    hidden, output = ACTIVATIONS[mlp.activation], ACTIVATIONS[mlp.out_activation_]
    layers = list(zip(mlp.coefs_, mlp.intercepts_))
    single = mlp.n_outputs_ == 1

    def kernel(Z):
        a = Z
        for i, (W, b) in enumerate(layers):
            a = a @ W
            a += b
            if i < len(layers) - 1:
                hidden(a)
        output(a)
        if single:
            a = a.ravel()
            return np.vstack([1 - a, a]).T
        return a

    return kernel


def _logistic_kernel(lr: LogisticRegression) -> Kernel | None:
    """Binary ``LogisticRegression.predict_proba``: ``expit(X @ coef_.T + intercept_)`` and
    ``[1 - p, p]`` (multinomial models keep scikit-learn's softmax path)."""
    if len(lr.classes_) != 2 or lr.coef_.shape[0] != 1:
        return None
    coef_t, intercept = lr.coef_.T, lr.intercept_

    def kernel(Z):
        p = (Z @ coef_t + intercept).reshape(-1)
        expit(p, out=p)
        return np.stack([1 - p, p], axis=1)

    return kernel


def _wide_and_deep_kernel(wd) -> Kernel | None:
    """The torch forward pass of :class:`~dews.models.WideAndDeepClassifier` in float64 numpy:
    standardise, ``wide(x) + deep(x)`` (linear layers ``x @ W.T + b``, ReLU), softmax.

    The weights are copied once. ``forward`` is code, not data, so the kernel is also checked
    against ``predict_proba`` on probe rows and not used if the two disagree.
    """
    import torch
    from torch import nn

    net = wd.net_
    if sorted(n for n, _ in net.named_children()) != ["deep", "wide"] or type(net.wide) is not nn.Linear:
        return None
    deep = list(net.deep)
    kinds = [type(m) for m in deep]
    if not deep or kinds != [nn.Linear, nn.ReLU] * (len(deep) // 2) + [nn.Linear]:
        return None
    if any(p.dtype != torch.float64 for p in net.parameters()):
        return None

    def weights(m):
        return m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()

    wide, layers = weights(net.wide), [weights(m) for m in deep[::2]]
    mean, scale = np.asarray(wd.mean_, np.float64), np.asarray(wd.scale_, np.float64)

    def kernel(Z):
        x = (Z - mean) / scale
        h = x
        for i, (W, b) in enumerate(layers):
            h = h @ W + b
            if i < len(layers) - 1:
                np.maximum(h, 0, out=h)
        logits = x @ wide[0] + wide[1] + h
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    probe = mean + scale * np.array([[0.0], [1.0], [-3.0]])
    if not np.allclose(kernel(probe), wd.predict_proba(probe), rtol=0, atol=1e-13):
        return None
    return kernel


def _generic_kernel(est) -> Kernel:
    def kernel(Z):
        with fast_context():
            return est.predict_proba(Z)

    return kernel


def _limit(est) -> float | None:
    """No limit (NaN is fine, only infinity goes through scikit-learn) for a NaN-capable
    classifier, else ``_HUGE``: see :meth:`FastPipeline.predict_proba`."""
    return None if _allows_nan(est) else _HUGE


def _kernel(est) -> tuple[Kernel | None, float | None]:
    """The classifier's kernel and the largest absolute input value it takes (see _limit)."""
    from .models import RebalancedClassifier, WideAndDeepClassifier

    if isinstance(est, RebalancedClassifier):  # prediction never resamples
        inner = est.estimator_
        if not np.array_equal(getattr(inner, "classes_", None), est.classes_):
            return None, _HUGE
        return _kernel(inner)
    kind = type(est)
    if issubclass(kind, (RandomForestClassifier, ExtraTreesClassifier)):
        return _forest_kernel(est), _F32_MAX
    if kind is DecisionTreeClassifier:
        return _tree_kernel(est), _F32_MAX
    if issubclass(kind, AdaBoostClassifier):
        return _adaboost_kernel(est), _F32_MAX
    if issubclass(kind, GradientBoostingClassifier):
        return _gradient_boosting_kernel(est), _F32_MAX
    numpy_kernels = {KNeighborsClassifier: _knn_kernel, GaussianNB: _gaussian_nb_kernel, MLPClassifier: _mlp_kernel,
                     LogisticRegression: _logistic_kernel, WideAndDeepClassifier: _wide_and_deep_kernel,
                     CalibratedClassifierCV: _sigmoid_calibrated_kernel}
    if kind in numpy_kernels:  # exact types: a subclass may predict differently
        return numpy_kernels[kind](est) or _generic_kernel(est), _limit(est)
    if is_classifier(est) and hasattr(est, "predict_proba"):
        return _generic_kernel(est), _limit(est)
    return None, _HUGE


# --------------------------------------------------------------------------- pipelines


class FastPipeline:
    """A compiled fitted pipeline: ``predict_proba(X)`` for a validated float64 array.

    ``X`` must already have the pipeline's width and no infinities (the fusion checks that
    once per call); NaN is handled as the pipeline handles it.
    """

    def __init__(self, pipeline: Pipeline, program: _Program, kernel: Kernel, limit: float | None):
        self.pipeline = pipeline
        self.classes_ = pipeline.classes_
        self._program, self._kernel, self._limit = program, kernel, limit

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        if not self._program.nan_ok and np.isnan(X).any():
            return self._slow(X)
        Z = self._program(X)
        # the kernel's preconditions: no NaN (it fails the comparison) and no value beyond the
        # kernel's limit; a NaN-capable classifier (limit None) only refuses infinity
        if self._limit is None:
            usable = not np.isinf(Z).any()
        else:
            usable = bool((np.abs(Z) <= self._limit).all())
        if not usable:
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
        kernel, limit = _kernel(pipeline.steps[-1][1])
    except (AttributeError, TypeError, ValueError, IndexError):
        return None  # a step whose fitted state is not what this compiler knows
    if kernel is None:
        return None
    return FastPipeline(pipeline, program, kernel, limit)
