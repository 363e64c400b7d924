"""Section 2.5's protocols on a feature table: chronological hold-out, pooled out-of-fold
PR-AUC, ablation by feature category, feature relevance ``f_i^(w)``, runtime; reports as
markdown, CSV and PNG.

All rows are in time order. The hold-out trains on the earliest ``CONFIG.train_fraction`` of
flights and tests on the rest; the pooled scores concatenate the test folds of an outer
``TimeSeriesSplit``. Hyper-parameters and fusion weights are chosen on training rows only.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning
from sklearn.metrics import (
    average_precision_score,
    f1_score,
    precision_recall_curve,
    precision_score,
    recall_score,
    roc_auc_score,
)
from sklearn.model_selection import GridSearchCV

from .config import CONFIG, THREAT_LEVELS, threat_threshold
from .data import DewsDataError, as_feature_matrix, feature_category, feature_columns, labels
from .fusion import LateFusionClassifier, _average_precision  # the check-free twin of average_precision_score
from .models import MODEL_NAMES, make_score_member, make_suite, param_grid, selected_features
from .splits import chrono_splits

__all__ = [
    "FUSION",
    "tune_suite",
    "fit_fusion",
    "holdout",
    "holdout_predictions",
    "bootstrap_intervals",
    "precision_at_k",
    "ranking_table",
    "plot_ranking",
    "TOP_K",
    "pooled_oof",
    "ablation",
    "relevance",
    "prediction_runtime",
    "Report",
    "evaluate_table",
    "early_prediction",
    "early_ablation",
    "plot_early",
    "plot_relevance",
    "plot_runtime",
]

FUSION = "late_fusion"
#: The ranking report's cut-offs: precision among the k highest-scored test flights.
TOP_K = (5, 10, 20)


def precision_at_k(y: np.ndarray, score: np.ndarray, ks: Sequence[int] = TOP_K) -> dict[str, float]:
    """Share of positives among the ``k`` highest-scored rows, for each ``k`` (a police user's
    sorted list). Ties are broken by row order (earlier flights first), so the value is defined
    for every score; ``k`` beyond the rows counts all rows."""
    order = np.argsort(-np.asarray(score, dtype=np.float64), kind="stable")
    y = np.asarray(y)[order]
    return {f"precision_at_{k}": float(y[:k].mean()) if len(y) else float("nan") for k in ks}


def _roc_auc(y: np.ndarray, score: np.ndarray) -> float:
    """ROC-AUC as the Mann-Whitney statistic (mid-ranks for ties), equal to scikit-learn's
    ``roc_auc_score`` for 0/1 ``y`` with both classes, without its input checks."""
    from scipy.stats import rankdata

    ranks = rankdata(score)
    n_pos = int(y.sum())
    n_neg = len(y) - n_pos
    return float((ranks[y == 1].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _metrics(y: np.ndarray, score: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    has_pos = y.sum() > 0
    return {
        "precision": float(precision_score(y, pred, zero_division=0)),
        "recall": float(recall_score(y, pred, zero_division=0)),
        "f1": float(f1_score(y, pred, zero_division=0)),
        "pr_auc": float(average_precision_score(y, score)) if has_pos else float("nan"),
        "roc_auc": float(roc_auc_score(y, score)) if has_pos and not y.all() else float("nan"),
        "n_pos": int(y.sum()),
        "n": int(len(y)),
    }


def tune_suite(
    X: np.ndarray,
    y: np.ndarray,
    names: Sequence[str] = MODEL_NAMES,
    *,
    n_splits: int = CONFIG.inner_splits,
    random_state: int = CONFIG.seed,
) -> list[tuple[str, object]]:
    """Grid-search every pipeline's top-k and main hyper-parameter on chronological folds of
    the training rows (scoring: average precision); return unfitted tuned pipelines."""
    folds = chrono_splits(y, n_splits)
    suite = make_suite(names, random_state=random_state)
    if len(folds) < 1:
        return suite
    tuned = []
    for name, pipe in suite:
        grid = GridSearchCV(clone(pipe), param_grid(name), scoring="average_precision", cv=folds,
                            refit=False, error_score=np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            grid.fit(X, y)
        scores = np.nan_to_num(grid.cv_results_["mean_test_score"], nan=-1.0)
        best = grid.cv_results_["params"][int(np.argmax(scores))]
        tuned.append((name, clone(pipe).set_params(**best)))
    return tuned


def fit_fusion(
    X: np.ndarray,
    y: np.ndarray,
    names: Sequence[str] = MODEL_NAMES,
    *,
    search: bool = False,
    threshold: float | str = "f1",
    n_bags: int = CONFIG.fusion_bags,
    combine: str = CONFIG.fusion_combine,
    random_state: int = CONFIG.seed,
    threat_score: np.ndarray | None = None,
    score_threshold: int | None = None,
) -> LateFusionClassifier:
    """Fit the suite and its late fusion on training rows (time-ordered): bagged ensemble
    selection of the weights (``n_bags`` bags; 0 = one greedy walk), the ``combine`` rule and
    the decision threshold (``"f1"``: tuned for F1 on inner folds of these rows, or a fixed number).
    With ``threat_score`` (the 1-10 scores of these rows) and ``score_threshold`` (the score of
    the positive class) the suite gets one more member trained on the score
    (:func:`dews.models.make_score_member`)."""
    suite = tune_suite(X, y, names, random_state=random_state) if search else make_suite(names, random_state=random_state)
    if (threat_score is None) != (score_threshold is None):
        raise ValueError("the threat-score member needs both threat_score and score_threshold")
    if threat_score is not None:
        suite.append(make_score_member(score_threshold, random_state=random_state))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return LateFusionClassifier(suite, threshold=threshold, n_bags=n_bags, combine=combine,
                                    random_state=random_state).fit(X, y, threat_score=threat_score)


def holdout_predictions(fusion: LateFusionClassifier, S: np.ndarray) -> np.ndarray:
    """The 0-1 decisions behind a hold-out table: single models at 0.5, the fusion at its threshold."""
    return np.c_[S[:, :-1] >= 0.5, S[:, -1] >= fusion.threshold_].astype(int)


def _scores_table(fusion: LateFusionClassifier, X: np.ndarray, y: np.ndarray) -> tuple[dict, np.ndarray]:
    M = fusion.model_scores(X, used_only=False)
    S = np.c_[M, np.clip(fusion.fuse(M), 0.0, 1.0)]  # the fused column is predict_proba's
    P = holdout_predictions(fusion, S)
    rows = {name: _metrics(y, S[:, j], P[:, j]) for j, name in enumerate([*fusion.names_, FUSION])}
    return rows, S


def _bootstrap_rows(y: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """``n_boot`` stratified resamples of the rows (``n_boot x len(y)`` indices): positives and
    negatives are each drawn with replacement in their own number, so that every resample of
    a test part with six positives still holds six (F1 and PR-AUC stay defined)."""
    parts = [np.flatnonzero(y == c) for c in (0, 1)]
    return np.hstack([rng.choice(part, size=(n_boot, part.size)) for part in parts if part.size])


def _resampled_metrics(y: np.ndarray, score: np.ndarray, pred: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, ...]:
    """F1, PR-AUC and ROC-AUC of one model on every resample (``rows``: ``n_boot x n`` indices)."""
    yy, pp = y[rows].astype(bool), pred[rows].astype(bool)
    tp = (yy & pp).sum(axis=1)
    wrong = (yy != pp).sum(axis=1)
    f1 = np.where(2 * tp + wrong > 0, 2 * tp / np.maximum(2 * tp + wrong, 1), 0.0)
    ap = np.array([_average_precision(yy[b].astype(int), score[rows[b]]) for b in range(len(rows))])
    roc = np.array([_roc_auc(yy[b], score[rows[b]]) for b in range(len(rows))])
    return f1, ap, roc


_INTERVAL_COLUMNS = ("f1_lo", "f1_hi", "pr_auc_lo", "pr_auc_hi", "roc_auc_lo", "roc_auc_hi")


def bootstrap_intervals(
    y: np.ndarray,
    S: np.ndarray,
    P: np.ndarray,
    names: Sequence[str],
    *,
    n_boot: int = 1000,
    level: float = 0.95,
    random_state: int = CONFIG.seed,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """How much of a hold-out ranking is noise: a stratified bootstrap of the test rows.

    ``S`` / ``P`` hold one column of scores / 0-1 predictions per model, the last being the late
    fusion (named ``names[-1]``). Returns (1) per model the percentile interval of F1, of
    PR-AUC and of ROC-AUC at ``level``, and (2) the *paired* comparison of the fusion with the single model of
    the best hold-out F1 (chosen on the test part itself, as the target states it) and with
    logistic regression: the observed difference, its interval, and the share of resamples in
    which the fusion is at least as good. With six test positives one hit moves F1 by ~0.1; the
    intervals say so in numbers. A test part of one class gives NaN intervals and no comparison.
    """
    y = np.asarray(y).astype(int)
    if y.min() == y.max():  # no positive (or no negative) to test on: nothing to bracket
        return pd.DataFrame(np.nan, index=list(names), columns=list(_INTERVAL_COLUMNS)), pd.DataFrame()
    rows = _bootstrap_rows(y, n_boot, np.random.default_rng(random_state))
    per = [_resampled_metrics(y, S[:, j], P[:, j], rows) for j in range(S.shape[1])]
    alpha = (1 - level) / 2
    q = [alpha, 1 - alpha]
    intervals = pd.DataFrame(
        [[*np.quantile(f1, q), *np.quantile(ap, q), *np.quantile(roc, q)] for f1, ap, roc in per],
        index=list(names), columns=list(_INTERVAL_COLUMNS),
    )
    observed = [(m["f1"], m["pr_auc"]) for m in (_metrics(y, S[:, j], P[:, j]) for j in range(S.shape[1]))]
    singles = list(range(S.shape[1] - 1))
    best = max(singles, key=lambda j: observed[j][0])  # the first of ties, in suite order
    others = {f"best single ({names[best]})": best}
    if "logistic_regression" in names[:-1]:
        others["logistic regression"] = list(names).index("logistic_regression")
    compare = {}
    for label, j in others.items():
        d_f1, d_ap = per[-1][0] - per[j][0], per[-1][1] - per[j][1]
        compare[label] = {
            "f1_diff": observed[-1][0] - observed[j][0], "f1_diff_lo": np.quantile(d_f1, alpha),
            "f1_diff_hi": np.quantile(d_f1, 1 - alpha), "share_fusion_f1_ge": float(np.mean(d_f1 >= 0)),
            "pr_auc_diff": observed[-1][1] - observed[j][1], "pr_auc_diff_lo": np.quantile(d_ap, alpha),
            "pr_auc_diff_hi": np.quantile(d_ap, 1 - alpha),
        }
    return intervals, pd.DataFrame(compare).T


def holdout(
    X: np.ndarray,
    y: np.ndarray,
    names: Sequence[str] = MODEL_NAMES,
    *,
    search: bool = False,
    train_fraction: float = CONFIG.train_fraction,
    fusion_params: Mapping[str, Any] | None = None,
) -> tuple[pd.DataFrame, LateFusionClassifier, np.ndarray]:
    """Train on the earliest ``train_fraction`` of rows, test on the rest.

    Returns per-model metrics (one row per model plus ``late_fusion``), the fitted fusion and
    the test-row score matrix (models..., fusion). ``fusion_params`` (``threshold``,
    ``n_bags``) go to :func:`fit_fusion`.
    """
    cut = int(round(len(y) * train_fraction))
    if y[:cut].sum() < 3 or (y[:cut] == 0).sum() < 3:
        raise DewsDataError("the training part of the chronological split needs >= 3 rows of each class")
    fusion = fit_fusion(X[:cut], y[:cut], names, search=search, **dict(fusion_params or {}))
    rows, S = _scores_table(fusion, X[cut:], y[cut:])
    return pd.DataFrame(rows).T, fusion, S


def _holdout_with_intervals(
    X: np.ndarray, y: np.ndarray, names: Sequence[str], *, search: bool, fusion_params: Mapping[str, Any] | None,
) -> tuple[pd.DataFrame, LateFusionClassifier, np.ndarray, pd.DataFrame]:
    """:func:`holdout` with the bootstrap intervals joined to its table, and the paired comparison."""
    table, fusion, S = holdout(X, y, names, search=search, fusion_params=fusion_params)
    intervals, compare = bootstrap_intervals(y[-len(S):], S, holdout_predictions(fusion, S), [*fusion.names_, FUSION])
    return table.join(intervals), fusion, S, compare


def pooled_oof(
    X: np.ndarray,
    y: np.ndarray,
    names: Sequence[str] = MODEL_NAMES,
    *,
    n_splits: int = CONFIG.outer_splits,
    search: bool = False,
    fusion_params: Mapping[str, Any] | None = None,
) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Outer ``TimeSeriesSplit``: fit on each fold's past, score its future, pool the scores.

    Returns pooled metrics per model and fusion, the pooled score matrix and pooled labels.
    """
    folds = chrono_splits(y, n_splits)
    if not folds:
        raise DewsDataError("no usable chronological fold (too few positives)")
    all_S, all_y = [], []
    for train, test in folds:
        fusion = fit_fusion(X[train], y[train], names, search=search, **dict(fusion_params or {}))
        _, S = _scores_table(fusion, X[test], y[test])
        all_S.append(np.c_[S, fusion.predict(X[test])])
        all_y.append(y[test])
    S, yy = np.vstack(all_S), np.concatenate(all_y)
    rows = {}
    for j, name in enumerate(list(names)):
        rows[name] = _metrics(yy, S[:, j], (S[:, j] >= 0.5).astype(int))
    rows[FUSION] = _metrics(yy, S[:, -2], S[:, -1].astype(int))
    return pd.DataFrame(rows).T, S[:, :-1], yy


