"""STATE's adapters to DEWS and to the airspace norms (issue item 8), through dews's public
functions only (docs/architecture.md):

- :func:`fit_real_classifier`: DEWS's late fusion (``dews.evaluate.fit_fusion``) trained on the
  real Hague table's chronological training part (the earliest 75 %, threatening iff
  ``threat_score >= 7``, as STATE's labels).
- :func:`dews_scores`: a generated flight's DEWS features (``dews.features.extract_table``, no
  history: a synthetic flight has no past) scored by that classifier; "looks threatening" is
  the fusion's own decision at its tuned threshold.
- :func:`airspace_violations`: which rules of ``norms/airspace.norms`` each flight breaks, by
  the adapter DEWS already has for its norm features (``dews.features.norm.norm_features``: one
  engine solve per flight, every waypoint an agent).
- :func:`score_generated`: both of the above on ``n`` generated flights per class, shares with
  Wilson 95 % intervals (``guardian state score``).
- :func:`load_saved_classifier`: a fitted DEWS model file (``guardian dews fit``, read by
  ``dews.persist.load_model``) instead of refitting the fusion on every ``score`` (~20 s).
- :func:`with_real_context`: a synthetic flight's context features (capability: its drone model
  is unknown; history: it has no past) taken from a real training flight of its class, so that
  they neither mark the row as synthetic nor sit at one constant (``benchmarks/state_augment.py``).
- :class:`WithExtraRows`: a DEWS member that adds the synthetic rows to whatever it is fitted on,
  so that in DEWS's inner chronological folds they are training rows only and the fusion's
  weights and threshold are chosen on real rows alone.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import ConvergenceWarning

from .data import THREAT_SCORE, StateDataError

__all__ = ["AIRSPACE_RULES", "CONTEXT_COLUMNS", "MIXES", "DewsClassifier", "RealTable", "WithExtraRows",
           "airspace_violations", "dews_scores", "fit_real_classifier", "flight_features", "load_saved_classifier",
           "markdown", "real_table", "score_generated", "share_interval", "with_real_context"]

#: The rules of ``norms/airspace.norms`` (as DEWS's norm features name them), then "any".
AIRSPACE_RULES = ("nofly", "altitude", "crowd", "site", "speed", "any")
Z95 = 1.959963984540054
#: How synthetic rows join DEWS's training rows: ``appended`` after the real ones (DEWS's inner
#: chronological folds then score them too, and its threshold is tuned mostly on them), or
#: ``train-folds``: added to every member's training part only (:class:`WithExtraRows`).
MIXES = ("appended", "train-folds")


def _context_columns() -> tuple[str, ...]:
    from dews.data import CAPABILITY_COLUMNS
    from dews.features import history

    return tuple(CAPABILITY_COLUMNS) + tuple(history.COLUMNS)


#: DEWS's columns that describe a flight's context, not its trajectory: the drone model's
#: capabilities and the flight's history (similarity to, and threat of, earlier flights).
CONTEXT_COLUMNS = _context_columns()


@dataclass(frozen=True)
class RealTable:
    """The real Hague feature table split in time: ``X`` rows in ``t_start`` order, labels ``y``."""

    columns: list[str]
    X_train: np.ndarray
    y_train: np.ndarray
    X_test: np.ndarray
    y_test: np.ndarray


def real_table(train_fraction: float | None = None) -> RealTable:
    """The 241 labelled real flights, earliest ``train_fraction`` (DEWS's 0.75) to train."""
    from dews.config import CONFIG
    from dews.data import as_feature_matrix, feature_columns, labels, load_hague

    df = load_hague()  # sorted by t_start
    columns = feature_columns(df, exclude=["threat_score"])
    X, y = as_feature_matrix(df, columns), labels(df["threat_score"], THREAT_SCORE)
    cut = int(round(len(y) * (CONFIG.train_fraction if train_fraction is None else train_fraction)))
    return RealTable(columns, X[:cut], y[:cut], X[cut:], y[cut:])


@dataclass
class DewsClassifier:
    """A fitted DEWS late fusion, the feature columns it reads and what it calls threatening."""

    fusion: object
    columns: list[str]
    label: str = "threat_score"
    threshold: int = THREAT_SCORE

    def probability(self, X: np.ndarray) -> np.ndarray:
        return self.fusion.predict_proba(X)[:, 1]

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.asarray(self.fusion.predict(X)).astype(int)


def fit_real_classifier(table: RealTable | None = None, *, models: Sequence[str] | None = None, seed: int = 0,
                        extra: tuple[np.ndarray, np.ndarray] | None = None, mix: str = "appended") -> DewsClassifier:
    """DEWS's fusion of ``models`` (default: its whole suite) on the real training rows, plus
    ``extra`` rows ``(X, y)`` (the synthetic flights of the augmentation benchmark) joined as
    ``mix`` says (:data:`MIXES`): ``appended`` after the real rows (later in "time", so DEWS's
    inner folds see them last and score them), or ``train-folds``: in every member's training
    part only, the fusion's weights and threshold chosen on real rows' out-of-fold scores."""
    from dews.config import CONFIG
    from dews.evaluate import fit_fusion
    from dews.fusion import LateFusionClassifier
    from dews.models import MODEL_NAMES, make_suite

    if mix not in MIXES:
        raise ValueError(f"unknown mix {mix!r}; choose from {', '.join(MIXES)}")
    table = real_table() if table is None else table
    X, y, names = table.X_train, table.y_train, tuple(models or MODEL_NAMES)
    if extra is not None and mix == "train-folds":
        # fit_fusion's fusion (same threshold, bags and combine rule), its members wrapped
        suite = [(n, WithExtraRows(est, *extra)) for n, est in make_suite(names, random_state=seed)]
        fusion = LateFusionClassifier(suite, threshold="f1", n_bags=CONFIG.fusion_bags,
                                      combine=CONFIG.fusion_combine, random_state=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return DewsClassifier(fusion.fit(X, y), list(table.columns))
    if extra is not None:
        X, y = np.vstack([X, extra[0]]), np.concatenate([y, extra[1]])
    fusion = fit_fusion(X, y, names, random_state=seed)
    return DewsClassifier(fusion, list(table.columns))


class WithExtraRows(ClassifierMixin, BaseEstimator):
    """``estimator`` fitted on the rows it is given plus ``X_extra`` / ``y_extra``: inside DEWS's
    inner chronological folds the extra (synthetic) rows are training rows of every fold and
    never scored, so the fusion's weights and threshold come from real rows alone."""

    def __init__(self, estimator, X_extra, y_extra):
        self.estimator = estimator
        self.X_extra = X_extra
        self.y_extra = y_extra

    def fit(self, X, y):
        from sklearn.base import clone

        X = np.vstack([np.asarray(X, float), np.asarray(self.X_extra, float)])
        y = np.concatenate([np.asarray(y), np.asarray(self.y_extra)])
        self.estimator_ = clone(self.estimator).fit(X, y)
        self.classes_ = self.estimator_.classes_
        return self

    def predict_proba(self, X):
        return self.estimator_.predict_proba(X)

    def predict(self, X):
        return self.estimator_.predict(X)


def with_real_context(X_synthetic: np.ndarray, y_synthetic: np.ndarray, table: RealTable,
                      rng: np.random.Generator) -> np.ndarray:
    """``X_synthetic`` with its :data:`CONTEXT_COLUMNS` taken, row by row, from a real training
    flight of the same class drawn with replacement (a hot deck): a synthetic flight's drone
    model is unknown (every capability column at one fill value) and it has no past (every
    history column NaN), which marks it as synthetic to DEWS and says nothing of its class;
    the trajectory columns stay STATE's."""
    cols = [j for j, c in enumerate(table.columns) if c in set(CONTEXT_COLUMNS)]
    out = np.array(X_synthetic, float, copy=True)
    for c in np.unique(y_synthetic):
        donors = np.flatnonzero(table.y_train == c)
        if not donors.size:
            raise StateDataError(f"no real training flight of class {int(c)} to take context features from")
        rows = np.flatnonzero(y_synthetic == c)
        out[np.ix_(rows, cols)] = table.X_train[np.ix_(rng.choice(donors, rows.size), cols)]
    return out


def load_saved_classifier(path) -> DewsClassifier:
    """The fusion of a DEWS model file. Refused in words (StateDataError): what
    ``dews.persist.load_model`` refuses (missing, corrupt, another format version, unsafe types)
    and a model reading columns that the real Hague table, and so a generated flight's features,
    does not have."""
    from dews.persist import ModelFileError, load_model

    try:
        saved = load_model(path)
    except ModelFileError as exc:
        raise StateDataError(f"--dews-model: {exc}") from None
    known = set(real_table().columns)
    foreign = [c for c in saved.features if c not in known]
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise StateDataError(f"--dews-model {path}: the model reads {len(foreign)} columns that a flight's DEWS "
                             f"features do not have ({shown}); fit it on the Hague table's features")
    if not hasattr(saved.estimator, "predict_proba"):
        raise StateDataError(f"--dews-model {path}: the model gives no probabilities")
    return DewsClassifier(saved.estimator, list(saved.features), saved.label, int(saved.threshold))


def flight_features(trajectories: Sequence, city, columns: Sequence[str]) -> np.ndarray:
    """DEWS's feature matrix of ``trajectories`` in ``columns``' order; features a synthetic
    flight cannot have (history: it has no past; capabilities of an unknown model) are NaN,
    as ``guardian dews predict --trajectories`` leaves them."""
    from dews.data import as_feature_matrix
    from dews.features import extract_table

    df = extract_table(list(trajectories), city)
    return as_feature_matrix(df.reindex(columns=list(columns)), list(columns))


def dews_scores(classifier: DewsClassifier, trajectories: Sequence, city) -> tuple[np.ndarray, np.ndarray]:
    """(P(threatening), the fusion's 0/1 decision) of each flight."""
    X = flight_features(trajectories, city, classifier.columns)
    return classifier.probability(X), classifier.predict(X)


def airspace_violations(trajectories: Sequence, city, *, progress: bool = False) -> dict[str, np.ndarray]:
    """Per rule of ``norms/airspace.norms`` (and ``any``), whether each flight breaks it at one
    waypoint at least (DEWS's norm adapter: the engine's least status set per flight)."""
    from tqdm import tqdm

    from dews.features.norm import norm_features

    found = {rule: [] for rule in AIRSPACE_RULES}
    for tau in tqdm(trajectories, desc="airspace norms", unit="flight", disable=not progress):
        feats = norm_features(tau, city)
        for rule in AIRSPACE_RULES:
            found[rule].append(bool(feats[f"norm_{rule}_count"] > 0))  # NaN (no point) compares False
    return {rule: np.array(v, bool) for rule, v in found.items()}


def share_interval(k: int, n: int) -> tuple[float, float, float]:
    """The share ``k / n`` and its Wilson score 95 % interval (sound at 0 and n, unlike the
    normal one)."""
    if n <= 0:
        return float("nan"), float("nan"), float("nan")
    p = k / n
    centre = (p + Z95**2 / (2 * n)) / (1 + Z95**2 / n)
    half = Z95 * np.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / (1 + Z95**2 / n)
    # the interval contains p in exact arithmetic; min/max keep it so at k = 0 or n after rounding
    return float(p), float(max(0.0, min(p, centre - half))), float(min(1.0, max(p, centre + half)))


def score_generated(trained, city, region, n: int, seed: int = 0, *, classifier: DewsClassifier | None = None,
                    progress: bool = False) -> list[dict]:
    """For each requested class (high, low): ``n`` generated flights, the share DEWS's real-data
    classifier calls threatening and the share breaking each airspace rule, with intervals."""
    from .generate import generate

    classifier = fit_real_classifier(seed=seed) if classifier is None else classifier
    rows = []
    for theta, name in ((1, "high"), (0, "low")):
        flights = [g.trajectory for g in generate(trained, city, region, theta, n, seed + theta, progress=progress)]
        prob, decided = dews_scores(classifier, flights, city)
        row = {"threat": name, "n": len(flights), "dews mean probability": float(prob.mean())}
        row.update(_shares("dews threatening", int(decided.sum()), len(flights)))
        for rule, hit in airspace_violations(flights, city, progress=progress).items():
            row.update(_shares(f"violates {rule}", int(hit.sum()), len(flights)))
        rows.append(row)
    return rows


def _shares(label: str, k: int, n: int) -> dict:
    share, lo, hi = share_interval(k, n)
    return {label: share, f"{label} lo": lo, f"{label} hi": hi}


def markdown(rows: list[dict]) -> str:
    """The score table: one row per requested class, shares with their 95 % intervals."""
    labels = ["dews threatening", *(f"violates {r}" for r in AIRSPACE_RULES)]
    lines = ["| requested | n | DEWS mean P | " + " | ".join(labels) + " |", "|" + "---|" * (len(labels) + 3)]
    for r in rows:
        cells = [f"{r[k]:.2f} [{r[k + ' lo']:.2f}, {r[k + ' hi']:.2f}]" for k in labels]
        lines.append(f"| {r['threat']} | {r['n']} | {r['dews mean probability']:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
