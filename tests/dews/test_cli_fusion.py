"""``--fusion-threshold`` / ``--fusion-bags`` of ``dews fit`` and ``dews evaluate``, and the
default of ``dews simulate --n``: parsing, validation (exit 2, one line, no traceback), and that
the values reach the late fusion. Cheap: two fast models on the real table."""

import json
import math

import pytest

from dews.cli import (
    DEFAULT_SIMULATED_FLIGHTS,
    _fusion_bags,
    _fusion_threshold,
    _UserError,
    build_parser,
    main,
)
from dews.data import hague_path
from dews.persist import load_model

TWO = "logistic_regression,naive_bayes"


def _parse(*argv):
    return build_parser().parse_args(["dews", *argv])


def test_defaults():
    assert DEFAULT_SIMULATED_FLIGHTS == 1200
    assert _parse("simulate", "--out", "o").n == 1200
    for cmd in ("fit", "evaluate"):
        args = _parse(cmd, "--table", "t", "--out", "o")
        assert args.fusion_threshold == "f1" and args.fusion_bags == "25"
        assert _fusion_threshold(args.fusion_threshold) == "f1" and _fusion_bags(args.fusion_bags) == 25


@pytest.mark.parametrize("text, value", [("f1", "f1"), ("F1", "f1"), (" f1 ", "f1"), ("0.5", 0.5),
                                         ("0.05", 0.05), (".9", 0.9), ("1e-3", 0.001)])
def test_fusion_threshold_accepts_f1_or_a_probability(text, value):
    assert _fusion_threshold(text) == value


@pytest.mark.parametrize("text", ["0", "1", "1.0", "-0.2", "1.5", "nan", "inf", "-inf", "abc", "", "f2", "0.5,0.6"])
def test_fusion_threshold_rejects_other_values(text):
    with pytest.raises(_UserError, match="--fusion-threshold"):
        _fusion_threshold(text)


@pytest.mark.parametrize("text, value", [("0", 0), ("1", 1), ("25", 25), (" 7 ", 7)])
def test_fusion_bags_accepts_whole_numbers(text, value):
    assert _fusion_bags(text) == value


@pytest.mark.parametrize("text", ["-1", "2.5", "abc", "", "1e3", "nan"])
def test_fusion_bags_rejects_other_values(text):
    with pytest.raises(_UserError, match="--fusion-bags"):
        _fusion_bags(text)


@pytest.mark.parametrize("cmd", ["fit", "evaluate"])
@pytest.mark.parametrize("flag, value", [("--fusion-threshold", "1.5"), ("--fusion-threshold", "0"),
                                         ("--fusion-threshold", "best"), ("--fusion-bags", "-3"),
                                         ("--fusion-bags", "two")])
def test_bad_fusion_options_exit_2_before_any_work(cmd, flag, value, tmp_path, capsys):
    out = tmp_path / "out"
    capsys.readouterr()
    assert main([cmd, "--table", str(hague_path()), "--time-column", "t_start", "--out", str(out),
                 flag, value]) == 2
    err = capsys.readouterr().err
    assert f"guardian dews {cmd}: error: bad {flag} {value!r}" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_fit_passes_the_options_to_the_fusion(tmp_path, capsys):
    out = tmp_path / "m.dews"
    capsys.readouterr()
    assert main(["fit", "--table", str(hague_path()), "--threshold", "MTP", "--time-column", "t_start",
                 "--models", TWO, "--fusion-threshold", "0.4", "--fusion-bags", "0", "--out", str(out),
                 "--fusion-combine", "rank", "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["fusion_threshold"] == 0.4 and summary["fusion_bags"] == 0
    saved = load_model(out)
    fusion = saved.estimator
    assert fusion.threshold == 0.4 and fusion.threshold_ == 0.4 and fusion.n_bags == 0
    assert saved.meta["fusion_threshold_rule"] == 0.4 and saved.meta["fusion_bags"] == 0
    assert fusion.combine == "rank" and saved.meta["fusion_combine"] == "rank"
    # one greedy walk: weights are multiples of 1/n_rounds
    assert all(math.isclose(w * fusion.n_rounds, round(w * fusion.n_rounds), abs_tol=1e-9)
               for w in fusion.weights_)


def test_evaluate_records_the_options(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["evaluate", "--table", str(hague_path()), "--time-column", "t_start", "--levels", "MTP",
                 "--models", TWO, "--no-pooled", "--no-ablation", "--fusion-threshold", "0.3",
                 "--fusion-bags", "2", "--fusion-combine", "logit", "--out", str(out), "--format", "json"]) == 0
    report = (out / "report.md").read_text()
    assert "- fusion threshold: 0.3" in report and "- fusion bags: 2" in report
    assert "- fusion combine: logit" in report


def test_an_unknown_combine_rule_exits_2(tmp_path, capsys):
    assert main(["fit", "--table", str(hague_path()), "--out", str(tmp_path / "m.dews"),
                 "--fusion-combine", "max"]) == 2
    err = capsys.readouterr().err
    assert "--fusion-combine" in err and "Traceback" not in err and not (tmp_path / "m.dews").exists()


def test_fit_stacks_with_the_score_member(tmp_path, capsys):
    out = tmp_path / "m.dews"
    capsys.readouterr()
    assert main(["fit", "--table", str(hague_path()), "--threshold", "MTP", "--time-column", "t_start",
                 "--models", TWO, "--fusion-combine", "stack", "--fusion-score-member", "--out", str(out),
                 "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert list(summary["weights"]) == ["logistic_regression", "naive_bayes", "threat_score_forest"]
    saved = load_model(out)
    assert saved.estimator.combine == "stack" and saved.meta["fusion_score_member"] is True
    assert saved.meta["models"] == list(summary["weights"]) and hasattr(saved.estimator, "stack_intercept_")
    assert main(["predict", "--model", str(out), "--table", str(hague_path()), "--format", "csv"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 242


def test_the_score_member_needs_whole_number_scores(tmp_path, capsys):
    import pandas as pd

    table = pd.read_csv(hague_path())
    table["threat_score"] = table["threat_score"].astype(float)
    table.loc[3, "threat_score"] = 7.5
    path = tmp_path / "t.csv"
    table.to_csv(path, index=False)
    assert main(["fit", "--table", str(path), "--time-column", "t_start", "--models", TWO, "--fusion-score-member",
                 "--out", str(tmp_path / "m.dews")]) == 2
    err = capsys.readouterr().err
    assert "--fusion-score-member" in err and "whole-number" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "m.dews").exists()
