"""Nested chronological evaluation of the late fusion's options on the real Hague table.

Only the *training rows* of the hold-out are used (the earliest 75 %, 181 flights): an outer
``TimeSeriesSplit(4)`` of them, each fusion fitted on a fold's past (with its own inner folds),
scored on the fold's future, the future scores pooled. Per level (HTP, MTP, LTP) it prints the
pooled PR-AUC and F1 (with 95 % stratified bootstrap intervals of the pooled rows) and ROC-AUC of
every candidate, and the best single member (chosen on the pooled scores themselves, in
hindsight). The candidates share the fitted members of each fold
(``LateFusionClassifier.with_combine`` / ``with_members``): each fold fits the 11 models and the
threat-score member once.

Rounds 1 and 2 (combine rules ``sum``, ``logit``, ``rank`` with searched and with equal weights
over the 11 models) kept ``sum``; their rule: the highest nested PR-AUC averaged over the three
levels becomes the default, ``sum`` keeps it on a tie (0.005).

Round 3 (issue 17: stacking and the threat-score member), candidates: ``stack`` (a logistic
regression on the 11 members' inner out-of-fold logits, its threshold on its own out-of-fold
scores) and, with the 12th member trained on the 1-10 threat score (``+score``), ``sum``,
``logit``, ``rank``, ``equal rank`` and ``stack``. **The selection rule, written down here and in
docs/dews.md before round 3 was run:** a candidate *qualifies* when at each of HTP, MTP and LTP
(a) its nested PR-AUC is >= the best single member's nested PR-AUC (the best of all 12
members, the threat-score member included, chosen in hindsight on the same pooled scores), and
(b) its nested F1 is >= today's fusion's (``sum``, searched weights, 11 members). Among the
qualifying candidates the one with the highest mean PR-AUC over the three levels becomes the
default (ties within 0.005: the simpler one, in the order listed). If none qualifies the
default stays ``sum`` and each candidate's distance is reported: the worst level's PR-AUC gap
to the best single member and F1 gap to today's fusion. The intervals are reported, not used
by the rule. (Round 3's result, 2026-12-18: no candidate qualifies, ``sum`` stays; docs/dews.md.)

Round 4 (issue 17, third session: the third family of fusions judged on these same rows, its
idea suggested by rounds 1-3; docs/dews.md says what that costs), candidates: ``select`` (the 11
classifiers) and ``select +score`` (12 members). ``combine="select"`` is greedy ensemble
selection with replacement (Caruana et al. 2004), unbagged, on the members' inner out-of-fold
probabilities, maximising their PR-AUC, with early stopping: start from the member with the
highest inner PR-AUC (first listed on ties); at each step add the member (members may repeat)
whose addition gives the highest inner PR-AUC (first listed on ties), but only if that raises it
by at least ``CONFIG.select_min_gain = 0.01`` (fixed a priori, not tuned), else stop; at most
``n_rounds`` copies; weights = counts / total; fused score = the weighted sum of probabilities;
threshold = the F1-best one on the selection's inner out-of-fold scores. One member selected is
"pick the single best member". **Round 4's rule, written down here and in docs/dews.md and
committed before round 4 was run:** round 3's rule with round 4's candidates: a candidate
qualifies when at each of HTP, MTP and LTP its nested PR-AUC is >= the best single member's (of
all 12, in hindsight on the same pooled scores) and its nested F1 is >= today's fusion's (``sum``,
11 members); among qualifying ones the higher mean PR-AUC over the three levels wins (within
0.005: ``select``, listed first) and becomes the default; if neither qualifies ``sum`` stays and
the distances are reported. Intervals are reported, not used by the rule; the hold-out's test
rows are read only after the choice. (Round 4's result, 2026-12-18: neither qualifies, ``sum``
stays; both fall furthest short at HTP, ``select`` by 0.258, ``select +score`` by 0.235;
docs/dews.md, with ``--diagnose``'s account of why.)

    python benchmarks/dews_fusion_rules.py            # ~25 min on 2 shared cores
    python benchmarks/dews_fusion_rules.py --level HTP --save out/   # one level (~8 min), saved
    python benchmarks/dews_fusion_rules.py --choose out/             # the rules on the saved levels
    python benchmarks/dews_fusion_rules.py --quick    # HTP only, 3 models
    python benchmarks/dews_fusion_rules.py --holdout  # after the choice: rounds 3-4 on the 60 test rows
    python benchmarks/dews_fusion_rules.py --diagnose HTP  # after the choice: what select kept, per fold
"""

