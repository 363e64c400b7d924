"""DEWS on simulated flights, over several fresh seeds: HTP at 30 s and the ablation by category.

One simulated data set is a noisy measurement: with ~85 test positives one hit moves F1 by
~0.006 and the seed-to-seed spread of the fusion's F1 is ~0.02-0.03. So this benchmark runs
the simulated protocol of ``docs/dews.md`` (``simulate_flights(1200, city=synthetic_city(0),
seed=S)``, features of ``tr(tau, 30 s)``, chronological hold-out: earliest 900 flights train,
last 300 test, all 11 models, late fusion) on each seed and reports every seed and the mean.

The rule, fixed before the default seeds were first run (2026-12-13): the headline is the
**mean over seeds 20-24** (never used before, neither in development nor in earlier reports)
of the fusion's hold-out HTP F1 at 30 s, the target being >= 0.80; a category "ranks first in
the ablation" when removing it costs the largest mean drop in F1 (the mean drop in PR-AUC is
reported beside it). That run gave a mean F1 of 0.781 and put no-fly first (docs/dews.md).

The second rule, fixed before its seeds were first run (2026-12-13): on the six development
data sets (synthetic cities 1-6, flight seeds 101-106, never reported) the fusion's hold-out F1
at 30 s was 0.785 on average with the fixed threshold 0.5 against 0.759 with the inner-F1
threshold (0.5 better on 5 of 6), so the second headline is the mean over the fresh seeds
30-34 with ``--fusion-threshold 0.5``, by the same two criteria.

    python benchmarks/dews_simulated.py --jobs 2         # seeds 20-24, 1200 flights (~7 min on 2 cores)
    python benchmarks/dews_simulated.py --jobs 2 --seeds 30,31,32,33,34 --fusion-threshold 0.5
    python benchmarks/dews_simulated.py --seeds 0,7 --jobs 2
    python benchmarks/dews_simulated.py --quick          # CI size: seed 3, 240 flights, 3 models
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dews.city import synthetic_city  # noqa: E402
from dews.cli import _fusion_threshold, _UserError  # noqa: E402
from dews.config import CONFIG  # noqa: E402
from dews.data import as_feature_matrix, feature_columns, labels  # noqa: E402
from dews.evaluate import ablation  # noqa: E402
from dews.features import extract_table  # noqa: E402
from dews.models import MODEL_NAMES  # noqa: E402
from dews.simulate import simulate_flights  # noqa: E402

HTP = CONFIG.threat_levels["HTP"]


def run_seed(seed: int, n: int, window: float, names: tuple[str, ...], threshold: str | float = "f1") -> dict:
    """The ablation table of one seed (its ``all`` row is the plain hold-out)."""
    import torch

    torch.set_num_threads(1)
    start = time.perf_counter()
    city = synthetic_city(0)
    sim = simulate_flights(n, city=city, seed=seed)
    df = extract_table(sim.trajectories, city, scores=sim.scores, window=window)
    columns = feature_columns(df, exclude=["threat_score"])
    table = ablation(as_feature_matrix(df, columns), labels(sim.scores, HTP), columns, list(names),
                     fusion_params={"threshold": threshold})
    return {"seed": seed, "table": table, "seconds": time.perf_counter() - start}


def _mean_sd(values: list[float], digits: int = 3) -> str:
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.fmean(values):.{digits}f} ({sd:.{digits}f})"


def report(results: list[dict]) -> str:
    seeds = [r["seed"] for r in results]
    alls = [r["table"].loc["all"] for r in results]
    lines = ["| seed | " + " | ".join(map(str, seeds)) + " | mean (sd) |",
             "| --- |" + " --- |" * (len(seeds) + 1)]
    for key, label in [("f1", "fusion F1"), ("precision", "precision"), ("recall", "recall"),
                       ("pr_auc", "fusion PR-AUC"), ("n_pos", "test positives")]:
        vals = [float(a[key]) for a in alls]
        digits = 0 if key == "n_pos" else 3
        lines.append(f"| {label} | " + " | ".join(f"{v:.{digits}f}" for v in vals) + f" | {_mean_sd(vals, digits or 1)} |")
    cats = [c for c in results[0]["table"].index if c != "all"]
    drops = {c: ([float(r["table"].loc[c, "f1"] - r["table"].loc["all", "f1"]) for r in results],
                 [float(r["table"].loc[c, "pr_auc"] - r["table"].loc["all", "pr_auc"]) for r in results])
             for c in cats}
    order = sorted(cats, key=lambda c: statistics.fmean(drops[c][0]))
    lines += ["", "Ablation (change when the category is removed; most harmful first):", "",
              "| removed | mean change in F1 (sd) | mean change in PR-AUC (sd) | F1 change per seed |",
              "| --- | --- | --- | --- |"]
    for c in order:
        f1s, aps = drops[c]
        lines.append(f"| {c} | {_mean_sd(f1s)} | {_mean_sd(aps)} | " + ", ".join(f"{v:+.3f}" for v in f1s) + " |")
    mean_f1 = statistics.fmean(float(a["f1"]) for a in alls)
    verdict = "met" if mean_f1 >= 0.80 else "not met"
    lines += ["", (f"mean fusion F1 at the window: {mean_f1:.3f} (target >= 0.80: {verdict}); "
                   f"first in the ablation by mean F1 drop: {order[0].lstrip('-')}"),
              "seconds per seed: " + ", ".join(f"{r['seconds']:.0f}" for r in results)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="20,21,22,23,24", help="comma-separated flight seeds")
    parser.add_argument("--n", type=int, default=1200, help="flights per seed")
    parser.add_argument("--window", type=float, default=30.0, help="observation window (s)")
    parser.add_argument("--fusion-threshold", default="f1",
                        help="the fusion's decision threshold: f1 (tuned on inner folds) or a number in (0, 1)")
    parser.add_argument("--jobs", type=int, default=1, help="seeds run in parallel processes")
    parser.add_argument("--quick", action="store_true", help="CI size: seed 3 (not a reported seed), 240 flights, 3 models")
    args = parser.parse_args(argv)
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
    try:  # the same rule as `guardian dews evaluate --fusion-threshold`
        threshold = _fusion_threshold(args.fusion_threshold)
    except _UserError as exc:
        parser.error(str(exc))
    if not seeds or args.n < 40 or args.window <= 0 or args.jobs < 1:
        parser.error("need at least one seed, --n >= 40, --window > 0 and --jobs >= 1")
    names = tuple(MODEL_NAMES)
    if args.quick:
        seeds, args.n, names = [3], 240, ("logistic_regression", "naive_bayes", "decision_tree")
    print(f"HTP (score >= {HTP}) at {args.window:g} s, {args.n} flights per seed over synthetic_city(0), "
          f"seeds {', '.join(map(str, seeds))}, {len(names)} models, fusion threshold {threshold}", flush=True)
    with ProcessPoolExecutor(max_workers=min(args.jobs, len(seeds))) as pool:
        futures = [pool.submit(run_seed, seed, args.n, args.window, names, threshold) for seed in seeds]
        for done in as_completed(futures):  # progress on stderr: a seed takes minutes
            r = done.result()
            print(f"... seed {r['seed']}: fusion F1 {r['table'].loc['all', 'f1']:.3f} ({r['seconds']:.0f} s)",
                  file=sys.stderr, flush=True)
        results = [f.result() for f in futures]
    print(report(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
