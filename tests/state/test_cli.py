"""``guardian state train|generate``: a test-size run end to end, and bad input as exit 2."""

import json
import shutil

import numpy as np
import pytest
from PIL import Image

from state.cli import main


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["train", "--preset", "test", "--out", str(out), "--no-progress"]) == 0
    return out


def test_generate_writes_pngs_and_trajectories_dews_reads(run, tmp_path, capsys):
    from dews.trajectory import read_trajectories

    out = tmp_path / "gen"
    assert main(["generate", "--model", str(run), "--city", "synthetic", "--region", "r1-1", "--threat", "high",
                 "--n", "3", "--out", str(out), "--no-progress"]) == 0
    pngs = sorted((out / "planar").glob("*.png"))
    assert len(pngs) == 3
    im = np.asarray(Image.open(pngs[0]))
    assert im.shape == (128, 128, 3) and set(np.unique(im)) <= {0, 255}
    flights = read_trajectories(out / "trajectories.csv")
    assert len(flights) == 3 and all(len(f) >= 1 for f in flights)
    assert all((f.alt >= 0).all() and f.duration >= 0 for f in flights)


def _fails(argv, capsys, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    return err


def test_a_region_outside_the_city_is_refused_and_nothing_is_written(run, tmp_path, capsys):
    out = tmp_path / "never"
    _fails(["generate", "--model", str(run), "--city", "synthetic", "--region", "9000,9000,100", "--threat", "low",
            "--out", str(out)], capsys, "outside the city")
    assert not out.exists()


def test_a_corrupt_model_file_is_a_worded_error(run, tmp_path, capsys):
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    (bad / "model.pt").write_bytes(b"\x00garbage")
    _fails(["generate", "--model", str(bad), "--threat", "low", "--out", str(tmp_path / "o")], capsys,
           "not a readable STATE weights file")


def test_a_model_of_another_version_is_refused(run, tmp_path, capsys):
    old = tmp_path / "old"
    shutil.copytree(run, old)
    cfg = json.loads((old / "config.json").read_text())
    cfg["version"] = 99
    (old / "config.json").write_text(json.dumps(cfg))
    _fails(["generate", "--model", str(old), "--threat", "low", "--out", str(tmp_path / "o")], capsys, "version 99")


def test_a_corrupt_checkpoint_is_not_resumed(run, tmp_path, capsys):
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "checkpoint.pt").write_bytes(b"PK\x03\x04 truncated")
    _fails(["train", "--preset", "test", "--out", str(broken)], capsys, "checkpoint.pt")


def test_score_reports_dews_and_airspace_shares_per_class(run, tmp_path, capsys):
    out = tmp_path / "score"
    assert main(["score", "--model", str(run), "--city", "synthetic", "--n", "3",
                 "--dews-models", "logistic_regression", "--out", str(out), "--no-progress"]) == 0
    rows = json.loads((out / "score.json").read_text())
    assert [r["threat"] for r in rows] == ["high", "low"] and all(r["n"] == 3 for r in rows)
    for r in rows:
        for key in ("dews threatening", "violates altitude", "violates any"):
            assert 0 <= r[f"{key} lo"] <= r[key] <= r[f"{key} hi"] <= 1
            assert r[key] * 3 == pytest.approx(round(r[key] * 3))  # a count out of 3 flights
        rules = ("nofly", "altitude", "crowd", "site", "speed")
        assert r["violates any"] >= max(r[f"violates {rule}"] for rule in rules)
    assert "| high | 3 |" in capsys.readouterr().out and (out / "score.md").is_file()


def test_score_refuses_an_unknown_dews_model(run, tmp_path, capsys):
    _fails(["score", "--model", str(run), "--dews-models", "oracle", "--out", str(tmp_path / "s")], capsys,
           "bad DEWS models")
    assert not (tmp_path / "s").exists()


def test_bad_options_are_usage_errors(tmp_path, capsys):
    assert main(["train", "--preset", "huge", "--out", str(tmp_path)]) == 2
    assert main(["generate", "--model", str(tmp_path), "--threat", "high", "--n", "0", "--out", str(tmp_path)]) == 2
    (tmp_path / "file").write_text("x")
    _fails(["train", "--preset", "test", "--out", str(tmp_path / "file")], capsys, "is a file")


