"""Norm metadata: parsed and checked, shown in explanations, kept by fmt, linted, and
`--valid-on` keeping only the norms in force on a date."""

import json

import pytest

import engine
from engine.cli import main
from engine.fmt import format_text
from engine.language.parser import parse_text

RULES = """action intercept(O, D) for operator(O), drone(D).
norm old_rule "Police only (old act)" with article "12", jurisdiction "NL", valid_to "2026-12-31":
    forbid intercept(O, D) when operator(O), drone(D), not role(O, police).
norm new_rule "Nobody intercepts (new act)" with article "3(1)", valid_from "2027-01-01":
    forbid intercept(O, D) when operator(O), drone(D).
norm emergency overrides new_rule:
    permit intercept(O, D) when emergency.
"""
STATE = "operator(p1). role(p1, police). operator(m1). drone(d1)."


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("day, p1, m1", [
    ("2026-12-31", True, False),   # the old act: police only
    ("2027-01-01", False, False),  # the new act: nobody
    (None, False, False),          # every norm
])
def test_valid_on_keeps_the_norms_in_force(day, p1, m1):
    from datetime import date

    program = engine.load(RULES, valid_on=date.fromisoformat(day) if day else None)
    answer = program.solve(STATE, mode="cas")
    assert (["intercept(p1,d1)"] in answer["p1"].cas) == p1 and (["intercept(m1,d1)"] in answer["m1"].cas) == m1


def test_an_exception_to_a_norm_not_in_force_is_dropped_with_it():
    from datetime import date

    program = engine.load(RULES, valid_on=date(2026, 1, 1))  # new_rule not yet in force: no error
    answer = program.solve(STATE + " emergency.", mode="lss")
    assert answer["p1"].lss == ["P intercept(p1,d1)"]
    assert not answer["m1"].feasible and "old_rule" in answer["m1"].reason  # emergency overrides only new_rule


def test_explanations_show_the_metadata(tmp_path, capsys):
    norms, state = tmp_path / "r.norms", tmp_path / "s.lp"
    norms.write_text(RULES)
    state.write_text(STATE + "\n")
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why-not", "intercept(p1,d1)", "--valid-on",
                       "2027-06-01")
    assert code == 0 and '"Nobody intercepts (new act)" [article 3(1), valid 2027-01-01 to ...]' in out
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why", "F intercept(m1,d1)", "--format", "json")
    metadata = {r["rule"]: r["metadata"] for r in json.loads(out)["reasons"]}
    assert metadata["old_rule"] == {"article": "12", "jurisdiction": "NL", "valid_to": "2026-12-31"}


def test_fmt_keeps_metadata_and_lint_finds_a_norm_never_valid(tmp_path, capsys):
    assert parse_text(format_text(RULES)) == parse_text(RULES)
    path = tmp_path / "r.norms"
    path.write_text(RULES.replace('valid_to "2026-12-31"', 'valid_from "2027-01-01", valid_to "2026-12-31"'))
    code, out, _ = run(capsys, "norms", "lint", path)
    assert code == 1 and "[never-valid]" in out


@pytest.mark.parametrize("text, words", [
    ('norm n with artcle "4": forbid a(X).', "unknown metadata 'artcle'"),
    ('norm n with valid_to "2027-13-01": forbid a(X).', "'2027-13-01' is not a date"),
    ('norm n with valid_to "27-01-01": forbid a(X).', "is not a date"),
    ('norm n with article "1", article "2": forbid a(X).', "metadata 'article' is given twice"),
])
def test_bad_metadata(tmp_path, capsys, text, words):
    path = tmp_path / "r.norms"
    path.write_text("action a(X) for p(X).\n" + text + "\n")
    code, _, err = run(capsys, "norms", "check", path)
    assert code == 2 and words in err and f"{path}:2:" in err


def test_a_bad_valid_on_date(tmp_path, capsys):
    path = tmp_path / "r.norms"
    path.write_text(RULES)
    code, out, err = run(capsys, "norms", "check", path, "--valid-on", "2027-6-1", "--format", "json")
    assert code == 2 and "expected a date YYYY-MM-DD" in err and json.loads(out)["error"] == "bad input"
