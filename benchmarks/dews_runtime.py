"""DEWS runtime: feature extraction, fused prediction and streaming update, against the targets.

The issue's targets: extraction <= 20 ms per 720 s trajectory, prediction with the fusion
<= 10 ms, ``Assessor.update`` <= 1 ms (the current threat probability after each new point).
On simulated flights over ``synthetic_city(0)`` the script measures, side by side in one run:

- extraction of all trajectory features (assets included, no norm features) of 720 s flights,
  at the real tracks' 12.7 s median sampling and at 1 s sampling;
- one fused single-row ``predict_proba`` of the late fusion fitted on the 30 s window of the
  training flights (all 11 models by default), through the compiled path (``dews/_fast.py``)
  and through the plain scikit-learn pipelines;
- ``Assessor.update`` point by point along 720 s flights with that fusion: features only,
  then with the fused probability after every point.

Times are per call, min and median (other jobs on a shared machine only ever add time).

    python benchmarks/dews_runtime.py            # 300 flights, 11 models (~2 min)
    python benchmarks/dews_runtime.py --quick    # CI size: 120 flights, 3 models
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dews.city import synthetic_city  # noqa: E402
from dews.config import CONFIG  # noqa: E402
from dews.data import as_feature_matrix, feature_columns, labels  # noqa: E402
from dews.evaluate import fit_fusion  # noqa: E402
from dews.features import extract, extract_table  # noqa: E402
from dews.models import MODEL_NAMES  # noqa: E402
from dews.persist import SavedModel  # noqa: E402
from dews.simulate import simulate_flights  # noqa: E402
from dews.stream import Assessor  # noqa: E402

HTP = CONFIG.threat_levels["HTP"]


def _ms(times: list[float]) -> tuple[float, float]:
    return 1e3 * min(times), 1e3 * statistics.median(times)


def _timed(fn, args) -> list[float]:
    out = []
    for a in args:
        start = time.perf_counter()
        fn(a)
        out.append(time.perf_counter() - start)
    return out


def long_flights(city, n: int, median_dt: float, seed: int):
    """``n`` simulated flights cut to their first 720 s, keeping those that last >= 700 s."""
    sim = simulate_flights(max(40, 8 * n), city=city, seed=seed, median_dt=median_dt)
    long = [t.restrict(720.0) for t in sim.trajectories if t.t[-1] - t.t[0] >= 700]
    return long[:n]


def extraction_rows(city, n: int) -> list[tuple[str, float, float, str]]:
    rows = []
    for dt in (12.7, 1.0):
        flights = long_flights(city, n, dt, seed=11)
        points = statistics.median(len(t.t) for t in flights)
        lo, med = _ms(_timed(lambda t: extract(t, city), flights))
        rows.append((f"extraction, 720 s flight at {dt:g} s sampling ({points:.0f} points)", lo, med, "<= 20"))
    return rows


def prediction_rows(fusion, X: np.ndarray, repeats: int) -> list[tuple[str, float, float, str]]:
    rows_x = [X[i % len(X)][None, :].copy() for i in range(repeats)]
    used = int((fusion.weights_ != 0).sum())
    fast = fusion._fast
    compiled = _timed(fusion.predict_proba, rows_x)
    fusion._fast = [None] * len(fast)  # the plain scikit-learn pipelines, in the same process
    try:
        plain = _timed(fusion.predict_proba, rows_x)
    finally:
        fusion._fast = fast
    c, p = _ms(compiled), _ms(plain)
    return [(f"fused prediction, one row ({used} models), compiled", *c, "<= 10"),
            (f"fused prediction, one row ({used} models), plain scikit-learn", *p, f"(x{p[1] / c[1]:.1f} the compiled median)")]


def update_rows(saved: SavedModel, city, flights) -> list[tuple[str, float, float, str]]:
    rows = []
    for label, model in (("features only", None), ("with the fused probability", saved)):
        times = []
        for tau in flights:
            a = Assessor(model, city, drone_model=tau.model, channel=tau.channel)
            times += _timed(a.update, list(zip(tau.t, tau.lat, tau.lon, tau.alt)))
        rows.append((f"Assessor.update per point, {label}", *_ms(times), "<= 1"))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flights", type=int, default=300, help="simulated flights to fit the fusion on")
    parser.add_argument("--quick", action="store_true", help="CI size: 120 flights, 3 models, fewer repeats")
    args = parser.parse_args(argv)
    if args.flights < 40:
        parser.error("--flights must be >= 40")
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(1)
    threadpool_limits(1)  # DEWS's matrices are tiny: threaded BLAS only adds overhead
    names = ("logistic_regression", "naive_bayes", "random_forest") if args.quick else MODEL_NAMES
    n_flights, repeats, n_long = (120, 50, 3) if args.quick else (args.flights, 300, 10)
    city = synthetic_city(0)
    sim = simulate_flights(n_flights, city=city, seed=0)
    df = extract_table(sim.trajectories, city, scores=sim.scores, window=30.0)
    columns = feature_columns(df, exclude=["threat_score"])
    X = as_feature_matrix(df, columns)
    cut = round(len(X) * CONFIG.train_fraction)
    fusion = fit_fusion(X[:cut], labels(sim.scores, HTP)[:cut], names)
    saved = SavedModel(fusion, columns, "threat_score", HTP)
    rows = extraction_rows(city, n_long)
    rows += prediction_rows(fusion, X[cut:], repeats)
    rows += update_rows(saved, city, long_flights(city, n_long, 12.7, seed=12))
    print(f"{n_flights} simulated flights (synthetic_city(0), seed 0), fusion of {len(names)} models "
          "fitted on the 30 s window of the earliest 75 %")
    print("| what | min ms | median ms | target ms |")
    print("| --- | --- | --- | --- |")
    for what, lo, med, target in rows:
        print(f"| {what} | {lo:.3f} | {med:.3f} | {target} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
