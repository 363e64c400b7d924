"""Hostile or careless CLI input (issue 11, items 7 and 8, DEWS parts): exit 2 with one line,
never a traceback or a silently wrong answer; CSV and JSON output that parse back exactly."""

import csv
import io
import json

import pandas as pd
import pytest

from dews.cli import main
from dews.data import hague_path

NB = "naive_bayes"


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    out = tmp_path_factory.mktemp("m") / "nb.dews"
    assert main(["fit", "--table", str(hague_path()), "--time-column", "t_start", "--models", NB,
                 "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def real():
    return pd.read_csv(hague_path())


def _one_line_error(argv, capsys, match):
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if ": note: " not in line]  # notes are not errors
    assert match in err and "Traceback" not in err and len(lines) == 1, err
    return err


def _feature_column(real):
    return next(c for c in real.columns if c not in ("id", "threat_score", "t_start")
                and pd.api.types.is_float_dtype(real[c]))


@pytest.mark.parametrize("value", [1e308, -1.7e308, 3.4e38, 1e31])
def test_values_near_the_float_limits_are_refused_by_fit_and_predict(model, real, tmp_path, capsys, value):
    table = tmp_path / "big.csv"
    big = real.copy()
    big.loc[3, _feature_column(real)] = value
    big.to_csv(table, index=False)
    _one_line_error(["predict", "--model", str(model), "--table", str(table)], capsys, "has a value beyond +-1e+30")
    _one_line_error(["fit", "--table", str(table), "--models", NB, "--out", str(tmp_path / "m.dews")], capsys,
                    "(row 4:")
    assert not (tmp_path / "m.dews").exists()


def test_values_up_to_the_bound_give_finite_probabilities(model, real, tmp_path, capsys):
    table = tmp_path / "edge.csv"
    edge = real.copy()
    edge.loc[:3, _feature_column(real)] = 1e30
    edge.loc[4:6, _feature_column(real)] = -1e30
    edge.to_csv(table, index=False)
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--table", str(table), "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == len(real) and all(0 <= r["probability"] <= 1 for r in rows)


def test_fit_out_must_be_writable_and_is_checked_before_fitting(tmp_path, capsys):
    t = str(hague_path())
    _one_line_error(["fit", "--table", t, "--models", NB, "--out", str(tmp_path)], capsys, "it is a folder")
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    _one_line_error(["fit", "--table", t, "--models", NB, "--out", str(blocker / "m.dews")], capsys,
                    "cannot write the model to")
    assert blocker.read_text() == "x"


@pytest.mark.parametrize("seed", ["-1", str(2**32)])  # numpy seeds are 0 .. 2**32 - 1
def test_seeds_outside_numpys_range_are_refused(tmp_path, capsys, seed):
    _one_line_error(["fit", "--table", str(hague_path()), "--models", NB, "--seed", seed,
                     "--out", str(tmp_path / "m.dews")], capsys, f"bad --seed {seed}")
    _one_line_error(["simulate", "--n", "10", "--seed", seed, "--out", str(tmp_path / "sim")], capsys, "bad --seed")
    assert not (tmp_path / "m.dews").exists() and not (tmp_path / "sim").exists()


@pytest.mark.parametrize("bad", ["inf", "nan", "-inf", "1e300"])
def test_assess_refuses_non_finite_or_absurd_times(model, tmp_path, capsys, bad):
    flight = tmp_path / "f.csv"
    flight.write_text(f"flight_id,t,lat,lon,alt\nf1,0,60.17,24.94,50\nf1,{bad},60.171,24.941,55\n")
    _one_line_error(["assess", str(flight), "--model", str(model), "--city", "synthetic"], capsys,
                    "trajectory")


def test_assess_refuses_absurd_altitudes(model, tmp_path, capsys):
    flight = tmp_path / "f.csv"
    flight.write_text("flight_id,t,lat,lon,alt\nf1,0,60.17,24.94,50\nf1,10,60.171,24.941,1e308\n")
    _one_line_error(["assess", str(flight), "--model", str(model), "--city", "synthetic"], capsys,
                    "altitudes must be finite")


HOSTILE_IDS = ['a,"b', "plain", 'say "hi"', "x\ny", " lead", "semi;colon"]


def test_csv_output_quotes_ids_so_they_round_trip(model, real, tmp_path, capsys):
    table = tmp_path / "ids.csv"
    part = real.head(len(HOSTILE_IDS)).copy()
    part["id"] = HOSTILE_IDS
    part.to_csv(table, index=False)
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--table", str(table)]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert rows[0] == ["id", "probability", "predicted", "top_model_1", "top_model_2", "top_model_3"]
    assert [r[0] for r in rows[1:]] == HOSTILE_IDS and all(len(r) == 6 for r in rows)


def _strict_json(text):
    def refuse(name):
        raise AssertionError(f"{name} in JSON output")

    return json.loads(text, parse_constant=refuse)


def test_json_output_never_carries_nan(model, real, tmp_path, capsys):
    table = tmp_path / "nan-ids.csv"
    part = real.head(4).copy()
    part["id"] = [1.0, float("nan"), 3.0, float("inf")]
    part.to_csv(table, index=False)
    capsys.readouterr()
    assert main(["predict", "--model", str(model), "--table", str(table), "--format", "json"]) == 0
    rows = _strict_json(capsys.readouterr().out)
    assert [r["id"] for r in rows] == [1.0, None, 3.0, None]


def test_the_json_writer_maps_every_non_finite_number_to_null(capsys):
    from dews.cli import _print_json

    _print_json({"a": float("nan"), "b": [float("inf"), {"c": -float("inf")}], "d": 1.5, "e": "nan"})
    assert _strict_json(capsys.readouterr().out) == {"a": None, "b": [None, {"c": None}], "d": 1.5, "e": "nan"}


@pytest.mark.parametrize("command", [["simulate", "--n", "10", "--city", "synthetic"],
                                     ["evaluate", "--table", str(hague_path()), "--models", NB, "--levels", "HTP"]])
def test_an_output_folder_that_is_a_file_is_one_line(tmp_path, capsys, command):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    _one_line_error([*command, "--out", str(blocker)], capsys, "is a file, not a folder")
    assert blocker.read_text() == "x"


@pytest.mark.parametrize("point", [(float("inf"), 60.17, 24.94, 50.0), (0.0, 60.17, 24.94, 1e308),
                                   (0.0, float("nan"), 24.94, 50.0), (0.0, 91.0, 24.94, 50.0), ("x", 60, 24, 5)])
def test_the_streaming_assessor_refuses_bad_points(point):
    from dews.data import DewsDataError
    from dews.stream import Assessor

    a = Assessor()
    a.update((0.0, 60.17, 24.94, 50.0))
    with pytest.raises(DewsDataError, match="point"):
        a.update(point)
