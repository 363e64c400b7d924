"""Chronological splits that stay usable on rare positives."""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import TimeSeriesSplit

__all__ = ["chrono_splits"]


def chrono_splits(y, n_splits: int, *, min_train_per_class: int = 3) -> list[tuple[np.ndarray, np.ndarray]]:
    """``TimeSeriesSplit`` folds (rows in time order), keeping only the usable ones.

    A fold is usable when its training part holds at least ``min_train_per_class`` rows of
    every class and its test part holds both classes (so PR-AUC and F1 are defined). With rare
    positives the earliest folds often fail this; they are skipped, never filled with later data.
    """
    y = np.asarray(y)
    n = len(y)
    classes = np.unique(y)
    if n_splits < 2 or n < n_splits + 1 or classes.size < 2:
        return []
    folds = []
    for train, test in TimeSeriesSplit(n_splits=n_splits).split(np.zeros((n, 1))):
        ytr, yte = y[train], y[test]
        if all((ytr == c).sum() >= min_train_per_class for c in classes) and np.unique(yte).size == classes.size:
            folds.append((train, test))
    return folds
