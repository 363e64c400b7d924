"""The CLI contract: exit 0 when answered, 2 on bad input, JSON shapes as documented."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from engine.cli import main

NORMS = """action a(X) for p(X) requires q(X).
action b(X) for p(X).
norm n1 "must do a": oblige a(X) when p(X), r(X).
norm n2 "no b when r": forbid b(X) when r(X).
"""


@pytest.fixture()
def files(tmp_path):
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"p": [["x"], ["y"]], "q": [["x"]], "r": [["y"]]}))
    return norms, state


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_solve_json_contract(files, capsys):
    norms, state = files
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["mode"] == "cas"
    x, y = data["agents"]["x"], data["agents"]["y"]
    assert set(x) >= {"feasible", "lss", "cas", "status_sets", "reason"}
    assert x["feasible"] and x["cas"] == [[], ["a(x)"], ["a(x)", "b(x)"], ["b(x)"]]
    assert not y["feasible"] and y["lss"] is None and "n1" in y["reason"]


def test_solve_text_output_names_the_norms(files, capsys):
    norms, state = files
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "lss", "--agent", "y")
    assert code == 0 and "INFEASIBLE" in out and "must do a" in out


def test_lp_state_and_full_mode(files, capsys, tmp_path):
    norms, _ = files
    state = tmp_path / "s.lp"
    state.write_text("p(x). q(x).\n")
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "full", "--format", "json")
    sets = json.loads(out)["agents"]["x"]["status_sets"]
    assert code == 0 and ["Do a(x)", "P a(x)"] in sets and [] in sets


def test_check_mode(files, capsys, tmp_path):
    norms, state = files
    status_set = tmp_path / "ss.txt"
    status_set.write_text("Do b(y)  # forbidden\nP b(y)\n")
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--mode", "check", "--status-set", status_set,
                       "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["mode"] == "check" and not data["feasible"]
    assert {v["condition"] for v in data["violations"]} == {6}


def test_param_override(tmp_path, capsys):
    norms = tmp_path / "p.norms"
    norms.write_text("param t = 5.\naction a(X) for v(X, V).\nnorm n: forbid a(X) when v(X, V), V > t.\n")
    state = tmp_path / "s.json"
    state.write_text('{"v": [["x", 7]]}')
    _, out, _ = run(capsys, "solve", norms, "--state", state, "--param", "t=9", "--format", "json")
    assert json.loads(out)["agents"]["x"]["cas"] == [[], ["a(x)"]]


@pytest.mark.parametrize("argv, needle", [
    (["solve", "{norms}", "--state", "{missing}"], "state file not found"),
    (["solve", "{norms}", "--state", "{state}", "--param", "oops"], "name=value"),
    (["solve", "{norms}", "--state", "{state}", "--param", "nope=1"], "unknown param"),
    (["solve", "{norms}", "--state", "{state}", "--mode", "check"], "--status-set"),
    (["norms", "check", "{broken}"], "error:"),
])
def test_bad_input_exits_2_with_a_message(files, capsys, tmp_path, argv, needle):
    norms, state = files
    broken = tmp_path / "broken.norms"
    broken.write_text("norm n: forbid a(X) when p(X)\n")
    fill = {"norms": norms, "state": state, "missing": tmp_path / "no.json", "broken": broken}
    code, _, err = run(capsys, *[a.format(**fill) for a in argv])
    assert code == 2 and needle in err and "Traceback" not in err


def test_argparse_errors_exit_2(files):
    norms, state = files
    with pytest.raises(SystemExit) as info:
        main(["solve", str(norms), "--state", str(state), "--limit", "0"])
    assert info.value.code == 2


def test_norms_check_and_compile(files, capsys):
    norms, _ = files
    code, out, _ = run(capsys, "norms", "check", norms, "--format", "json")
    assert code == 0 and json.loads(out)["counts"]["norms"] == 2
    code, out, _ = run(capsys, "norms", "compile", norms)
    assert code == 0 and "_fire(n1,X,o,a(X),(X,)) :- p(X), r(X), _solving(X)." in out


def test_python_dash_m_engine_and_console_script(files):
    norms, state = files
    result = subprocess.run([sys.executable, "-m", "engine", "solve", str(norms), "--state", str(state),
                             "--format", "json"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and json.loads(result.stdout)["agents"]["x"]["feasible"]


def test_demo_runs_the_shipped_scenario(capsys):
    code, out, _ = run(capsys, "demo")
    assert code == 0 and "agent b1" in out and "concurrent action sets" in out
    assert Path(__file__).parents[1].joinpath("norms", "guardian.norms").is_file()
