"""Choosing ``M^T``'s training recipe on forward-chaining folds over the training flights.

The rule is in docs/state.md, "M^T chosen on folds over all 181 training flights". It was
written before it was run. The training flights are cut by start time into contiguous blocks.
Fold k trains on blocks 1..k and validates on block k+1. A candidate's score is its mean
validation AUC over the scored epochs, over folds and seeds. The highest score wins, and ties
go to the earlier candidate. No test flight is read here.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Iterable, Mapping, Sequence

import numpy as np
import torch

from .data import Shapes, StateDataError
from .model import StateConfig

__all__ = ["CANDIDATES", "FIRST_SCORED_EPOCH", "N_BLOCKS", "choose_recipe", "fold_auc_curves", "forward_folds",
           "recipe_scores", "select_recipe", "time_blocks"]

#: The four candidates of docs/state.md, in the order ties are broken: configuration changes
#: from the preset.
CANDIDATES: dict[str, dict] = {
    "base": {"threat_augment": False, "threat_dropout": 0.0, "threat_weight_decay": 0.0, "threat_lr": 1e-3},
    "aug": {"threat_augment": True, "threat_shift": 8, "threat_dropout": 0.0, "threat_weight_decay": 0.0,
            "threat_lr": 1e-3},
    "aug+reg": {"threat_augment": True, "threat_shift": 8, "threat_dropout": 0.5, "threat_weight_decay": 0.1,
                "threat_lr": 1e-3},
    "aug+reg slow": {"threat_augment": True, "threat_shift": 8, "threat_dropout": 0.5, "threat_weight_decay": 0.1,
                     "threat_lr": 3e-4},
}
#: 4 blocks give 3 folds. With 5 blocks one validation block of the 181 flights would hold a
#: single threatening flight.
N_BLOCKS = 4
#: The score averages the epochs from this one on (1-based). The earlier epochs are barely trained.
FIRST_SCORED_EPOCH = 11


def time_blocks(shapes: Shapes, rows: np.ndarray, n_blocks: int = N_BLOCKS) -> list[np.ndarray]:
    """``rows`` sorted by start time (stable, as ``validation_split`` sorts; flights without a
    time sort last), cut into ``n_blocks`` contiguous blocks of near-equal size."""
    rows = np.asarray(rows)
    if not 2 <= n_blocks <= len(rows):
        raise StateDataError(f"cannot cut {len(rows)} flights into {n_blocks} blocks (need 2..{len(rows)})")
    order = rows[np.argsort(shapes.t_start[rows], kind="stable")]
    return [np.asarray(b) for b in np.array_split(order, n_blocks)]


def forward_folds(shapes: Shapes, rows: np.ndarray, n_blocks: int = N_BLOCKS) -> list[tuple[np.ndarray, np.ndarray]]:
    """(training rows, validation rows) of each forward-chaining fold: blocks 1..k train and
    block k+1 validates, for k = 1 .. n_blocks - 1. Both sets are sorted. A validation block
    without both classes is refused, because its AUC would not exist."""
    blocks = time_blocks(shapes, rows, n_blocks)
    folds = []
    for k in range(1, n_blocks):
        val = blocks[k]
        classes = set(np.unique(shapes.label[val]).tolist())
        if not {0, 1} <= classes:
            raise StateDataError(f"validation block {k + 1} of {n_blocks} ({len(val)} flights) lacks a class "
                                 f"(it holds {sorted(classes)}); use fewer blocks")
        folds.append((np.sort(np.concatenate(blocks[:k])), np.sort(val)))
    return folds


def fold_auc_curves(cfg: StateConfig, ctx, folds: Sequence[tuple[np.ndarray, np.ndarray]],
                    seeds: Iterable[int] = (0, 1), progress: bool = False) -> np.ndarray:
    """Validation AUC per epoch, shape (seeds, folds, cfg.threat_epochs), of ``M^T`` trained
    with ``cfg``'s recipe on each fold's training rows. Every epoch runs (patience 0). It is
    seeded as a real run is: ``build`` seeds torch, then one generator is seeded with the seed."""
    from tqdm import tqdm

    from .train import _train_threat, build

    seeds = list(seeds)
    out = np.full((len(seeds), len(folds), cfg.threat_epochs), np.nan)
    jobs = [(i, j) for i in range(len(seeds)) for j in range(len(folds))]
    for i, j in tqdm(jobs, desc="M^T folds", unit="fold", disable=not progress):
        run_cfg = replace(cfg, seed=seeds[i], threat_patience=0)
        fit, val = folds[j]
        fold_ctx = replace(ctx, shapes=replace(ctx.shapes, train=fit))
        t = build(run_cfg)
        record = _train_threat(t, fold_ctx, torch.Generator().manual_seed(run_cfg.seed), val)
        out[i, j, :len(record["threat_val_auc"])] = record["threat_val_auc"]
    return out


def recipe_scores(curves: Mapping[str, np.ndarray], first_epoch: int = FIRST_SCORED_EPOCH) -> dict[str, float]:
    """Each candidate's score: its mean AUC over epochs ``first_epoch``.. of every seed and fold.
    Each fold has equal weight, since every curve has the same number of epochs."""
    return {name: float(np.mean(np.asarray(c)[..., first_epoch - 1:])) for name, c in curves.items()}


def choose_recipe(scores: Mapping[str, float]) -> str:
    """The highest score; among equal scores, the earliest candidate. A NaN score never wins."""
    best, best_score = None, -np.inf
    for name, score in scores.items():
        if np.isfinite(score) and score > best_score:
            best, best_score = name, score
    if best is None:
        raise StateDataError("no candidate has a finite score")
    return best


def select_recipe(cfg: StateConfig, ctx, candidates: Mapping[str, dict] = CANDIDATES, *,
                  seeds: Iterable[int] = (0, 1), n_blocks: int = N_BLOCKS,
                  first_epoch: int = FIRST_SCORED_EPOCH, progress: bool = False) -> dict:
    """The rule run end to end on ``ctx.shapes.train``. It returns the curves, the scores and
    the choice."""
    folds = forward_folds(ctx.shapes, ctx.shapes.train, n_blocks)
    curves = {name: fold_auc_curves(replace(cfg, **changes), ctx, folds, seeds, progress)
              for name, changes in candidates.items()}
    scores = recipe_scores(curves, first_epoch)
    return {"folds": folds, "curves": curves, "scores": scores, "choice": choose_recipe(scores)}
