"""Nested chronological evaluation of the late fusion's combine rules on the real Hague table.

Only the *training rows* of the hold-out are used (the earliest 75 %, 181 flights): an outer
``TimeSeriesSplit(4)`` of them, each fusion fitted on a fold's past (with its own inner folds),
scored on the fold's future, the future scores pooled. Per level (HTP, MTP, LTP) it prints the
pooled PR-AUC, ROC-AUC and F1 of every combine rule (``sum``, ``logit``, ``rank``; with the
searched weights and with equal weights over all members) and the
PR-AUC of the best single model (chosen on the pooled scores themselves, in hindsight). The
rules share the fitted members of each fold (``LateFusionClassifier.with_combine``).

The selection rule, written down in docs/dews.md before this was first run: the highest nested
PR-AUC averaged over the three levels becomes the default; ``sum`` keeps it on a tie (0.005).
The equal-weight candidates were added in a second round, after the first (searched weights
only) had kept ``sum``; the same rule, written down before that round was run.

    python benchmarks/dews_fusion_rules.py            # ~4 min on 2 shared cores
    python benchmarks/dews_fusion_rules.py --quick    # HTP only, 3 models
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from sklearn.exceptions import ConvergenceWarning  # noqa: E402
from sklearn.metrics import average_precision_score, f1_score, roc_auc_score  # noqa: E402

from dews.config import CONFIG, THREAT_LEVELS  # noqa: E402
from dews.data import as_feature_matrix, feature_columns, labels, load_hague  # noqa: E402
from dews.evaluate import fit_fusion  # noqa: E402
from dews.fusion import COMBINE_RULES  # noqa: E402
from dews.models import MODEL_NAMES  # noqa: E402
from dews.splits import chrono_splits  # noqa: E402


#: The candidates: each combine rule with the searched (bagged) weights, and with equal weights
#: over all members (no weight search at all: nothing to over-fit to a dozen inner positives).
RULES = (*COMBINE_RULES, *(f"equal {r}" for r in COMBINE_RULES))


def _candidate(base, rule: str):
    """The fold's fitted fusion with the candidate's combine rule and weighting."""
    return base.with_combine(rule.removeprefix("equal "), "equal" if rule.startswith("equal ") else "search")


def nested(X: np.ndarray, y: np.ndarray, names) -> dict:
    """Pooled outer-fold scores of every single model and every combine rule."""
    singles, fused, decided, truth = [], {r: [] for r in RULES}, {r: [] for r in RULES}, []
    for train, test in chrono_splits(y, CONFIG.outer_splits):
        base = fit_fusion(X[train], y[train], names)
        M = base.model_scores(X[test], used_only=False)
        singles.append(M)
        truth.append(y[test])
        for rule in RULES:
            f = _candidate(base, rule)
            s = np.clip(f.fuse(M), 0.0, 1.0)
            fused[rule].append(s)
            decided[rule].append(f.fuse(M) >= f.threshold_)
        print(f"  fold of {len(train)} rows done", file=sys.stderr, flush=True)
    yy, M = np.concatenate(truth), np.vstack(singles)
    row = {"rows": len(yy), "positives": int(yy.sum())}
    single_ap = {n: average_precision_score(yy, M[:, j]) for j, n in enumerate(names)}
    best = max(single_ap, key=single_ap.get)
    row["best single"], row["best single PR-AUC"] = best, single_ap[best]
    for rule in RULES:
        s, d = np.concatenate(fused[rule]), np.concatenate(decided[rule])
        row[f"{rule} PR-AUC"] = average_precision_score(yy, s)
        row[f"{rule} ROC-AUC"] = roc_auc_score(yy, s)
        row[f"{rule} F1"] = f1_score(yy, d)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="HTP only, 3 models")
    args = parser.parse_args()
    warnings.simplefilter("ignore", ConvergenceWarning)
    df = load_hague()
    X = as_feature_matrix(df, feature_columns(df, exclude=["threat_score"]))
    cut = int(round(len(df) * CONFIG.train_fraction))
    names = ("logistic_regression", "naive_bayes", "random_forest") if args.quick else MODEL_NAMES
    levels = {"HTP": THREAT_LEVELS["HTP"]} if args.quick else THREAT_LEVELS
    rows = {}
    for level, thr in levels.items():
        print(f"{level}:", file=sys.stderr, flush=True)
        y = labels(df["threat_score"], thr)[:cut]
        rows[level] = nested(X[:cut], y, names)
    table = pd.DataFrame(rows).T
    print(table.to_string(float_format=lambda v: f"{v:.3f}"))
    means = {r: float(table[f"{r} PR-AUC"].astype(float).mean()) for r in RULES}
    print("mean nested PR-AUC over levels:", {r: round(v, 3) for r, v in means.items()})
    best = max(means, key=means.get)
    chosen = "sum" if means[best] - means["sum"] <= 0.005 else best
    print(f"rule chosen: {chosen}")


if __name__ == "__main__":
    main()