def ablation(
    X: np.ndarray,
    y: np.ndarray,
    columns: Sequence[str],
    names: Sequence[str] = MODEL_NAMES,
    *,
    search: bool = False,
    fusion_params: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Hold-out fusion metrics with all features and with each feature category removed."""
    cats = [feature_category(c) for c in columns]
    out = {"all": holdout(X, y, names, search=search, fusion_params=fusion_params)[0].loc[FUSION]}
    for cat in sorted(set(cats)):
        keep = np.array([c != cat for c in cats])
        if not keep.any():
            continue
        out[f"-{cat}"] = holdout(X[:, keep], y, names, search=search, fusion_params=fusion_params)[0].loc[FUSION]
    return pd.DataFrame(out).T


def relevance(fusion: LateFusionClassifier, columns: Sequence[str]) -> pd.DataFrame:
    """Feature relevance (section 2.5.2): ``N_i`` = how many models select feature ``i``, and
    ``f_i = N_i / sum_k N_k``; also aggregated per category."""
    counts: dict[str, int] = {}
    for est in fusion.estimators_:
        for name in selected_features(est, list(columns)):
            base = name.removeprefix("missingindicator_")
            counts[base] = counts.get(base, 0) + 1
    total = sum(counts.values()) or 1
    df = pd.DataFrame(
        [(c, feature_category(c), n, n / total) for c, n in counts.items()],
        columns=["feature", "category", "N", "f"],
    ).sort_values(["f", "feature"], ascending=[False, True])
    return df.reset_index(drop=True)


def prediction_runtime(fusion: LateFusionClassifier, X: np.ndarray, repeats: int = 20) -> dict[str, float]:
    """Mean wall time (ms) of one fused prediction on a single row, and per row in a batch."""
    row = X[:1]
    fusion.predict_proba(row)
    t = time.perf_counter()
    for _ in range(repeats):
        fusion.predict_proba(row)
    single = (time.perf_counter() - t) / repeats * 1e3
    t = time.perf_counter()
    fusion.predict_proba(X)
    batch = (time.perf_counter() - t) / len(X) * 1e3
    return {"single_row_ms": single, "batch_per_row_ms": batch}


# --------------------------------------------------------------------------- report


_COMPARISON_NOTE = (
    "Paired stratified bootstrap of the test rows (1000 resamples, positives and negatives resampled in "
    "their own numbers): `f1_lo`/`f1_hi` and `pr_auc_lo`/`pr_auc_hi` above are 95 % intervals; below, the "
    "fusion's F1 and PR-AUC minus the other model's, their 95 % intervals, and the share of resamples "
    "where the fusion's F1 is at least the other's. The best single model is chosen on the test part itself."
)


@dataclass
class Report:
    """Tables of an evaluation, written as markdown, CSV and PNG by :meth:`write`."""

    holdout: dict[str, pd.DataFrame] = field(default_factory=dict)
    pooled: dict[str, pd.DataFrame] = field(default_factory=dict)
    ablation: dict[str, pd.DataFrame] = field(default_factory=dict)
    relevance: dict[str, pd.DataFrame] = field(default_factory=dict)
    weights: dict[str, pd.Series] = field(default_factory=dict)
    runtime: dict[str, dict[str, float]] = field(default_factory=dict)
    comparison: dict[str, pd.DataFrame] = field(default_factory=dict)
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    ranking: dict[str, pd.DataFrame] = field(default_factory=dict)
    meta: dict[str, str] = field(default_factory=dict)

    def markdown(self) -> str:
        lines = ["# DEWS evaluation", ""]
        for k, v in self.meta.items():
            lines.append(f"- {k}: {v}")
        lines.append("")
        for title, tables in (
            ("Chronological hold-out (train earliest part, test the rest)", self.holdout),
            ("Pooled out-of-fold scores (outer TimeSeriesSplit)", self.pooled),
            ("Ablation (late fusion, one category removed)", self.ablation),
        ):
            for level, df in tables.items():
                lines += [f"## {title}: {level}", "", _md(df), ""]
                if tables is self.holdout and len(self.comparison.get(level, ())):
                    lines += [f"### {level}: late fusion against single models", "", _COMPARISON_NOTE, "",
                              _md(self.comparison[level]), ""]
        for level, df in self.ranking.items():
            lines += [f"## Ranking on the hold-out: {level} (precision among the k highest-scored test flights)", "",
                      _md(df), ""]
        for level, w in self.weights.items():
            lines += [f"## Fusion weights: {level}", "", _md(w.to_frame("weight")), ""]
        for level, df in self.relevance.items():
            cat = df.groupby("category")["f"].sum().sort_values(ascending=False).to_frame("f")
            lines += [f"## Feature relevance by category: {level}", "", _md(cat), ""]
        for level, rt in self.runtime.items():
            lines += [f"## Runtime: {level}", "", _md(pd.Series(rt).to_frame("ms")), ""]
        return "\n".join(lines)

    def write(self, out: str | Path) -> list[Path]:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        written = [out / "report.md"]
        written[0].write_text(self.markdown())
        for kind, tables in (("holdout", self.holdout), ("pooled", self.pooled), ("ablation", self.ablation),
                             ("relevance", self.relevance), ("comparison", self.comparison),
                             ("ranking", self.ranking)):
            for level, df in tables.items():
                p = out / f"{kind}_{level}.csv"
                df.to_csv(p, index=kind != "relevance")
                written.append(p)
        written += self._plots(out)
        return written

    def _plots(self, out: Path) -> list[Path]:
        plt = _pyplot()

        paths = []
        if self.holdout:  # Figure 2.3 layout: precision, recall, F1 per model, one row per level
            levels = list(self.holdout)
            fig, axes = plt.subplots(len(levels), 3, figsize=(15, 3.6 * len(levels)), squeeze=False)
            for r, level in enumerate(levels):
                df = self.holdout[level]
                for c, metric in enumerate(("precision", "recall", "f1")):
                    ax = axes[r, c]
                    colors = ["tab:red" if i == FUSION else "tab:blue" for i in df.index]
                    value = df[metric].astype(float)
                    err = None
                    if metric == "f1" and {"f1_lo", "f1_hi"} <= set(df.columns):  # the bootstrap interval
                        err = np.vstack([value - df.f1_lo.astype(float), df.f1_hi.astype(float) - value])
                    ax.bar(range(len(df)), value, color=colors, yerr=err, capsize=2)
                    ax.set_xticks(range(len(df)), df.index, rotation=70, fontsize=7)
                    ax.set_ylim(0, 1)
                    ax.set_title(f"{level}: {metric}")
            paths.append(_save_figure(fig, out / "holdout_metrics.png"))
        if self.ablation:  # Figure 2.4 layout: F1 per removed category, dashed line = all
            fig, axes = plt.subplots(1, len(self.ablation), figsize=(5 * len(self.ablation), 3.6), squeeze=False)
            for c, (level, df) in enumerate(self.ablation.items()):
                ax = axes[0, c]
                rest = df.drop(index="all")
                ax.bar(range(len(rest)), rest["f1"].astype(float))
                ax.axhline(float(df.loc["all", "f1"]), ls="--", color="k")
                ax.set_xticks(range(len(rest)), rest.index, rotation=45, fontsize=8)
                ax.set_ylim(0, 1)
                ax.set_title(f"{level}: F1 without a category")
            paths.append(_save_figure(fig, out / "ablation.png"))
        if self.relevance:  # Figure 2.5 layout: relative frequency per category
            fig, axes = plt.subplots(1, len(self.relevance), figsize=(5 * len(self.relevance), 3.6), squeeze=False)
            for c, (level, df) in enumerate(self.relevance.items()):
                cat = df.groupby("category")["f"].sum().sort_values(ascending=False)
                axes[0, c].bar(cat.index, cat.values)
                axes[0, c].set_title(f"{level}: selected-feature share")
                axes[0, c].tick_params(axis="x", rotation=45)
            paths.append(_save_figure(fig, out / "relevance.png"))
        if self.ranking:
            paths.append(plot_ranking(self.ranking, out / "ranking.png"))
        if self.curves:
            fig, ax = plt.subplots(figsize=(5, 4))
            for level, (yy, s) in self.curves.items():
                prec, rec, _ = precision_recall_curve(yy, s)
                ax.plot(rec, prec, label=f"{level} (AP {average_precision_score(yy, s):.2f})")
            ax.set_xlabel("recall")
            ax.set_ylabel("precision")
            ax.set_title("Late fusion, pooled out-of-fold")
            ax.legend()
            paths.append(_save_figure(fig, out / "pr_curves.png"))
        return paths


def ranking_table(y: np.ndarray, S: np.ndarray, names: Sequence[str], ks: Sequence[int] = TOP_K) -> pd.DataFrame:
    """Precision at the top ``k`` test flights of every model (one column of ``S`` each)."""
    return pd.DataFrame([precision_at_k(y, S[:, j], ks) for j in range(S.shape[1])], index=list(names))


def plot_ranking(ranking: Mapping[str, pd.DataFrame], path: str | Path) -> Path:
    """Precision at the top k flights per model, one panel per level (the fusion in red)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(ranking), figsize=(6 * len(ranking), 4), squeeze=False)
    for c, (level, df) in enumerate(ranking.items()):
        ax = axes[0, c]
        width = 0.8 / len(df.columns)
        for i, column in enumerate(df.columns):
            colors = ["tab:red" if m == FUSION else f"C{i}" for m in df.index]
            ax.bar(np.arange(len(df)) + i * width, df[column].astype(float), width, color=colors,
                   alpha=0.4 + 0.6 * (i + 1) / len(df.columns), label=column.replace("precision_at_", "top "))
        ax.set_xticks(np.arange(len(df)) + 0.4 - width / 2, df.index, rotation=70, fontsize=7)
        ax.set_ylim(0, 1)
        ax.set_title(f"{level}: precision at the top k test flights")
        ax.legend(fontsize=7)
    return _save_figure(fig, Path(path))


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (unless a backend was chosen already)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save_figure(fig, path: Path) -> Path:
    """Lay out, write as PNG and close a report figure."""
    plt = _pyplot()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _md(df: pd.DataFrame) -> str:
    cols = [str(c) for c in df.columns]
    lines = ["| | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for idx, row in df.iterrows():
        cells = [str(int(v)) if c in ("n", "n_pos", "N") and v == v else
                 f"{v:.3f}" if isinstance(v, (float, np.floating)) else str(v) for c, v in zip(cols, row.to_numpy())]
        lines.append(f"| {idx} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def evaluate_table(
    df: pd.DataFrame,
    *,
    label: str = "threat_score",
    levels: Iterable[str | int] = tuple(THREAT_LEVELS),
    names: Sequence[str] = MODEL_NAMES,
    search: bool = False,
    pooled: bool = True,
    do_ablation: bool = True,
    exclude: Sequence[str] = (),
    progress=None,
    fusion_params: Mapping[str, Any] | None = None,
) -> Report:
    """Run the protocols of section 2.5 on a time-ordered feature table."""
    columns = feature_columns(df, exclude=[label, *exclude])
    if not columns:
        raise DewsDataError("the table has no numeric feature columns")
    X = as_feature_matrix(df, columns)
    report = Report(meta={
        "rows": str(len(df)),
        "features": str(len(columns)),
        "train fraction": str(CONFIG.train_fraction),
        "models": ", ".join(names),
        "hyper-parameter search": str(search),
        **{f"fusion {'bags' if k == 'n_bags' else k}": str(v) for k, v in (fusion_params or {}).items()},
    })
    for level in levels:
        thr = threat_threshold(level)
        name = level if isinstance(level, str) else f"score>={thr}"
        y = labels(df[label], thr)
        if progress:
            progress(f"{name}: hold-out")
        table, fusion, S, report.comparison[name] = _holdout_with_intervals(
            X, y, names, search=search, fusion_params=fusion_params)
        report.holdout[name] = table
        report.ranking[name] = ranking_table(y[-len(S):], S, [*fusion.names_, FUSION])
        report.weights[name] = pd.Series(fusion.weights_, index=fusion.names_)
        report.relevance[name] = relevance(fusion, columns)
        report.runtime[name] = prediction_runtime(fusion, X)
        if pooled:
            if progress:
                progress(f"{name}: pooled out-of-fold")
            ptable, S, yy = pooled_oof(X, y, names, search=search, fusion_params=fusion_params)
            report.pooled[name] = ptable
            report.curves[name] = (yy, S[:, -1])
        if do_ablation:
            if progress:
                progress(f"{name}: ablation")
            report.ablation[name] = ablation(X, y, columns, names, search=search, fusion_params=fusion_params)
    return report


def early_prediction(
    trajectories,
    scores,
    city,
    *,
    level: str | int = "HTP",
    windows: Sequence[float] = CONFIG.windows_s,
    names: Sequence[str] = MODEL_NAMES,
    search: bool = False,
    fusion_params: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """Early threat prediction (section 2.5.2): for each window ``j``, extract features of
    ``tr(tau, j)`` for every flight (history against the same window of earlier flights), then run the
    chronological hold-out. Returns one row per (window, model) with precision/recall/F1/PR-AUC
    and their bootstrap intervals (``f1_lo`` ... ``pr_auc_hi``, :func:`bootstrap_intervals`),
    plus extraction and fused-prediction times per flight; the fusion rows also carry the
    feature relevance ``f^(w)`` per category (``rel_<category>``)."""
    from .features import extract_table

    thr = threat_threshold(level)
    y = labels(np.asarray(scores), thr)
    rows = []
    for j in windows:
        t0 = time.perf_counter()
        df = extract_table(trajectories, city, scores=scores, window=j)
        extract_ms = (time.perf_counter() - t0) / len(trajectories) * 1e3
        columns = feature_columns(df, exclude=["threat_score"])
        X = as_feature_matrix(df, columns)
        table, fusion, _, _ = _holdout_with_intervals(X, y, names, search=search, fusion_params=fusion_params)
        rt = prediction_runtime(fusion, X, repeats=5)
        rel = relevance(fusion, columns).groupby("category")["f"].sum()
        for model, m in table.iterrows():
            extra = {f"rel_{c}": float(v) for c, v in rel.items()} if model == FUSION else {}
            rows.append({"window_s": j, "model": model, **m.to_dict(), "extract_ms": extract_ms,
                         "predict_ms": rt["single_row_ms"] if model == FUSION else float("nan"), **extra})
    return pd.DataFrame(rows)


def early_ablation(
    trajectories,
    scores,
    city,
    *,
    window: float = 30.0,
    level: str | int = "HTP",
    names: Sequence[str] = MODEL_NAMES,
    search: bool = False,
    fusion_params: Mapping[str, Any] | None = None,
) -> pd.DataFrame:
    """The ablation study (section 2.5.2) at one observation window: hold-out metrics of the
    late fusion on ``tr(tau, window)`` with all features and with each category removed."""
    from .features import extract_table

    y = labels(np.asarray(scores), threat_threshold(level))
    df = extract_table(trajectories, city, scores=scores, window=window)
    columns = feature_columns(df, exclude=["threat_score"])
    return ablation(as_feature_matrix(df, columns), y, columns, names, search=search, fusion_params=fusion_params)


def plot_relevance(df: pd.DataFrame, path: str | Path, title: str = "HTP") -> Path:
    """Figure 2.5 layout: share of selected features per category against the window."""
    plt = _pyplot()

    fus = df[df.model == FUSION].set_index("window_s")
    rel = fus[[c for c in fus.columns if c.startswith("rel_")]].fillna(0.0)
    fig, ax = plt.subplots(figsize=(8, 4))
    bottom = np.zeros(len(rel))
    labels_ = [f"{w:g}" for w in rel.index]
    for c in rel.columns:
        ax.bar(labels_, rel[c].to_numpy(), bottom=bottom, label=c.removeprefix("rel_"))
        bottom += rel[c].to_numpy()
    ax.set_xlabel("observation window (s)")
    ax.set_ylabel("relative frequency f")
    ax.set_title(f"{title}: feature relevance by category")
    ax.legend(fontsize=7, ncol=2)
    return _save_figure(fig, Path(path))


def plot_runtime(df: pd.DataFrame, path: str | Path, title: str = "HTP") -> Path:
    """Figure 2.6 layout: feature extraction (left) and fused prediction (right) time per flight
    against the observation window, in milliseconds (the seed plots seconds: ~3 s)."""
    plt = _pyplot()

    fus = df[df.model == FUSION].sort_values("window_s")
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, column, what in ((axes[0], "extract_ms", "feature extraction"),
                             (axes[1], "predict_ms", "prediction with late fusion")):
        ax.plot(fus.window_s, fus[column], marker="o", color="k")
        ax.set_xscale("log")
        ax.set_ylim(bottom=0)
        ax.set_xlabel("observation window (s)")
        ax.set_ylabel("ms per flight")
        ax.set_title(f"{title}: {what}")
    return _save_figure(fig, Path(path))


def plot_early(df: pd.DataFrame, path: str | Path, title: str = "HTP") -> Path:
    """Figure 2.3 layout: precision, recall, F1 against the observation window (top: <= 30 s)."""
    plt = _pyplot()

    fig, axes = plt.subplots(2, 3, figsize=(15, 7))
    for c, metric in enumerate(("precision", "recall", "f1")):
        for r, limit in enumerate((30, None)):
            ax = axes[r, c]
            for model, g in df.groupby("model", sort=False):
                g = g if limit is None else g[g.window_s <= limit]
                ax.plot(g.window_s, g[metric], marker="o", lw=2.5 if model == FUSION else 1,
                        color="k" if model == FUSION else None, label=model)
                if model == FUSION and metric == "f1" and "f1_lo" in g:  # how wide the noise is
                    ax.fill_between(g.window_s, g.f1_lo, g.f1_hi, color="k", alpha=0.12, lw=0,
                                    label="late fusion F1, 95 % bootstrap interval")
            ax.set_title(f"{title}: {metric}" + (" (<= 30 s)" if limit else ""))
            ax.set_xlabel("observation window (s)")
            ax.set_ylim(0, 1)
    axes[0, 0].legend(fontsize=6)
    return _save_figure(fig, Path(path))