from __future__ import annotations

import argparse
import json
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
from engine import write_atomically  # noqa: E402
from dews.data import as_feature_matrix, feature_columns, labels, load_hague  # noqa: E402
from dews.evaluate import _bootstrap_rows, _resampled_metrics, fit_fusion  # noqa: E402
from dews.models import MODEL_NAMES, SCORE_MEMBER  # noqa: E402
from dews.splits import chrono_splits  # noqa: E402

TODAY = "sum"
#: Rounds 1-2 (11 members) and round 3 (stacking; "+score": with the threat-score member).
EARLIER = ("sum", "logit", "rank", "equal sum", "equal logit", "equal rank")
ROUND_3 = ("stack", "sum +score", "logit +score", "rank +score", "equal rank +score", "stack +score")
#: Round 4 (issue 17, third session): greedy ensemble selection with early stopping.
ROUND_4 = ("select", "select +score")
ROUNDS = {"round 3": ROUND_3, "round 4": ROUND_4}
CANDIDATES = (*EARLIER, *ROUND_3, *ROUND_4)
TIE = 0.005


def _candidate(base, name: str, classifiers):
    """The fold's fitted fusion (all members) as the candidate: its members, rule, weighting."""
    rule = name.removesuffix(" +score")
    fusion = base if name.endswith(" +score") else base.with_members(classifiers)
    return fusion.with_combine(rule.removeprefix("equal "), "equal" if rule.startswith("equal ") else "search")


def _interval(y, score, pred, rows) -> tuple[float, float, float, float]:
    f1, ap, _ = _resampled_metrics(y, score, pred, rows)
    return (*np.quantile(ap, [0.025, 0.975]), *np.quantile(f1, [0.025, 0.975]))


def nested(X: np.ndarray, y: np.ndarray, score: np.ndarray, threshold: int, names) -> tuple[dict, dict]:
    """Pooled outer-fold scores of every member and candidate: (row of the table, gaps)."""
    singles, fused, decided, truth = [], {c: [] for c in CANDIDATES}, {c: [] for c in CANDIDATES}, []
    for train, test in chrono_splits(y, CONFIG.outer_splits):
        base = fit_fusion(X[train], y[train], names, threat_score=score[train], score_threshold=threshold)
        M = base.model_scores(X[test], used_only=False)
        singles.append(M)
        truth.append(y[test])
        for name in CANDIDATES:
            f = _candidate(base, name, names)
            S = M if name.endswith(" +score") else M[:, : len(names)]
            fused[name].append(np.clip(f.fuse(S), 0.0, 1.0))
            decided[name].append(f.fuse(S) >= f.threshold_)
        print(f"  fold of {len(train)} rows done", file=sys.stderr, flush=True)
    yy, M = np.concatenate(truth), np.vstack(singles)
    rows = _bootstrap_rows(yy, 1000, np.random.default_rng(CONFIG.seed))
    row = {"rows": len(yy), "positives": int(yy.sum())}
    members = [*names, SCORE_MEMBER]
    single_ap = {n: average_precision_score(yy, M[:, j]) for j, n in enumerate(members)}
    best = max(single_ap, key=single_ap.get)
    lo, hi, _, _ = _interval(yy, M[:, members.index(best)], M[:, members.index(best)] >= 0.5, rows)
    row["best single"], row["best single PR-AUC"] = best, f"{single_ap[best]:.3f} [{lo:.3f}, {hi:.3f}]"
    row[f"{SCORE_MEMBER} PR-AUC"] = f"{single_ap[SCORE_MEMBER]:.3f}"
    best_classifier = max(names, key=single_ap.get)  # the rounds 1-2 comparison, for reference
    row["best classifier"] = f"{best_classifier} {single_ap[best_classifier]:.3f}"
    values = {}
    for name in CANDIDATES:
        s, d = np.concatenate(fused[name]), np.concatenate(decided[name])
        ap, f1 = average_precision_score(yy, s), f1_score(yy, d)
        ap_lo, ap_hi, f1_lo, f1_hi = _interval(yy, s, d, rows)
        row[f"{name} PR-AUC"] = f"{ap:.3f} [{ap_lo:.3f}, {ap_hi:.3f}]"
        row[f"{name} F1"] = f"{f1:.3f} [{f1_lo:.3f}, {f1_hi:.3f}]"
        row[f"{name} ROC-AUC"] = f"{roc_auc_score(yy, s):.3f}"
        values[name] = (ap, f1)
    gaps = {n: (values[n][0] - single_ap[best], values[n][1] - values[TODAY][1], values[n][0]) for n in CANDIDATES}
    return row, gaps


