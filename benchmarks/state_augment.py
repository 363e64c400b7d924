"""Does STATE's synthesis help DEWS? DEWS's late fusion trained on the real Hague flights'
chronological training part (the earliest 75 %), then on the same rows plus ``--n`` synthetic
flights of each class drawn by a trained STATE, both evaluated on the real hold-out (the latest
25 %, never seen by STATE's training either: STATE trains on the same chronological split).
F1 (at the fusion's tuned threshold) and PR-AUC with stratified bootstrap 95 % intervals
(``dews.evaluate.bootstrap_intervals``), both rows printed, and the paired difference.

    python benchmarks/state_augment.py --model runs/state-default        # 100 flights per class, DEWS's suite
    python benchmarks/state_augment.py --quick      # CI size: untrained test-preset nets, 10 per class

Synthetic flights have no past (history features NaN) and an unknown drone model (capability
features NaN), as ``guardian dews predict --trajectories`` reads any new flight.
"""

from __future__ import annotations

import argparse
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
from state.adapters import fit_real_classifier, flight_features, real_table  # noqa: E402
from state.generate import generate  # noqa: E402
from state.geo import city_region  # noqa: E402
from state.model import preset  # noqa: E402
from state.train import build, load_trained, train  # noqa: E402

QUICK_MODELS = ("logistic_regression", "random_forest")


def _timed(fn):
    t0 = time.process_time()
    value = fn()
    return value, time.process_time() - t0


def _synthetic(trained, city, n: int, seed: int, columns) -> tuple[np.ndarray, np.ndarray]:
    region = city_region(city)
    flights = [g.trajectory for theta in (1, 0) for g in generate(trained, city, region, theta, n, seed + theta)]
    return flight_features(flights, city, columns), np.r_[np.ones(n, int), np.zeros(n, int)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, help="a run folder of guardian state train (default: train the test preset)")
    ap.add_argument("--n", type=int, default=100, help="synthetic flights per class (default 100)")
    ap.add_argument("--city", choices=("builtin", "synthetic"), default="builtin")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true",
                    help="CI size: untrained test-preset networks, 10 flights per class, two DEWS models")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    n, models, n_boot = (10, QUICK_MODELS, 200) if args.quick else (args.n, MODEL_NAMES, 1000)
    times = {}
    if args.model is None and args.quick:
        trained = build(preset("test", seed=args.seed))  # untrained: CI checks the pipeline, not the gain
    elif args.model is None:
        trained, times["train STATE (test preset)"] = _timed(
            lambda: train(preset("test", seed=args.seed), Path(tempfile.mkdtemp(prefix="state-augment-"))))
    else:
        trained = load_trained(args.model)
    city = builtin_city() if args.city == "builtin" else synthetic_city(args.seed)
    table = real_table()
    (X_syn, y_syn), times[f"generate + DEWS features, {2 * n} flights"] = _timed(
        lambda: _synthetic(trained, city, n, args.seed, table.columns))
    real, times["fit DEWS on real"] = _timed(lambda: fit_real_classifier(table, models=models, seed=args.seed))
    augmented, times["fit DEWS on real + synthetic"] = _timed(
        lambda: fit_real_classifier(table, models=models, seed=args.seed, extra=(X_syn, y_syn)))
    names = ["real", "real + synthetic"]
    S = np.c_[real.probability(table.X_test), augmented.probability(table.X_test)]
    P = np.c_[real.predict(table.X_test), augmented.predict(table.X_test)]
    intervals, compare = bootstrap_intervals(table.y_test, S, P, names, n_boot=n_boot, random_state=args.seed)
    y = table.y_test
    print(f"STATE preset {trained.cfg.preset} over {city.name}; DEWS suite {', '.join(models)}; "
          f"real hold-out {len(y)} flights ({int(y.sum())} threatening); {n_boot} bootstrap resamples; "
          f"seed {args.seed}")
    sizes = [(len(table.y_train), int(table.y_train.sum())), (len(table.y_train) + 2 * n, int(table.y_train.sum()) + n)]
    _print_rows(names, sizes, y, S, P, intervals)
    if len(compare):
        c = compare.iloc[0]
        print(f"\npaired (real + synthetic) - real: F1 {c.f1_diff:+.3f} [{c.f1_diff_lo:+.3f}, {c.f1_diff_hi:+.3f}], "
              f"PR-AUC {c.pr_auc_diff:+.3f} [{c.pr_auc_diff_lo:+.3f}, {c.pr_auc_diff_hi:+.3f}]")
    print("\n| step | CPU s |\n|---|---|")
    for what, sec in times.items():
        print(f"| {what} | {sec:.1f} |")
    return 0


def _print_rows(names, sizes, y, S, P, intervals) -> None:
    from sklearn.metrics import average_precision_score, f1_score

    print("| training data | rows (threatening) | F1 [95 %] | PR-AUC [95 %] |")
    print("|---|---|---|---|")
    for j, (name, (rows, pos)) in enumerate(zip(names, sizes)):
        iv = intervals.loc[name]
        f1, ap = f1_score(y, P[:, j], zero_division=0), average_precision_score(y, S[:, j])
        print(f"| {name} | {rows} ({pos}) | {f1:.3f} [{iv.f1_lo:.3f}, {iv.f1_hi:.3f}] | "
              f"{ap:.3f} [{iv.pr_auc_lo:.3f}, {iv.pr_auc_hi:.3f}] |")


if __name__ == "__main__":
    sys.exit(main())
