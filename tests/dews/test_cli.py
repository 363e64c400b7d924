"""CLI round trip on the real table and clear errors (exit 2, no traceback) on bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import numpy as np
import pytest

from dews.cli import build_parser, main, register
from dews.data import hague_path
from dews.persist import MAGIC

FAST = "logistic_regression,naive_bayes,decision_tree"


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    out = tmp_path_factory.mktemp("m") / "htp.dews"
    rc = main(["fit", "--table", str(hague_path()), "--label", "threat_score", "--threshold", "8",
               "--time-column", "t_start", "--out", str(out), "--models", FAST])
    assert rc == 0 and out.read_bytes().startswith(MAGIC)
    return out


def test_fit_predict_round_trip_csv_and_json(model, capsys):
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--table", str(hague_path())]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "id,probability,predicted,top_model_1,top_model_2,top_model_3"
    rows = [line.split(",") for line in lines[1:]]
    ids = pd.read_csv(hague_path()).id.astype(str).tolist()
    assert [r[0] for r in rows] == ids
    assert all(0.0 <= float(r[1]) <= 1.0 and r[2] in ("0", "1") for r in rows)
    assert main(["predict", "--model", str(model), "--table", str(hague_path()), "--format", "json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert len(js) == 241 and set(js[0]) == {"id", "probability", "predicted", "top_models"}
    assert [float(r[1]) for r in rows[:5]] == pytest.approx([j["probability"] for j in js[:5]], abs=1e-6)
    assert [r[3:] for r in rows] == [j["top_models"] + [""] * (3 - len(j["top_models"])) for j in js]


def _transformed(fusion, j, p):
    """A member's probability as the fusion averages it, from the definitions (docs/dews.md)."""
    if fusion.combine == "logit":
        p = min(max(p, 1e-3), 1 - 1e-3)
        return np.log(p / (1 - p))
    if fusion.combine == "rank":
        ref = fusion.rank_reference_[:, j]
        return (np.sum(ref < p) + 0.5 * np.sum(ref == p)) / len(ref)
    return p


def test_predict_names_the_members_that_weigh_most(model, capsys):
    """The three named members are those with the largest w_i * T(M_i) in the row, brute force."""
    from dews.data import as_feature_matrix, load_table
    from dews.persist import load_model

    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--table", str(hague_path()), "--format", "json"]) == 0
    js = json.loads(capsys.readouterr().out)
    saved = load_model(model)
    fusion = saved.estimator
    X = as_feature_matrix(load_table(hague_path()), saved.features)
    S = fusion.model_scores(X)
    used = [j for j, w in enumerate(fusion.weights_) if w > 0]
    for row, out in zip(S[:40], js[:40]):
        weigh = {fusion.names_[j]: abs(fusion.weights_[j] * _transformed(fusion, j, row[j])) for j in used}
        named = out["top_models"]
        assert len(named) == min(3, len(used)) and len(set(named)) == len(named)
        assert min(weigh[n] for n in named) >= max([v for n, v in weigh.items() if n not in named], default=-1)


def test_predict_on_a_table_without_label_or_id(model, tmp_path, capsys):
    df = pd.read_csv(hague_path()).drop(columns=["threat_score", "id"]).head(5)
    df.to_parquet(tmp_path / "t.parquet")
    assert main(["predict", "--model", str(model), "--table", str(tmp_path / "t.parquet")]) == 0
    assert capsys.readouterr().out.splitlines()[1].startswith("0,")


def _err(argv, capsys, match):
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    return err


def test_bad_inputs_exit_2(model, tmp_path, capsys):
    real = pd.read_csv(hague_path())
    real.drop(columns=["h_mean", "sp_std"]).to_csv(tmp_path / "missing.csv", index=False)
    real.head(0).to_csv(tmp_path / "empty.csv", index=False)
    t = str(hague_path())
    _err(["predict", "--model", str(model), "--table", str(tmp_path / "missing.csv")], capsys,
         "feature schema mismatch: the table lacks 2")
    _err(["predict", "--model", t, "--table", t], capsys, "not a DEWS model file")
    broken = tmp_path / "broken.dews"
    broken.write_bytes(model.read_bytes()[:-10])
    _err(["predict", "--model", str(broken), "--table", t], capsys, "corrupt")
    _err(["fit", "--table", str(tmp_path / "empty.csv"), "--out", str(tmp_path / "m")], capsys, "no rows")
    _err(["fit", "--table", t, "--threshold", "11", "--out", str(tmp_path / "m")], capsys, "1..10")
    _err(["fit", "--table", t, "--threshold", "huge", "--out", str(tmp_path / "m")], capsys, "unknown threat level")
    _err(["fit", "--table", t, "--threshold", "1", "--out", str(tmp_path / "m")], capsys, "leaves 241 positive")
    _err(["fit", "--table", t, "--label", "nope", "--out", str(tmp_path / "m")], capsys, "label column 'nope'")
    _err(["fit", "--table", t, "--time-column", "when", "--out", str(tmp_path / "m")], capsys, "time column 'when'")
    _err(["fit", "--table", str(tmp_path / "none.csv"), "--out", str(tmp_path / "m")], capsys, "does not exist")
    _err(["fit", "--table", t, "--models", "xgboost", "--out", str(tmp_path / "m")], capsys, "unknown model")
    _err(["evaluate", "--table", t, "--levels", "XTP", "--out", str(tmp_path / "r")], capsys, "unknown threat level")
    assert main(["fit", "--out", "x"]) == 2  # argparse usage error
    assert not (tmp_path / "m").exists()


