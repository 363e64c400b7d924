"""The M^T recipe rule (docs/state.md, "M^T chosen on folds over all 181 training flights"):
forward-chaining folds in time order, disjoint, each validation block with both classes; the
choice is the argmax of the written score with ties to the earlier candidate; seeded."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from state import model, select, train
from state.data import Shapes, StateDataError


def _shapes(starts: list[int], labels: list[int]) -> Shapes:
    n = len(starts)
    t = np.array(starts, "datetime64[s]").astype("datetime64[ns]")
    return Shapes(np.arange(n), np.zeros((n, 2, 2), bool), np.array(labels), t, np.arange(n), np.arange(0))


def _check_folds(shapes: Shapes, rows: np.ndarray, n_blocks: int) -> None:
    folds = select.forward_folds(shapes, rows, n_blocks)
    assert len(folds) == n_blocks - 1
    vals = [val for _, val in folds]
    # the validation blocks are disjoint, and with the first block they cover every row once
    first_block = np.setdiff1d(rows, np.concatenate(vals))
    assert sorted(np.concatenate([first_block, *vals]).tolist()) == sorted(np.asarray(rows).tolist())
    for k, (fit, val) in enumerate(folds):
        assert not np.intersect1d(fit, val).size
        # forward-chaining: fold k trains on everything before its validation block, and on
        # nothing later (in start time)
        assert shapes.t_start[fit].max() <= shapes.t_start[val].min()
        assert sorted(fit.tolist()) == sorted(np.concatenate([first_block, *vals[:k]]).tolist())
        assert set(shapes.label[val].tolist()) >= {0, 1}
    sizes = [len(first_block)] + [len(v) for v in vals]
    assert max(sizes) - min(sizes) <= 1


def test_the_real_training_flights_give_three_time_ordered_folds_with_both_classes(shapes):
    _check_folds(shapes, shapes.train, select.N_BLOCKS)
    folds = select.forward_folds(shapes, shapes.train)
    # the numbers docs/state.md's rule states: 46 / 91 / 136 training flights, 5 / 7 / 6 threatening validated
    assert [len(fit) for fit, _ in folds] == [46, 91, 136]
    assert [int(shapes.label[val].sum()) for _, val in folds] == [5, 7, 6]
    # no test flight is in any fold
    assert not np.isin(np.concatenate([np.concatenate(f) for f in folds]), shapes.test).any()


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 6).flatmap(lambda k: st.tuples(
    st.just(k), st.lists(st.tuples(st.integers(0, 50), st.integers(0, 1)), min_size=2 * k, max_size=40))))
def test_folds_are_time_ordered_disjoint_and_refuse_a_block_without_both_classes(case):
    n_blocks, flights = case
    shapes = _shapes([s for s, _ in flights], [c for _, c in flights])
    rows = np.random.default_rng(len(flights)).permutation(len(flights))  # the order given must not matter
    order = rows[np.argsort(shapes.t_start[rows], kind="stable")]
    blocks = np.array_split(order, n_blocks)
    if all({0, 1} <= set(shapes.label[b].tolist()) for b in blocks[1:]):
        _check_folds(shapes, rows, n_blocks)
    else:
        with pytest.raises(StateDataError, match="lacks a class"):
            select.forward_folds(shapes, rows, n_blocks)


def test_too_few_flights_for_the_blocks_is_refused_in_words():
    with pytest.raises(StateDataError, match="cannot cut 3 flights into 4 blocks"):
        select.time_blocks(_shapes([0, 1, 2], [0, 1, 0]), np.arange(3), 4)


@given(st.lists(st.one_of(st.floats(0, 1), st.just(float("nan")), st.sampled_from([0.5, 0.7])), min_size=1,
                max_size=6))
def test_the_choice_is_the_highest_score_the_earliest_among_equals(values):
    scores = {f"c{i}": v for i, v in enumerate(values)}
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        with pytest.raises(StateDataError):
            select.choose_recipe(scores)
        return
    expected = next(i for i, v in enumerate(values) if v == max(finite))
    assert select.choose_recipe(scores) == f"c{expected}"


def test_the_score_is_the_mean_over_the_scored_epochs_of_every_seed_and_fold():
    curves = np.zeros((2, 3, 30))
    curves[..., :10] = 1.0          # epochs 1-10 are not scored
    curves[0, :, 10:] = 0.6
    curves[1, :, 10:] = 0.8
    curves[1, 2, 29] = 0.8 + 20 * 0.3  # one epoch of one fold and seed, weighted 1 / (2 * 3 * 20)
    assert select.recipe_scores({"x": curves})["x"] == pytest.approx(0.7 + 0.3 / 6)
    assert select.recipe_scores({"x": curves}, first_epoch=1)["x"] == pytest.approx(
        (10 * 1.0 * 6 + 20 * 0.6 * 3 + 20 * 0.8 * 3 + 6) / 180)


def test_the_candidates_are_the_four_of_the_rule_in_order():
    assert list(select.CANDIDATES) == ["base", "aug", "aug+reg", "aug+reg slow"]
    for changes in select.CANDIDATES.values():
        model.preset("default", **changes)  # valid configuration changes


def test_fold_curves_are_seeded_and_each_fold_validates_its_own_block(shapes):
    cfg = model.preset("test", threat_epochs=2, threat_augment=True, threat_dropout=0.5)
    ctx = train.load_context(cfg)
    folds = select.forward_folds(shapes, shapes.train)
    small = [(fit[:40], val) for fit, val in folds]  # fewer training flights: seconds
    a = select.fold_auc_curves(cfg, ctx, small, seeds=(0, 1))
    b = select.fold_auc_curves(cfg, ctx, small, seeds=(0, 1))
    assert a.shape == (2, 3, 2) and np.isfinite(a).all()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], a[1])  # the seed changes the run
    # fold 1 of seed 0 is what one M^T trained as train() trains it reports on that block
    t = train.build(replace(cfg, seed=0))
    fit_ctx = replace(ctx, shapes=replace(ctx.shapes, train=small[0][0]))
    record = train._train_threat(t, fit_ctx, torch.Generator().manual_seed(0), small[0][1])
    np.testing.assert_array_equal(a[0, 0], record["threat_val_auc"])