def test_cuda_is_refused_in_words_without_a_gpu(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    _fails(["train", "--preset", "test", "--device", "cuda", "--out", str(tmp_path)], capsys, "no CUDA device")


@pytest.mark.slow
def test_evaluate_writes_table_3_2_for_every_method(tmp_path, capsys):
    import pandas as pd

    from state.evaluate import SEED_TABLE

    out = tmp_path / "report"
    assert main(["evaluate", "--preset", "test", "--out", str(out), "--no-progress"]) == 0
    for name in ("table.csv", "table.md", "table.json", "shapes.png", "histograms.png"):
        assert (out / name).is_file()
    table = pd.read_csv(out / "table.csv")
    assert list(table.method) == ["Random Walk", "Monte Carlo", "LSTM", "VAE", "Traj-GAN", "STATE", "w/o F", "w/o CLIP",
                                  "w/o M^T"]
    assert table.loc[table.method == "STATE", "seed threatening MDE"].item() == SEED_TABLE["STATE"][0]
    assert (table["threatening n"] == 10).all() and (table["safe n"] == 50).all()
    assert "| STATE |" in capsys.readouterr().out


@pytest.fixture(scope="module")
def dews_model_file(tmp_path_factory):
    """A DEWS model file of the one-member fusion the retraining path fits (same seed)."""
    from dews.persist import SavedModel, save_model

    from state.adapters import fit_real_classifier

    classifier = fit_real_classifier(models=("logistic_regression",), seed=0)
    path = tmp_path_factory.mktemp("dews") / "lr.skops"
    save_model(SavedModel(classifier.fusion, classifier.columns, "threat_score", 7), path)
    return path


def test_score_with_a_saved_dews_model_equals_refitting_it(run, dews_model_file, tmp_path):
    common = ["score", "--model", str(run), "--city", "synthetic", "--n", "3", "--no-progress"]
    assert main([*common, "--dews-models", "logistic_regression", "--out", str(tmp_path / "fit")]) == 0
    assert main([*common, "--dews-model", str(dews_model_file), "--out", str(tmp_path / "file")]) == 0
    fitted, loaded = (json.loads((tmp_path / d / "score.json").read_text()) for d in ("fit", "file"))
    assert loaded == fitted
    assert str(dews_model_file) in (tmp_path / "file" / "score.md").read_text()


def _rewrite_header(src, dst, **changes):
    """A copy of a DEWS model file with header fields changed (length prefix kept right)."""
    import struct

    from dews.persist import MAGIC

    data = src.read_bytes()
    n = struct.unpack(">I", data[len(MAGIC):len(MAGIC) + 4])[0]
    start = len(MAGIC) + 4
    header = {**json.loads(data[start:start + n]), **changes}
    raw = json.dumps(header).encode()
    dst.write_bytes(MAGIC + struct.pack(">I", len(raw)) + raw + data[start + n:])
    return dst


@pytest.mark.parametrize("damage, match", [
    ("garbage", "--dews-model"),
    ("version", "version 99"),
    ("flipped", "corrupt"),
    ("missing", "does not exist"),
])
def test_a_bad_dews_model_file_is_one_line_and_exit_2(run, dews_model_file, tmp_path, capsys, damage, match):
    bad = tmp_path / "bad.skops"
    if damage == "garbage":
        bad.write_bytes(b"\x00not a model")
    elif damage == "version":
        _rewrite_header(dews_model_file, bad, format_version=99)
    elif damage == "flipped":
        data = bytearray(dews_model_file.read_bytes())
        data[-40] ^= 0xFF
        bad.write_bytes(bytes(data))
    out = tmp_path / "never"
    err = _fails(["score", "--model", str(run), "--city", "synthetic", "--dews-model", str(bad), "--out", str(out)],
                 capsys, match)
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_dews_model_of_other_columns_is_refused(run, dews_model_file, tmp_path, capsys):
    from dews.persist import load_model

    from dews.persist import SavedModel, save_model

    saved = load_model(dews_model_file)
    foreign = tmp_path / "foreign.skops"
    save_model(SavedModel(saved.estimator, ["wingspan", *saved.features[1:]], "threat_score", 7), foreign)
    _fails(["score", "--model", str(run), "--dews-model", str(foreign), "--out", str(tmp_path / "o")], capsys,
           "wingspan")


def test_dews_model_and_dews_models_do_not_go_together(run, dews_model_file, tmp_path):
    assert main(["score", "--model", str(run), "--dews-model", str(dews_model_file), "--dews-models",
                 "logistic_regression", "--out", str(tmp_path / "o")]) == 2
