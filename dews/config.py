"""The one place where DEWS's constants live (dissertation section 2.5.2).

Every threshold, window and split fraction used by the package is read from here; nothing else
hard-codes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

__all__ = ["DewsConfig", "CONFIG", "COMBINE_RULES", "THREAT_LEVELS", "threat_threshold"]

#: How a late fusion may combine its members' probabilities (``LateFusionClassifier(combine=...)``).
COMBINE_RULES = ("sum", "logit", "rank", "stack", "select")


@dataclass(frozen=True)
class DewsConfig:
    """Constants of the DEWS protocols.

    Attributes
    ----------
    threat_levels:
        Name -> minimal threat score of the positive class: LTP ``score >= 3``, MTP ``>= 4``,
        HTP ``>= 8`` (section 2.5.2).
    windows_s:
        Observation windows of the early-prediction experiment, in seconds.
    train_fraction:
        Chronological hold-out: train on the earliest ``train_fraction`` of flights.
    outer_splits, inner_splits:
        ``TimeSeriesSplit`` folds for pooled out-of-fold scores and for the nested choice of
        fusion weights and hyper-parameters (training folds only).
    corr_threshold:
        Pearson correlation above which one of two features is dropped.
    n_bins:
        Histogram bins of the distribution features (``h_b*``, ``sp_b*``, ``nf_b*``, ``av_*_b*``).
    asset_radii_m:
        Radii of the asset-value features ``av_r{h}_*``.
    history_k:
        Number of nearest past flights in the observation-history features.
    fusion_bags:
        Bagged ensemble selection of the late-fusion weights: greedy walks on this many random
        halves of the models, averaged (0: one walk over all models).
    fusion_combine:
        How the late fusion combines its members' probabilities: ``"sum"``, ``"logit"`` or
        ``"rank"``, ``"stack"`` (a logistic regression on the members' inner out-of-fold
        logits) or ``"select"`` (greedy ensemble selection with early stopping); chosen by
        nested chronological evaluation, docs/dews.md.
    fusion_weighting:
        ``"search"`` (the bagged greedy weights) or ``"equal"`` (``1/n`` per member).
    stack_c:
        Inverse L2 strength of the stacking meta-learner (``combine="stack"``).
    select_min_gain:
        ``combine="select"`` adds a member copy only if it raises the inner out-of-fold PR-AUC by
        at least this much (fixed a priori at 0.01, about what moving one of a dozen positives a
        few places changes; pre-registered in docs/dews.md, not tuned).
    seed:
        Default random seed.
    """

    threat_levels: Mapping[str, int] = field(
        default_factory=lambda: MappingProxyType({"LTP": 3, "MTP": 4, "HTP": 8})
    )
    windows_s: tuple[int, ...] = (1, 5, 10, 20, 30, 60, 180, 360, 720)
    train_fraction: float = 0.75
    outer_splits: int = 4
    inner_splits: int = 3
    corr_threshold: float = 0.95
    n_bins: int = 10
    asset_radii_m: tuple[int, ...] = (50, 250, 1000)
    history_k: int = 5
    fusion_bags: int = 25
    fusion_combine: str = "sum"
    fusion_weighting: str = "search"
    stack_c: float = 1.0
    select_min_gain: float = 0.01
    seed: int = 0


CONFIG = DewsConfig()
THREAT_LEVELS: Mapping[str, int] = CONFIG.threat_levels


def threat_threshold(level: str | int) -> int:
    """Return the score threshold of a level name (``"HTP"``) or validate a number (1-10).

    >>> threat_threshold("HTP"), threat_threshold(4)
    (8, 4)
    """
    if isinstance(level, str) and level.upper() in THREAT_LEVELS:
        return THREAT_LEVELS[level.upper()]
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise ValueError(
            f"unknown threat level {level!r}: use one of {', '.join(THREAT_LEVELS)} "
            "or a score between 1 and 10"
        ) from None
    if not (1 <= value <= 10) or value != int(value):
        raise ValueError(f"threat threshold must be an integer score in 1..10, got {level!r}")
    return int(value)