def choose(gaps: dict[str, dict], candidates=ROUND_3) -> tuple[str, pd.DataFrame]:
    """Round 3's rule (module docstring; round 4's is the same) applied to the per-level gaps
    of one round's candidates."""
    table = pd.DataFrame({
        name: {"worst PR-AUC - best single": min(g[name][0] for g in gaps.values()),
               "worst F1 - today's": min(g[name][1] for g in gaps.values()),
               "mean PR-AUC": float(np.mean([g[name][2] for g in gaps.values()]))}
        for name in candidates}).T
    table["qualifies"] = (table["worst PR-AUC - best single"] >= 0) & (table["worst F1 - today's"] >= 0)
    chosen, best_mean = TODAY, -np.inf
    for name in candidates:  # in the listed order: a later one must beat by more than TIE
        if table.loc[name, "qualifies"] and table.loc[name, "mean PR-AUC"] > best_mean + TIE:
            chosen, best_mean = name, table.loc[name, "mean PR-AUC"]
    return chosen, table


def holdout(X, df, cut: int, levels, names) -> None:
    """Read only after the choice: every round-3/4 candidate and member on the hold-out's test rows."""
    score = df["threat_score"].to_numpy(dtype=np.float64)
    for level, thr in levels.items():
        y = labels(df["threat_score"], thr)
        base = fit_fusion(X[:cut], y[:cut], names, threat_score=score[:cut], score_threshold=thr)
        M, yt = base.model_scores(X[cut:], used_only=False), y[cut:]
        members = {n: round(average_precision_score(yt, M[:, j]), 3) for j, n in enumerate(base.names_)}
        fused = {}
        for name in (TODAY, *ROUND_3, *ROUND_4):
            f = _candidate(base, name, names)
            z = f.fuse(M if name.endswith(" +score") else M[:, : len(names)])
            fused[name] = (round(average_precision_score(yt, z), 3), round(f1_score(yt, z >= f.threshold_), 3))
        print(f"{level} hold-out ({int(yt.sum())} of {len(yt)} positive), member PR-AUC {members}, "
              f"candidate (PR-AUC, F1) {fused}", flush=True)


