"""STATE's losses by hand, and a test-size training: seeded, resumable, M^T frozen."""

import math

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from state import model, train


def test_generator_loss_is_the_weighted_sum_of_the_two_bces():
    cfg = model.StateConfig()
    v, t, theta = torch.tensor([0.0]), torch.tensor([2.0]), torch.tensor([0.0])
    # -log sigmoid(0) = log 2; target 0 with logit 2: -log(1 - sigmoid(2)) = log(1 + e^2)
    want = 0.6 * math.log(2) + 0.4 * math.log(1 + math.e ** 2)
    assert float(model.generator_loss(v, t, theta, cfg)) == pytest.approx(want)


def test_discriminator_loss_by_hand():
    want = math.log(1 + math.exp(-1.0)) + math.log(1 + math.exp(-1.0))  # real logit 1, fake logit -1
    assert float(model.discriminator_loss(torch.tensor([1.0]), torch.tensor([-1.0]))) == pytest.approx(want)


def test_presets_keep_the_seeds_lambdas():
    for cfg in model.PRESETS.values():
        assert (cfg.lambda_v, cfg.lambda_t) == (0.6, 0.4)
    with pytest.raises(ValueError, match="unknown preset"):
        model.preset("huge")


@pytest.fixture(scope="module")
def ctx():
    return train.load_context(model.preset("test"))


@pytest.fixture(scope="module")
def reference(ctx, tmp_path_factory):
    """One test-size run, recording M^T's parameters before each adversarial epoch."""
    seen = []
    real_epoch = train._gan_epoch

    def record(t, *a, **k):
        seen.append({n: p.detach().clone() for n, p in t.threat.named_parameters()})
        return real_epoch(t, *a, **k)

    folder = tmp_path_factory.mktemp("ref")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(train, "_gan_epoch", record)
        trained = train.train(model.preset("test"), folder, ctx=ctx)
    return trained, folder, seen


def test_m_t_is_frozen_during_adversarial_training(reference):
    trained, _, seen = reference
    assert len(seen) == model.preset("test").gan_epochs
    for name, p in trained.threat.named_parameters():
        assert not p.requires_grad
        for before in seen:
            torch.testing.assert_close(p, before[name])


def test_an_interrupted_run_resumes_to_the_same_weights(ctx, reference, tmp_path, monkeypatch):
    calls = {"n": 0}
    real_epoch = train._gan_epoch

    def stop_after_one(*a, **k):
        if calls["n"] == 1:
            raise KeyboardInterrupt
        calls["n"] += 1
        return real_epoch(*a, **k)

    monkeypatch.setattr(train, "_gan_epoch", stop_after_one)
    with pytest.raises(KeyboardInterrupt):
        train.train(model.preset("test"), tmp_path, ctx=ctx)
    assert not (tmp_path / "model.pt").exists()
    monkeypatch.setattr(train, "_gan_epoch", real_epoch)
    resumed = train.train(model.preset("test"), tmp_path, ctx=ctx)
    for k, v in reference[0].generator.state_dict().items():
        torch.testing.assert_close(resumed.generator.state_dict()[k], v)


def test_a_run_of_another_configuration_is_not_resumed(ctx, reference):
    from state.data import StateDataError

    with pytest.raises(StateDataError, match="another configuration"):
        train.train(model.preset("test", seed=5), reference[1], ctx=ctx)


def test_a_trained_run_loads_back_and_samples_the_same(ctx, reference):
    trained, folder, _ = reference
    loaded = train.load_trained(folder)
    rows = ctx.shapes.test[:4]
    theta = torch.as_tensor(ctx.shapes.label[rows], dtype=torch.float32)
    a = trained.sample(ctx.f_of(rows), theta, torch.Generator().manual_seed(3))
    b = loaded.sample(ctx.f_of(rows), theta, torch.Generator().manual_seed(3))
    np.testing.assert_array_equal(a, b)
    assert a.any(axis=(1, 2)).all()  # never an empty projection (the fallback pixels)


def test_m_t_ranks_held_out_threats_better_than_chance_after_pretraining(ctx):
    # M^T alone, a little longer than the test preset: the real labels carry signal in the shapes
    cfg = model.preset("test", threat_epochs=8, width=4)
    t = train.build(cfg)
    train._train_threat(t, ctx, torch.Generator().manual_seed(0))
    rows = ctx.shapes.test
    p = t.threat_probability(ctx.shapes.images[rows], ctx.f_of(rows))
    y = ctx.shapes.label[rows]
    from sklearn.metrics import roc_auc_score

    assert np.isfinite(p).all() and roc_auc_score(y, p) > 0.5


def test_the_validation_flights_are_the_latest_training_ones_and_train_nothing(ctx):
    fit, val = train.validation_split(ctx.shapes, 0.2)
    assert len(val) == round(0.2 * len(ctx.shapes.train)) and not set(fit) & set(val)
    assert set(fit) | set(val) == set(ctx.shapes.train)
    assert ctx.shapes.t_start[fit].max() <= ctx.shapes.t_start[val].min()
    assert len(train.validation_split(ctx.shapes, 0.0)[1]) == 0


