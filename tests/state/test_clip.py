"""The CLIP map encoder from a local checkpoint: a tiny random CLIP vision tower saved here."""

import json

import numpy as np
import pytest
import torch

from state.clip import ClipImageEncoder, load_clip_encoder
from state.cli import main
from state.data import StateDataError

TINY = {"width": 64, "patch": 8, "grid": 2, "layers": 2, "dim": 8}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    torch.manual_seed(0)
    model = ClipImageEncoder(**TINY).eval()
    path = tmp_path_factory.mktemp("clip") / "visual.pt"
    # a whole CLIP state dict: the tower under visual., a text-tower key beside it
    whole = {f"visual.{k}": v for k, v in model.state_dict().items()}
    torch.save({**whole, "token_embedding.weight": torch.ones(3, 4)}, path)
    return model, path


def test_the_tower_is_rebuilt_from_its_shapes_and_embeds_as_saved(tiny):
    model, path = tiny
    loaded = load_clip_encoder(path)
    assert (loaded.resolution, loaded.dim, len(loaded.transformer.resblocks)) == (16, 8, 2)
    assert not any(p.requires_grad for p in loaded.parameters())
    f = torch.rand(3, 5, 128, 128)
    with torch.no_grad():
        torch.testing.assert_close(loaded(f), model(f))
        assert loaded(f).shape == (3, 8)
        assert not torch.allclose(loaded(f[:1]), loaded(torch.zeros(1, 5, 128, 128)))  # it reads the map


def test_the_bare_tower_state_dict_loads_too(tiny, tmp_path):
    model, _ = tiny
    torch.save(model.state_dict(), tmp_path / "bare.pt")
    assert load_clip_encoder(tmp_path / "bare.pt").dim == 8


@pytest.mark.parametrize("content", [b"\x00not torch", "pickle", "missing"])
def test_foreign_files_are_refused_in_words(tmp_path, content):
    path = tmp_path / "bad.pt"
    if content == "pickle":  # a file weights_only refuses: an arbitrary object
        torch.save({"conv1.weight": np.arange(3)}, path)
    elif content != "missing":
        path.write_bytes(content)
    with pytest.raises(StateDataError, match="CLIP"):
        load_clip_encoder(path)


def test_train_with_the_local_clip_keeps_its_weights_out_of_the_run(tiny, tmp_path, capsys):
    from state.train import load_trained

    _, path = tiny
    out = tmp_path / "run"
    assert main(["train", "--preset", "test", "--clip-checkpoint", str(path), "--out", str(out), "--no-progress"]) == 0
    cfg = json.loads((out / "config.json").read_text())["config"]
    assert cfg["encoder"] == "clip" and cfg["clip_checkpoint"] == str(path.resolve())
    assert "encoder" not in torch.load(out / "model.pt", weights_only=True)
    trained = load_trained(out)
    assert trained.generator.project[0].in_features == 8 + trained.cfg.theta_dim + trained.cfg.noise_dim


def test_clip_options_are_checked_before_anything_is_written(tiny, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["train", "--preset", "test", "--encoder", "clip", "--out", str(out)]) == 2
    assert "needs --clip-checkpoint" in capsys.readouterr().err
    assert main(["train", "--preset", "test", "--encoder", "histogram", "--clip-checkpoint", str(tiny[1]),
                 "--out", str(out)]) == 2
    assert main(["train", "--preset", "test", "--clip-checkpoint", str(tmp_path / "none.pt"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err and not out.exists()


def test_a_run_written_before_the_clip_field_still_resumes(tmp_path):
    from state import train
    from state.io import FORMAT, VERSION, write_json
    from state.model import preset

    cfg = preset("test")
    old = {k: v for k, v in cfg.to_dict().items() if k != "clip_checkpoint"}
    write_json(tmp_path / "config.json", {"format": FORMAT, "version": VERSION, "config": old})
    train._check_resumable(tmp_path, cfg)  # no error: the same configuration
    with pytest.raises(StateDataError, match="another configuration"):
        train._check_resumable(tmp_path, preset("test", clip_checkpoint="/elsewhere.pt", encoder="clip"))