def test_register_adds_dews_to_a_parent_parser():
    import argparse

    parser = argparse.ArgumentParser(prog="guardian")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["dews", "predict", "--model", "m", "--table", "t", "--format", "json"])
    assert args.command == "dews" and args.dews_command == "predict" and callable(args.func)
    assert build_parser().parse_args(["dews", "fit", "--table", "t", "--out", "o"]).threshold == "8"


def test_python_m_dews_entry_point():
    r = subprocess.run([sys.executable, "-m", "dews", "--help"], capture_output=True, text=True,
                       cwd=Path(__file__).resolve().parents[2], timeout=60)
    assert r.returncode == 0 and "fit" in r.stdout and "predict" in r.stdout and "evaluate" in r.stdout


def test_simulate_then_fit_from_raw_trajectories(tmp_path, capsys):
    sim = tmp_path / "sim"
    assert main(["simulate", "--n", "80", "--seed", "3", "--city", "synthetic", "--out", str(sim)]) == 0
    assert (sim / "flights.csv").is_file() and (sim / "scores.csv").is_file()
    out = tmp_path / "traj.dews"
    assert main(["fit", "--trajectories", str(sim), "--city", "synthetic", "--threshold", "8", "--window", "60",
                 "--models", "logistic_regression,naive_bayes", "--out", str(out), "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["rows"] == 80 and summary["features"] > 83
    from dews.persist import load_model

    assert "av_max" in load_model(out).features
    assert main(["predict", "--model", str(out), "--trajectories", str(sim), "--city", "synthetic",
                 "--window", "60", "--format", "json"]) == 0
    preds = json.loads(capsys.readouterr().out)
    assert len(preds) == 80 and preds[0]["id"] == "sim-00000"
    report = tmp_path / "early"
    assert main(["evaluate", "--trajectories", str(sim), "--city", "synthetic", "--levels", "MTP", "--windows", "30",
                 "--models", "logistic_regression,naive_bayes", "--out", str(report), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["fusion_f1"]["MTP"]["30"] >= 0
    assert (report / "early_MTP.png").is_file() and (report / "early_MTP.csv").is_file()
    assert (report / "relevance_MTP.png").is_file() and (report / "runtime_MTP.png").is_file()
    _err(["evaluate", "--trajectories", str(sim), "--city", "synthetic", "--windows", "0", "--out", str(report)],
         capsys, "positive")
    _err(["fit", "--trajectories", str(sim), "--threshold", "8", "--out", str(out)], capsys, "needs --city")
    _err(["fit", "--trajectories", str(sim), "--city", "synthetic:x", "--out", str(out)], capsys, "bad city")
    _err(["fit", "--trajectories", str(tmp_path), "--city", "synthetic", "--out", str(out)], capsys, "no trajectory files")


def test_assess_one_flight_prints_windows_and_responses(tmp_path, capsys):
    sim = tmp_path / "sim"
    assert main(["simulate", "--n", "60", "--seed", "5", "--city", "synthetic", "--out", str(sim)]) == 0
    model = tmp_path / "m.dews"
    assert main(["fit", "--trajectories", str(sim), "--city", "synthetic", "--threshold", "8",
                 "--models", "logistic_regression,naive_bayes", "--out", str(model)]) == 0
    capsys.readouterr()
    assert main(["assess", str(sim / "flights.csv"), "--model", str(model), "--flight-id", "sim-00003",
                 "--city", "synthetic", "--format", "json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["flight"] == "sim-00003" and out["windows"][0]["window_s"] == 1
    assert all(0 <= w["probability"] <= 1 for w in out["windows"])
    assert set(out["responses"]) == {"police1", "city1"}
    _err(["assess", str(sim / "flights.csv"), "--model", str(model), "--operator", "x"], capsys, "bad --operator")
    _err(["assess", str(sim / "flights.csv"), "--model", str(model), "--flight-id", "nope"], capsys, "no flight")


def test_guardian_top_level_cli_dispatches_to_dews(model, tmp_path, capsys):
    engine_cli = pytest.importorskip("engine.cli")
    pd.read_csv(hague_path()).drop(columns=["h_mean"]).to_csv(tmp_path / "m.csv", index=False)
    assert engine_cli.main(["dews", "predict", "--model", str(model), "--table", str(tmp_path / "m.csv")]) == 2
    assert "feature schema mismatch" in capsys.readouterr().err
    assert engine_cli.main(["dews", "predict", "--model", str(model), "--table", str(hague_path())]) == 0