@pytest.fixture(scope="module")
def early_stopped(ctx, tmp_path_factory):
    """A test-size run whose selection score is scripted: best at epoch 2, patience 2, so it stops
    after epoch 4; the generator's weights and the rows it trained on recorded at each epoch."""
    scripted = iter([0.5, 0.2, 0.3, 0.4, 0.1, 0.1])
    weights, trained_rows = [], []
    real_epoch = train._gan_epoch

    def scored(t, *a):
        weights.append({k: v.detach().clone() for k, v in t.generator.state_dict().items()})
        return dict.fromkeys(train.VALIDATION_KEYS, 0.0) | {"score": next(scripted)}

    def recorded(t, c, *a, **k):
        trained_rows.append(c.shapes.train.copy())
        return real_epoch(t, c, *a, **k)

    folder = tmp_path_factory.mktemp("early")
    cfg = model.preset("test", gan_epochs=6, patience=2)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(train, "validation_scores", scored)
        mp.setattr(train, "_gan_epoch", recorded)
        trained = train.train(cfg, folder, ctx=ctx)
    return trained, folder, weights, trained_rows


def test_the_best_validation_epoch_is_the_model_kept(early_stopped):
    import json

    trained, folder, weights, _ = early_stopped
    history = json.loads((folder / "history.json").read_text())
    assert history["best_epoch"] == 2 and history["stopped_after"] == 4 and len(history["g"]) == 4
    assert history["val_score"] == [0.5, 0.2, 0.3, 0.4] and history["best_score"] == 0.2
    kept = train.load_trained(folder).generator.state_dict()
    for k, v in weights[1].items():
        torch.testing.assert_close(kept[k], v)
        torch.testing.assert_close(trained.generator.state_dict()[k], v)
    assert any(not torch.equal(kept[k], weights[3][k]) for k in kept)  # the last epoch's differ


def test_a_stopped_run_rerun_trains_no_further(ctx, early_stopped):
    import json

    _, folder, _, _ = early_stopped
    train.train(model.preset("test", gan_epochs=6, patience=2), folder, ctx=ctx)
    assert json.loads((folder / "history.json").read_text())["stopped_after"] == 4


@pytest.fixture(scope="module")
def selected(ctx, tmp_path_factory):
    """A real (unscripted) test-size run of 3 GAN epochs, never stopping early, with every file
    write recorded."""
    import state.io

    folder, written = tmp_path_factory.mktemp("selected"), []
    real_write = state.io.write_atomically

    def recorded(path, data):
        written.append(Path(path).name)
        real_write(path, data)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(state.io, "write_atomically", recorded)
        train.train(model.preset("test", gan_epochs=3, patience=0), folder, ctx=ctx)
    return folder, written


def test_the_kept_model_is_the_best_epoch_by_the_selection_score(ctx, selected):
    import json

    folder, written = selected
    history = json.loads((folder / "history.json").read_text())
    scores = history["val_score"]
    assert len(scores) == 3 and history["best_epoch"] == int(np.argmin(scores)) + 1
    assert history["best_score"] == min(scores)
    for k in ("jsd_tl_high", "jsd_tl_low", "auc_mt"):
        assert all(0.0 <= v <= 1.0 for v in history[f"val_{k}"])
    # the parts add up to the score (docs/state.md)
    for j, score in enumerate(scores):
        parts = (history["val_jsd_tl_high"][j] + history["val_jsd_tl_low"][j]) / 2 + 1 - history["val_auc_mt"][j]
        assert score == pytest.approx(parts)
    # model.pt scored again from its file gives the best score: it is the best epoch's networks
    fit, val = train.validation_split(ctx.shapes, model.preset("test").val_fraction)
    kept = train.load_trained(folder)
    fit_ctx = replace(ctx, shapes=replace(ctx.shapes, train=fit))
    again = train.validation_scores(kept, fit_ctx, val, train._reference_lengths(ctx.shapes))
    assert again["score"] == pytest.approx(min(scores), abs=1e-12)
    # best.pt was written through the atomic writer once per new best, and no temporary is left
    improvements = sum(s < min(scores[:j], default=np.inf) for j, s in enumerate(scores))
    assert written.count("best.pt") == improvements
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_a_checkpoint_of_the_mde_selection_is_refused_on_resume(ctx, tmp_path):
    from state.data import StateDataError
    from state.io import load_weights, save_weights

    cfg = model.preset("test", gan_epochs=1, patience=0)
    train.train(cfg, tmp_path, ctx=ctx)
    saved = load_weights(tmp_path / "checkpoint.pt")
    saved["state"] = {k: v for k, v in saved["state"].items() if k != "best_score"} | {"best_mde": 0.01}
    save_weights(tmp_path / "checkpoint.pt", saved)
    with pytest.raises(StateDataError, match="validation MDE"):
        train.train(cfg, tmp_path, ctx=ctx)


def test_the_gan_never_trains_on_the_validation_flights(ctx, early_stopped):
    fit, _ = train.validation_split(ctx.shapes, model.preset("test").val_fraction)
    for rows in early_stopped[3]:
        np.testing.assert_array_equal(rows, fit)


@pytest.mark.parametrize("field, value", [("width", "abc"), ("width", 0), ("batch", 2.5), ("lr", float("nan")),
                                          ("threat_epochs", -1), ("threat_dropout", 1.0), ("use_f", 1),
                                          ("val_fraction", 1.5), ("encoder", 3)])
def test_a_configuration_of_a_wrong_type_or_value_is_refused_in_words(field, value):
    saved = {**model.preset("test").to_dict(), field: value}
    with pytest.raises(ValueError, match=field.split("_")[0]):
        model.StateConfig.from_dict(saved)


def test_a_run_folder_with_a_tampered_configuration_is_a_worded_error(tmp_path):
    from state.data import StateDataError

    (tmp_path / "config.json").write_text('{"format": "guardian-state-model", "version": 1, "config": {"width": "abc"}}')
    with pytest.raises(StateDataError, match="width must be int"):
        train.load_trained(tmp_path)
