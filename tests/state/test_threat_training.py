"""M^T's pre-training (docs/state.md, "M^T that generalises"): the augmentation keeps each pair's
path, place on its map and order (so its label); the kept M^T is the best validation epoch; seeded."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from state import model, train

SIDE = 16  # small images: the augmentation does not depend on the grid size


def _pairs(seed: int, n: int):
    """n sparse projections (distinct pixel counts, so a reordering would show) and random maps."""
    rng = np.random.default_rng(seed)
    tau = np.zeros((n, 1, SIDE, SIDE), np.float32)
    for i in range(n):
        r0, c0 = rng.integers(0, SIDE - 4, 2)
        box = np.zeros((4, 4), bool)
        box.flat[rng.choice(16, i + 1, replace=False)] = True
        tau[i, 0, r0:r0 + 4, c0:c0 + 4] = box
    return torch.from_numpy(tau), torch.from_numpy(rng.random((n, 3, SIDE, SIDE)).astype(np.float32))


def _extent(img: np.ndarray) -> tuple[int, int]:
    r, c = np.nonzero(img)
    return tuple(sorted((int(np.ptp(r)), int(np.ptp(c)))))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12), st.integers(0, 20))
def test_the_augmentation_keeps_each_pairs_path_its_place_on_the_map_and_its_order(seed, n, max_shift):
    tau, f = _pairs(seed, n)
    a_tau, a_f = train.augment_pairs(tau, f, torch.Generator().manual_seed(seed), max_shift)
    assert a_tau.shape == tau.shape and a_f.shape == f.shape
    for i in range(n):
        # the pixel count (i + 1: also the pair's position, so the label rows stay aligned)
        assert int(a_tau[i].sum()) == int(tau[i].sum()) == i + 1
        # no pixel wrapped round the grid: the path's extent is a rotation of the original's
        assert _extent(a_tau[i, 0].numpy()) == _extent(tau[i, 0].numpy())
        # the map moved with the path: the map values under the path are the same, channel by channel
        under = (tau[i] * f[i]).sum(dim=(1, 2))
        torch.testing.assert_close((a_tau[i] * a_f[i]).sum(dim=(1, 2)), under)
        # and the map is a permutation of itself (rotated, flipped, rolled)
        torch.testing.assert_close(a_f[i].flatten(1).sort(dim=1).values, f[i].flatten(1).sort(dim=1).values)


def _symmetries(img: np.ndarray) -> list[np.ndarray]:
    rotations = [np.rot90(img, k) for k in range(4)]
    return rotations + [np.fliplr(r) for r in rotations]


@pytest.mark.parametrize("max_shift", [0, 3])
def test_the_augmentation_draws_the_eight_symmetries_shifted_at_most_max_shift(max_shift):
    tau = torch.zeros(300, 1, SIDE, SIDE)
    tau[:, 0, 5, 6] = tau[:, 0, 5, 7] = tau[:, 0, 6, 6] = tau[:, 0, 9, 6] = 1  # no symmetry of its own
    a_tau, _ = train.augment_pairs(tau, torch.zeros(300, 1, SIDE, SIDE), torch.Generator().manual_seed(0), max_shift)
    allowed = {(dy, dx) for dy in range(-max_shift, max_shift + 1) for dx in range(-max_shift, max_shift + 1)}
    seen_symmetries, seen_shifts = set(), set()
    for img in a_tau[:, 0].numpy():
        hits = [(k, s) for k, sym in enumerate(_symmetries(tau[0, 0].numpy())) for s in allowed
                if np.array_equal(np.roll(sym, s, axis=(0, 1)), img)]
        assert hits, "every output is a symmetry of the input shifted by at most max_shift"
        seen_symmetries.add(hits[0][0])
        seen_shifts.add(hits[0][1])
    assert seen_symmetries == set(range(8)) and seen_shifts == allowed


def test_the_augmentation_is_seeded():
    tau, f = _pairs(1, 8)
    a = train.augment_pairs(tau, f, torch.Generator().manual_seed(7), 8)
    b = train.augment_pairs(tau, f, torch.Generator().manual_seed(7), 8)
    c = train.augment_pairs(tau, f, torch.Generator().manual_seed(8), 8)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not all(torch.equal(x, y) for x, y in zip(a, c))


@pytest.fixture(scope="module")
def ctx():
    return train.load_context(model.preset("test"))


@pytest.fixture(scope="module")
def split(ctx):
    fit, val = train.validation_split(ctx.shapes, 0.2)
    return replace(ctx, shapes=replace(ctx.shapes, train=fit)), val


#: Every regularisation of M^T's training on, at the test preset's size.
REGULARISED = dict(threat_epochs=3, threat_augment=True, threat_dropout=0.5, threat_weight_decay=0.1)


def test_m_t_training_is_seeded(split):
    fit_ctx, val = split
    runs = []
    for _ in range(2):
        t = train.build(model.preset("test", **REGULARISED))
        record = train._train_threat(t, fit_ctx, torch.Generator().manual_seed(0), val)
        runs.append((record, t.threat.state_dict()))
    assert runs[0][0] == runs[1][0]
    for k, v in runs[0][1].items():
        assert torch.equal(v, runs[1][1][k])


def test_the_kept_m_t_is_the_best_validation_epoch_the_earliest_among_equals(split, monkeypatch):
    fit_ctx, val = split
    scripted = iter([0.6, 0.8, 0.7, 0.8, 0.5, 0.9])  # best 0.8 at epoch 2 (epoch 4 only equals it)
    weights = []
    real_epoch = train._threat_epoch

    def recorded(t, *a):
        loss = real_epoch(t, *a)
        weights.append({k: v.detach().clone() for k, v in t.threat.state_dict().items()})
        return loss

    monkeypatch.setattr(train, "_threat_epoch", recorded)
    monkeypatch.setattr(train, "threat_auc", lambda *a: next(scripted))
    t = train.build(model.preset("test", **{**REGULARISED, "threat_epochs": 6, "threat_patience": 2}))
    record = train._train_threat(t, fit_ctx, torch.Generator().manual_seed(0), val)
    # patience 2: epochs 3 and 4 do not beat epoch 2, so it stops after epoch 4 (0.9 never seen)
    assert record["threat_val_auc"] == [0.6, 0.8, 0.7, 0.8] and record["threat_best_epoch"] == 2
    assert len(record["threat"]) == len(weights) == 4
    for k, v in t.threat.state_dict().items():
        torch.testing.assert_close(v, weights[1][k])
    assert any(not torch.equal(v, weights[3][k]) for k, v in t.threat.state_dict().items())


def test_without_validation_flights_the_last_m_t_epoch_is_kept(split):
    fit_ctx, _ = split
    t = train.build(model.preset("test", threat_epochs=2))
    record = train._train_threat(t, fit_ctx, torch.Generator().manual_seed(0), np.zeros(0, int))
    assert record["threat_best_epoch"] == 2 and record["threat_val_auc"] == []


def test_a_run_keeps_and_records_the_best_validation_m_t(ctx, tmp_path):
    cfg = model.preset("test", threat_epochs=3, gan_epochs=1, patience=0)
    train.train(cfg, tmp_path, ctx=ctx)
    history = json.loads((tmp_path / "history.json").read_text())
    aucs = history["threat_val_auc"]
    assert len(aucs) == 3 and history["threat_best_epoch"] == int(np.argmax(aucs)) + 1
    # model.pt's M^T, rescored from its file on the validation flights, has the kept epoch's AUC
    _, val = train.validation_split(ctx.shapes, cfg.val_fraction)
    assert train.threat_auc(train.load_trained(tmp_path), ctx, val) == pytest.approx(max(aucs), abs=1e-12)


def test_kept_last_the_m_t_is_the_last_epoch_its_validation_aucs_recorded(split, monkeypatch):
    fit_ctx, val = split
    monkeypatch.setattr(train, "threat_auc", lambda *a: iter_aucs.pop(0))
    iter_aucs = [0.9, 0.5, 0.6]  # the best epoch (1) is not the one kept
    t = train.build(model.preset("test", threat_epochs=3, threat_keep="last", threat_patience=1))
    record = train._train_threat(t, fit_ctx, torch.Generator().manual_seed(0), val)
    # patience counts from the best epoch, which "last" does not track: all 3 epochs run
    assert record["threat_val_auc"] == [0.9, 0.5, 0.6] and record["threat_best_epoch"] == 3
    again = train.build(model.preset("test", threat_epochs=3, threat_keep="last"))
    train._train_threat(again, fit_ctx, torch.Generator().manual_seed(0), np.zeros(0, int))
    for k, v in t.threat.state_dict().items():  # the same weights as a run without validation flights
        assert torch.equal(v, again.threat.state_dict()[k])


def test_threat_keep_is_checked_and_a_config_saved_before_it_reads_as_best():
    with pytest.raises(ValueError, match="threat_keep must be one of best, last"):
        model.StateConfig(threat_keep="first")
    old = model.preset("default").to_dict()
    del old["threat_keep"]
    assert model.StateConfig.from_dict(old).threat_keep == "best"
