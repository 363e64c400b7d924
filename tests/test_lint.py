"""`guardian norms lint` and the `fact` vocabulary: each check finds its mistake and stays quiet
on the corrected rule set; the shipped rule sets lint clean."""

import json
from pathlib import Path

import pytest

from engine.cli import main
from engine.lint import lint_file

NORMS = Path(__file__).resolve().parents[1] / "norms"

BASE = """fact operator(O: symbol).
fact drone(D: symbol).
fact threat_score(D, S: int).
fact over_crowd(D).
action jam(O, D) for operator(O), drone(D).
action intercept(O, D) for operator(O), drone(D).
"""


def lint(tmp_path, text, name="t.norms"):
    path = tmp_path / name
    path.write_text(text)
    return lint_file(path)


def codes(result):
    return [f.code for f in result.findings if f.severity != "note"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("name", sorted(p.name for p in NORMS.glob("*.norms")))
def test_shipped_rule_sets_lint_clean(name):
    assert codes(lint_file(NORMS / name)) == []


@pytest.mark.parametrize("body, code", [
    ("norm n: forbid jam(O, D) when over_crwod(D).", "unknown-predicate"),
    ("norm n: forbid jam(O, D) when threat_score(D, S).", "unused-variable"),
    ("norm n: forbid jam(O, D) when over_crowd(D), not over_crowd(D).", "never-fires"),
    ("param p = 3.\nnorm n: forbid jam(O, D) when over_crowd(D), p > 5.", "never-fires"),
    ("param unused = 3.\nnorm n: forbid jam(O, D) when over_crowd(D).", "unused-param"),
    ("norm n: permit intercept(U, D) when threat_score(D, S), S >= 70.", "permit-no-effect"),
    ("norm n: forbid jam(O, D) when drone(D).\nnorm m: permit jam(O, D) when over_crowd(D).", "permit-vs-forbid"),
    ("norm n: forbid jam(O, D) when over_crowd(D).\nnorm m: oblige jam(O, D) when drone(D).",
     "obligation-conflict"),
    ("constraint c: never do intercept(P1, D), do intercept(P2, D), P1 != P2.", "cross-agent"),
    ("norm n: forbid jam(O, D) when over_crowd(D).\nnorm m: forbid jam(X, Y) when over_crowd(Y).",
     "duplicate-norm"),
    ("norm n: forbid jam(O, D) when over_crowd(D).\nnorm m: forbid jam(O, D) when over_crowd(D), drone(D).",
     "shadowed-norm"),
    ("norm forbid: forbid jam(O, D) when over_crowd(D).", "reserved-name"),
])
def test_each_check_finds_its_mistake(tmp_path, body, code):
    result = lint(tmp_path, BASE + body + "\n")
    assert code in codes(result)
    finding = next(f for f in result.findings if f.code == code)
    assert finding.span is not None and finding.span.line > 0 and finding.hint


@pytest.mark.parametrize("body", [
    "norm n: forbid jam(O, D) when over_crowd(D).",
    "param p = 70.\nnorm n: forbid intercept(U, D) when threat_score(D, S), S < p.",
    "norm n: forbid jam(O, D) when over_crowd(D).\nnorm m: oblige jam(O, D) when drone(D), not over_crowd(D).",
    "norm n: forbid jam(O, D) when threat_score(D, S), S < 50.\nnorm m: permit jam(O, D) when threat_score(D, T), T >= 50.",
    "constraint c: never do intercept(P, D1), do intercept(P, D2), D1 != D2.",
])
def test_corrected_rule_sets_are_clean(tmp_path, body):
    assert codes(lint(tmp_path, BASE + body + "\n")) == []


def test_without_vocabulary_a_close_name_is_a_warning_and_a_note_says_why(tmp_path):
    text = ("action jam(O, D) for operator(O), drone(D).\naction intercept(O, D) for operator(O), drone(D).\n"
            "norm n: forbid jam(O, D) when over_crowd(D), drone(D).\n"
            "norm k: oblige intercept(O, D) when over_crowd(D).\n"
            "norm m: forbid jam(O, D) when over_crwod(D).\n")
    result = lint(tmp_path, text)
    assert codes(result) == ["unknown-predicate"]
    assert "over_crowd" in result.findings[-1].hint
    assert any(f.code == "no-vocabulary" for f in result.findings)


def test_every_syntax_error_is_reported_with_did_you_mean(tmp_path):
    text = ("action a(X) for agent(X).\n"
            "nrom n1: forbid a(X).\n"
            "norm n2: forbd a(X).\n"
            "norm n3: forbid a(X) when p(X) q(X).\n")
    result = lint(tmp_path, text)
    syntax = [f for f in result.findings if f.code == "syntax"]
    assert [f.span.line for f in syntax] == [2, 3, 4] and result.refused
    assert "did you mean 'norm'?" in syntax[0].hint and "did you mean 'forbid'?" in syntax[1].hint


def test_every_static_error_is_reported(tmp_path):
    text = ("action a(X) for agent(X).\n"
            "norm n1: forbid b(X) when agent(X).\n"
            "norm n2: forbid a(X) when agent(X), 1.5 > 1.\n"
            "norm n3: forbid a(X) when agent(X), not q(Y).\n")
    result = lint(tmp_path, text)
    assert [f.span.line for f in result.findings if f.code == "check"] == [2, 3, 4]


def test_lint_ignore_comment(tmp_path):
    text = BASE + "# lint: ignore permit-no-effect\nnorm n: permit intercept(U, D) when drone(D).\n"
    assert codes(lint(tmp_path, text)) == []


def test_empty_file(tmp_path):
    assert codes(lint(tmp_path, "# nothing yet\n")) == ["empty-file"]


def test_cli_exit_codes_and_json(tmp_path, capsys):
    clean = tmp_path / "clean.norms"
    clean.write_text(BASE + "norm n: forbid jam(O, D) when over_crowd(D).\n")
    assert run(capsys, "norms", "lint", clean)[0] == 0
    warned = tmp_path / "warned.norms"
    warned.write_text(BASE + "norm n: forbid jam(O, D) when over_crwod(D).\n")
    code, out, _ = run(capsys, "norms", "lint", warned)
    assert code == 1 and f"{warned}:7:31: error:" in out and "did you mean 'over_crowd'?" in out
    code, out, _ = run(capsys, "norms", "lint", warned, "--format", "json")
    data = json.loads(out)
    assert code == 1 and not data["ok"] and data["findings"][-1]["line"] == 7
    broken = tmp_path / "broken.norms"
    broken.write_text("nrom n: forbid a(X).\n")
    assert run(capsys, "norms", "lint", broken)[0] == 2
    code, out, err = run(capsys, "norms", "lint", tmp_path / "missing.norms", "--format", "json")
    assert code == 2 and json.loads(out)["error"] == "bad input" and "no such norm file" in err


# ---------------------------------------------------------------- the fact vocabulary


def test_fact_declarations_parse_and_are_checked(tmp_path, capsys):
    norms = tmp_path / "v.norms"
    norms.write_text(BASE + "norm n: forbid intercept(O, D) when threat_score(D, S), S < 70.\n")
    good = tmp_path / "good.lp"
    good.write_text("operator(p1). drone(d1). threat_score(d1, 40).\n")
    assert run(capsys, "solve", norms, "--state", good)[0] == 0
    for text, words in [("operator(p1).\ndrone(d1). threat_scroe(d1, 40).\n", ":2:12: unknown predicate "
                         "'threat_scroe' (the rule set declares its facts): did you mean 'threat_score'?"),
                        ("operator(p1, x).\n", ":1:1: 'operator' has 2 argument(s) here"),
                        ("drone(d1). threat_score(d1, high).\n", "must be int, got symbol high")]:
        bad = tmp_path / "bad.lp"
        bad.write_text(text)
        code, out, err = run(capsys, "solve", norms, "--state", bad, "--format", "json")
        assert code == 2 and words in err and words in json.loads(out)["message"]
    state = tmp_path / "bad.json"
    state.write_text('{"operator": [["p1"]],\n "drones": [["d1"]]}')
    code, _, err = run(capsys, "solve", norms, "--state", state)
    assert code == 2 and "bad.json:2:2: unknown predicate 'drones'" in err and "'drone'" in err


@pytest.mark.parametrize("text, words", [
    ("fact p(X: itn).\n", "unknown argument type 'itn'"),
    ("fact p(X).\nfact p(Y).\n", "fact p/1 is declared twice"),
    ("action a(X) for agent(X).\nfact a(X).\n", "'a' is an action"),
    ("fact p(X).\naction a(X) for agent(X), p(X, Y).\n", "'p' is used with 2 argument(s)"),
])
def test_bad_fact_declarations(tmp_path, capsys, text, words):
    path = tmp_path / "f.norms"
    path.write_text(text)
    code, _, err = run(capsys, "norms", "check", path)
    assert code == 2 and words in err and err.startswith(f"{path}:")


def test_usage_errors_under_format_json_are_json_too(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["norms", "lint", "--format", "json"])
    out, err = capsys.readouterr()
    assert exit_.value.code == 2 and json.loads(out)["message"].startswith("the following arguments are required")
    assert "usage:" in err
    with pytest.raises(SystemExit):
        main(["norms", "lint"])
    out, _ = capsys.readouterr()
    assert out == ""  # text mode: the usage on stderr only