def diagnose(X, y, score, threshold: int, names) -> None:
    """After the choice, to say why: per outer fold, each member's inner out-of-fold PR-AUC, what
    ``select +score`` kept, and each member's PR-AUC on the fold's future (nothing is chosen)."""
    for train, test in chrono_splits(y, CONFIG.outer_splits):
        base = fit_fusion(X[train], y[train], names, threat_score=score[train], score_threshold=threshold)
        selection = base.with_combine("select")
        P, yb = base.oof_scores_, base.oof_labels_
        scored = ~np.isnan(P).any(axis=1)
        usable = np.unique(yb[scored]).size == 2
        M = base.model_scores(X[test], used_only=False)
        kept = {n: round(float(w), 3) for n, w in zip(base.names_, selection.weights_) if w}
        print(f"outer fold: {len(train)} training rows ({int(y[train].sum())} positive), {int(scored.sum())} inner "
              f"scored ({int(yb[scored].sum())} positive), future {len(test)} ({int(y[test].sum())} positive); "
              f"select +score kept {kept}, future PR-AUC {average_precision_score(y[test], selection.fuse(M)):.3f}")
        for j, n in enumerate(base.names_):
            inner = f"{average_precision_score(yb[scored], P[scored, j]):.3f}" if usable else "  -  "
            print(f"  {n:22s} inner {inner}  future {average_precision_score(y[test], M[:, j]):.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="HTP only, 3 models")
    parser.add_argument("--holdout", action="store_true", help="after the choice: the hold-out's test rows")
    parser.add_argument("--level", choices=sorted(THREAT_LEVELS), help="run this level only (with --save)")
    parser.add_argument("--save", type=Path, metavar="DIR", help="write the level's results to DIR/<level>.json")
    parser.add_argument("--choose", type=Path, metavar="DIR", help="apply the rules to the levels saved in DIR")
    parser.add_argument("--diagnose", choices=sorted(THREAT_LEVELS), help="after the choice: select's folds")
    args = parser.parse_args()
    if args.choose:
        return report(*_load_levels(args.choose))
    warnings.simplefilter("ignore", ConvergenceWarning)
    df = load_hague()
    X = as_feature_matrix(df, feature_columns(df, exclude=["threat_score"]))
    score = df["threat_score"].to_numpy(dtype=np.float64)
    cut = int(round(len(df) * CONFIG.train_fraction))
    names = ("logistic_regression", "naive_bayes", "random_forest") if args.quick else MODEL_NAMES
    levels = {"HTP": THREAT_LEVELS["HTP"]} if args.quick else THREAT_LEVELS
    if args.level:
        levels = {args.level: THREAT_LEVELS[args.level]}
    if args.holdout:
        return holdout(X, df, cut, levels, names)
    if args.diagnose:
        thr = THREAT_LEVELS[args.diagnose]
        return diagnose(X[:cut], labels(df["threat_score"], thr)[:cut], score[:cut], thr, names)
    rows, gaps = {}, {}
    for level, thr in levels.items():
        print(f"{level}:", file=sys.stderr, flush=True)
        y = labels(df["threat_score"], thr)[:cut]
        rows[level], gaps[level] = nested(X[:cut], y, score[:cut], thr, names)
        if args.save:
            args.save.mkdir(parents=True, exist_ok=True)
            write_atomically(args.save / f"{level}.json", json.dumps({"row": rows[level], "gaps": gaps[level]}))
    report(rows, gaps)


def _load_levels(folder: Path) -> tuple[dict, dict]:
    """The rows and gaps of the levels saved by ``--level L --save folder`` (all three needed)."""
    rows, gaps = {}, {}
    for level in THREAT_LEVELS:
        path = folder / f"{level}.json"
        if not path.is_file():
            _refuse(f"{path} is missing: run --level {level} --save {folder} first")
        try:
            saved = json.loads(path.read_text())
            rows[level], gaps[level] = saved["row"], {n: tuple(map(float, saved["gaps"][n])) for n in CANDIDATES}
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as error:
            _refuse(f"{path} is not a level saved by this script ({type(error).__name__}: {error})")
    return rows, gaps


def _refuse(message: str) -> None:
    print(f"dews_fusion_rules: {message}", file=sys.stderr)
    sys.exit(2)


def report(rows: dict, gaps: dict) -> None:
    """The table of every level, then each round's rule applied (when all three levels ran)."""
    table = pd.DataFrame(rows)
    with pd.option_context("display.max_rows", None, "display.width", 200):
        print(table.to_string())
    if len(gaps) < len(THREAT_LEVELS):
        return
    for round_name, candidates in ROUNDS.items():
        chosen, summary = choose(gaps, candidates)
        print(summary.to_string(float_format=lambda v: f"{v:+.3f}"))
        print(f"{round_name} rule chosen: {chosen}")


if __name__ == "__main__":
    main()
