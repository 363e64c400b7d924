"""Does STATE's synthesis help DEWS? DEWS's late fusion trained on the real Hague flights'
chronological training part (the earliest 75 %), then on the same rows plus ``2 --n`` synthetic
flights drawn by a trained STATE, both evaluated on the real hold-out (the latest 25 %, never
seen by STATE's training either: STATE trains on the same chronological split). F1 (at the
fusion's tuned threshold) and PR-AUC with stratified bootstrap 95 % intervals
(``dews.evaluate.bootstrap_intervals``), one row per way of mixing, and the paired differences.

    python benchmarks/state_augment.py --model runs/state-default        # 200 synthetic flights, DEWS's suite
    python benchmarks/state_augment.py --model RUN --mix appended,train-folds --context nan,real-class
    python benchmarks/state_augment.py --quick      # CI size: untrained test-preset nets, 20 flights

How the synthetic rows join (every combination of the comma lists is run, the real fit once):

- ``--mix``: ``appended`` after the real rows (DEWS's inner chronological folds then score them
  and its threshold is tuned mostly on them), or ``train-folds`` (default): in every member's
  training part only, weights and threshold chosen on the real rows (``state.adapters.MIXES``).
- ``--context``: ``nan`` (a synthetic flight has no past: history NaN; its drone model is
  unknown: capability columns at DEWS's fill value), or ``real-class`` (default): those columns
  from a real training flight of the same class (``state.adapters.with_real_context``).
- ``--balance``: ``equal`` (``--n`` flights of each class) or ``real`` (default: ``2 --n``
  flights with the real training rows' share of threatening ones).

Every variant is paired with the real-only fit on the same bootstrap resamples (one seed).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from dews.city import builtin_city, synthetic_city  # noqa: E402
from dews.evaluate import bootstrap_intervals  # noqa: E402
from dews.models import MODEL_NAMES  # noqa: E402
from state.adapters import MIXES, fit_real_classifier, flight_features, real_table, with_real_context  # noqa: E402
from state.data import StateDataError  # noqa: E402
from state.generate import generate  # noqa: E402
from state.geo import city_region  # noqa: E402
from state.model import preset  # noqa: E402
from state.train import build, load_trained, train  # noqa: E402

QUICK_MODELS = ("logistic_regression", "random_forest")
CONTEXTS = ("nan", "real-class")
BALANCES = ("equal", "real")


def _timed(fn):
    t0 = time.process_time()
    value = fn()
    return value, time.process_time() - t0


def _synthetic(trained, city, counts: dict[int, int], seed: int, columns) -> dict[int, np.ndarray]:
    """DEWS feature rows of ``counts[theta]`` generated flights per class."""
    region = city_region(city)
    return {theta: flight_features([g.trajectory for g in generate(trained, city, region, theta, n, seed + theta)],
                                   city, columns) for theta, n in counts.items()}


def _class_counts(balance: str, n: int, positive_share: float) -> dict[int, int]:
    if balance == "equal":
        return {1: n, 0: n}
    positives = int(round(2 * n * positive_share))
    return {1: positives, 0: 2 * n - positives}


def _rows(features: dict[int, np.ndarray], counts: dict[int, int], context: str, table, seed: int):
    X = np.vstack([features[1][:counts[1]], features[0][:counts[0]]])
    y = np.r_[np.ones(counts[1], int), np.zeros(counts[0], int)]
    if context == "real-class":
        X = with_real_context(X, y, table, np.random.default_rng(seed))
    return X, y


def _choices(ap: argparse.ArgumentParser, text: str, allowed: tuple[str, ...], flag: str) -> list[str]:
    """The comma list ``text`` of ``flag``; anything outside ``allowed`` is argparse's exit 2."""
    picked = [c for c in text.split(",") if c]
    if not picked or set(picked) - set(allowed):
        ap.error(f"{flag} takes a comma list of {', '.join(allowed)}; got {text!r}")
    return picked


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, help="a run folder of guardian state train (default: train the test preset)")
    ap.add_argument("--n", type=int, default=100, help="synthetic flights: 2 n in all (default 100)")
    ap.add_argument("--mix", default="train-folds", help=f"comma list of {', '.join(MIXES)}")
    ap.add_argument("--context", default="real-class", help=f"comma list of {', '.join(CONTEXTS)}")
    ap.add_argument("--balance", default="real", help=f"comma list of {', '.join(BALANCES)}")
    ap.add_argument("--city", choices=("builtin", "synthetic"), default="builtin")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true",
                    help="CI size: untrained test-preset networks, 20 flights, two DEWS models")
    args = ap.parse_args(argv)
    variants = list(itertools.product(_choices(ap, args.mix, MIXES, "--mix"),
                                      _choices(ap, args.context, CONTEXTS, "--context"),
                                      _choices(ap, args.balance, BALANCES, "--balance")))
    if not 1 <= args.n <= 100000:
        ap.error("--n must be in 1..100000")
    torch.set_num_threads(1)
    n, models, n_boot = (10, QUICK_MODELS, 200) if args.quick else (args.n, MODEL_NAMES, 1000)
    times = {}
    if args.model is None and args.quick:
        trained = build(preset("test", seed=args.seed))  # untrained: CI checks the pipeline, not the gain
    elif args.model is None:
        trained, times["train STATE (test preset)"] = _timed(
            lambda: train(preset("test", seed=args.seed), Path(tempfile.mkdtemp(prefix="state-augment-"))))
    else:
        try:
            trained = load_trained(args.model)
        except StateDataError as exc:
            ap.error(str(exc))
    city = builtin_city() if args.city == "builtin" else synthetic_city(args.seed)
    table = real_table()
    counts = {b: _class_counts(b, n, float(table.y_train.mean())) for b in {v[2] for v in variants}}
    need = {theta: max(c[theta] for c in counts.values()) for theta in (1, 0)}
    features, times[f"generate + DEWS features, {sum(need.values())} flights"] = _timed(
        lambda: _synthetic(trained, city, need, args.seed, table.columns))
    fitted = {}
    fitted["real"], times["fit DEWS on real"] = _timed(
        lambda: fit_real_classifier(table, models=models, seed=args.seed))
    sizes = [(len(table.y_train), int(table.y_train.sum()))]
    for mix, context, balance in variants:
        name = f"+ synthetic ({mix}, {context}, {balance})"
        extra = _rows(features, counts[balance], context, table, args.seed)
        fitted[name], times[f"fit DEWS {name}"] = _timed(
            lambda: fit_real_classifier(table, models=models, seed=args.seed, extra=extra, mix=mix))
        sizes.append((len(table.y_train) + len(extra[1]), int(table.y_train.sum() + extra[1].sum())))
    names = list(fitted)
    S = np.column_stack([fitted[k].probability(table.X_test) for k in names])
    P = np.column_stack([fitted[k].predict(table.X_test) for k in names])
    y = table.y_test
    intervals, paired = {}, {}
    for j, name in enumerate(names[1:], start=1):
        # two columns, the variant last: bootstrap_intervals pairs its last column with the other
        iv, compare = bootstrap_intervals(y, S[:, [0, j]], P[:, [0, j]], ["real", name], n_boot=n_boot,
                                          random_state=args.seed)
        intervals.update({"real": iv.loc["real"], name: iv.loc[name]})
        paired[name] = compare.iloc[0] if len(compare) else None
    print(f"STATE preset {trained.cfg.preset} over {city.name}; DEWS suite {', '.join(models)}; "
          f"real hold-out {len(y)} flights ({int(y.sum())} threatening); {n_boot} bootstrap resamples; "
          f"seed {args.seed}")
    _print_rows(names, sizes, y, S, P, intervals)
    print("\n| paired: variant - real | F1 [95 %] | PR-AUC [95 %] |\n|---|---|---|")
    for name, c in paired.items():
        if c is not None:
            print(f"| {name} | {c.f1_diff:+.3f} [{c.f1_diff_lo:+.3f}, {c.f1_diff_hi:+.3f}] | "
                  f"{c.pr_auc_diff:+.3f} [{c.pr_auc_diff_lo:+.3f}, {c.pr_auc_diff_hi:+.3f}] |")
    print("\n| step | CPU s |\n|---|---|")
    for what, sec in times.items():
        print(f"| {what} | {sec:.1f} |")
    return 0


def _print_rows(names, sizes, y, S, P, intervals) -> None:
    from sklearn.metrics import average_precision_score, f1_score

    print("| training data | rows (threatening) | F1 [95 %] | PR-AUC [95 %] |")
    print("|---|---|---|---|")
    for j, (name, (rows, pos)) in enumerate(zip(names, sizes)):
        iv = intervals[name]
        f1, ap = f1_score(y, P[:, j], zero_division=0), average_precision_score(y, S[:, j])
        print(f"| {name} | {rows} ({pos}) | {f1:.3f} [{iv.f1_lo:.3f}, {iv.f1_hi:.3f}] | "
              f"{ap:.3f} [{iv.pr_auc_lo:.3f}, {iv.pr_auc_hi:.3f}] |")


if __name__ == "__main__":
    sys.exit(main())
