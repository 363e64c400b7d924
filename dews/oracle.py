"""How well *can* anything predict the simulated labels? Ceilings that show the simulated
early-prediction targets are achievable and not baked in.

- :func:`annotator_kappa`: linearly weighted Cohen's kappa between two independent simulated
  annotators of the same flights (the real annotation's is 0.772, dissertation section 2.4.1);
  :func:`calibrate_noise` finds the noise level that reproduces it.
- :func:`label_ceiling`: F1 at a threat level of the *noiseless* score (rounded as an annotator
  would) against the noisy labels -- the best any classifier could do even with the whole
  flight and the annotation model itself; and the same score computed on the first ``window``
  seconds only (what the annotation model would say from the prefix).
- :func:`prefix_ceiling`: F1 at ``window`` seconds of a gradient-boosted model trained on many
  more simulated flights (``n_train``) than an experiment has, on the same table features
  (no history), evaluated on independent flights: an estimate of what the features of a 30 s
  prefix can tell with plenty of data. The decision threshold is chosen by cross-validation on
  the training flights only.

``python -m dews.oracle`` prints all of them for development seeds (cities 1-3, flights
101-103 / 201-203), never the reported experiment's seed 0.
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import cohen_kappa_score, f1_score

from .config import threat_threshold
from .simulate import (
    ANNOTATOR_NOISE,
    SimulatedFlights,
    clean_score,
    noisy_score,
    simulate_flights,
)

__all__ = ["annotator_kappa", "calibrate_noise", "label_ceiling", "prefix_ceiling", "report"]


def _clean(sim: SimulatedFlights) -> np.ndarray:
    if sim.clean is not None:
        return np.asarray(sim.clean, float)
    return np.array([clean_score(sim.city, t) for t in sim.trajectories])


def annotator_kappa(clean: np.ndarray, noise: float = ANNOTATOR_NOISE, seed: int = 0) -> float:
    """Linearly weighted kappa of two independent noisy annotations of the same clean scores."""
    rng = np.random.default_rng(seed)
    a, b = noisy_score(clean, rng, noise), noisy_score(clean, rng, noise)
    return float(cohen_kappa_score(a.astype(int), b.astype(int), weights="linear"))


def calibrate_noise(clean: np.ndarray, target: float = 0.772, lo: float = 0.2, hi: float = 3.0,
                    repeats: int = 8) -> float:
    """Noise standard deviation whose mean two-annotator kappa (over ``repeats`` draws) is ``target``."""
    def kappa(s):
        return np.mean([annotator_kappa(clean, s, seed=r) for r in range(repeats)])

    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if kappa(mid) > target else (lo, mid)
    return (lo + hi) / 2


def label_ceiling(sim: SimulatedFlights, level="HTP", window: float | None = 30.0) -> dict[str, float]:
    """F1 against ``sim.scores`` of the rounded noiseless score of the whole flight, and of the
    annotation model applied to the first ``window`` seconds."""
    thr = threat_threshold(level)
    y = sim.scores >= thr
    clean = _clean(sim)
    out = {"positives": int(y.sum()), "n": int(y.size),
           "noiseless_f1": float(f1_score(y, np.clip(np.rint(clean), 1, 10) >= thr))}
    if window is not None:
        pre = np.array([clean_score(sim.city, t.restrict(window)) for t in sim.trajectories])
        out["prefix_score_f1"] = float(f1_score(y, np.clip(np.rint(pre), 1, 10) >= thr))
    return out


def prefix_ceiling(window: float = 30.0, *, level="HTP", n_train: int = 3000, n_test: int = 1500,
                   city_seed: int = 1, seed: int = 101) -> dict[str, float]:
    """F1 / PR-AUC at ``window`` s of a HistGradientBoosting model on ``n_train`` flights, tested
    on ``n_test`` independent flights over the same city (table features, no history)."""
    from sklearn.ensemble import HistGradientBoostingClassifier
    from sklearn.metrics import average_precision_score
    from sklearn.model_selection import cross_val_predict

    from .city import synthetic_city
    from .features import extract_table

    thr = threat_threshold(level)
    city = synthetic_city(city_seed)
    train = simulate_flights(n_train, city=city, seed=seed)
    test = simulate_flights(n_test, city=city, seed=seed + 100)
    cols = None
    mats = []
    for sim in (train, test):
        df = extract_table(sim.trajectories, city, window=window, with_history=False)
        cols = cols or [c for c in df.columns if c not in ("id", "serial", "vehicle_model")]
        mats.append(df[cols].to_numpy(float))
    ytr, yte = (train.scores >= thr).astype(int), (test.scores >= thr).astype(int)
    clf = HistGradientBoostingClassifier(max_iter=300, learning_rate=0.05, random_state=0)
    oof = cross_val_predict(clf, mats[0], ytr, cv=5, method="predict_proba")[:, 1]
    grid = np.linspace(0.05, 0.95, 91)
    cut = grid[int(np.argmax([f1_score(ytr, oof >= g) for g in grid]))]
    p = clf.fit(mats[0], ytr).predict_proba(mats[1])[:, 1]
    return {"f1": float(f1_score(yte, p >= cut)), "pr_auc": float(average_precision_score(yte, p)),
            "test_positives": int(yte.sum()), "n_test": int(n_test), "n_train": int(n_train)}


def report(city_seeds=(1, 2, 3), window: float = 30.0, n: int = 3000) -> str:
    """The ceilings on development seeds, as text."""
    from .city import synthetic_city

    lines = [f"annotator noise {ANNOTATOR_NOISE}"]
    for cs in city_seeds:
        sim = simulate_flights(n, city=synthetic_city(cs), seed=100 + cs)
        clean = _clean(sim)
        lab = label_ceiling(sim, window=window)
        pre = prefix_ceiling(window, city_seed=cs, seed=100 + cs, n_train=n)
        lines.append(
            f"city {cs}: kappa {annotator_kappa(clean):.3f} (noise for 0.772: {calibrate_noise(clean):.2f}); "
            f"HTP positives {lab['positives'] / lab['n']:.1%}; noiseless-score F1 {lab['noiseless_f1']:.3f}; "
            f"annotation model on the first {window:g} s F1 {lab['prefix_score_f1']:.3f}; "
            f"gradient boosting at {window:g} s with {n} training flights F1 {pre['f1']:.3f} "
            f"(PR-AUC {pre['pr_auc']:.3f}, {pre['test_positives']} test positives)")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(report())
