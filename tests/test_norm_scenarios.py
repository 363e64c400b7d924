"""`guardian norms test`: the shipped scenario tests pass, every expectation kind can fail with
words that say why, and a bad test file is one line with file:line:col and exit 2."""

import json
from pathlib import Path

import pytest

from engine import scenarios
from engine.cli import main

NORMS = Path(__file__).resolve().parents[1] / "norms"

RULES = """param limit = 3.
action go(A) for agent(A).
action stay(A) for agent(A).
norm no_go "No going when blocked": forbid go(A) when agent(A), blocked(A).
norm must_stay "Stay when told": oblige stay(A) when agent(A), told(A).
norm no_stay_far "No staying far away": forbid stay(A) when agent(A), far(A, D), D > limit.
objective moves "Moves": minimize count { done go(A), agent(A) }.
"""


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path, test_text, rules=RULES):
    (tmp_path / "r.norms").write_text(rules)
    path = tmp_path / "r.test"
    path.write_text(test_text)
    return path


def outcomes(path):
    return scenarios.run_file(scenarios.read_test_file(path))


def test_the_shipped_scenarios_pass():
    found, _ = scenarios.run_paths([NORMS], report=lambda line: None)
    failed = [o for o in found if not o.passed]
    assert found and not failed, [o.to_dict() for o in failed]


def test_every_shipped_rule_set_has_scenarios():
    tested = {rules.name for path in scenarios.test_files([NORMS])
              for rules in scenarios.read_test_file(path).rules}
    assert tested == {p.name for p in NORMS.glob("*.norms")}


PASSING = """
scenario free "A free agent may go or stay"
  state agent(a).
  expect a feasible
  expect a available go(a)
  expect exactly 4 cas of a
  expect some cas of a contain go(a)
  expect exactly 2 cas of a contain go(a)
  expect some cas of a exclude go(a)
  expect exactly 25 status sets of a
  expect exactly 20 status sets of a exclude F go(a)
  expect a lss excludes F go(a)
  expect a poss moves = 0

scenario blocked "Blocked: going is forbidden"
  state agent(a). blocked(a).
  expect a unavailable go(a)
  expect none cas of a contain go(a)
  expect all status sets of a contain F go(a)
  expect a lss contains F go(a)

scenario clash "Told to stay, but far away: infeasible"
  state agent(a). told(a). far(a, 5).
  expect a infeasible

scenario near "With limit = 9 the clash is gone"
  state agent(a). told(a). far(a, 5).
  param limit = 9
  expect a feasible
  expect all cas of a contain stay(a)
"""


def test_every_expectation_kind_passes_where_it_holds(tmp_path):
    found = outcomes(write(tmp_path, PASSING))
    assert [o.passed for o in found] == [True] * 4, [o.to_dict() for o in found]


@pytest.mark.parametrize("expectation, words", [
    ("expect a infeasible", "the agent is feasible"),
    ("expect a unavailable go(a)", "go(a) is in a CAS"),
    ("expect exactly 3 cas of a", "there are 4 CASs"),
    ("expect all cas of a contain go(a)", "2 of the 4 CASs contain go(a)"),
    ("expect none cas of a contain go(a)", "2 of the 4 CASs contain go(a)"),
    ("expect some cas of a contain stay(b)", "0 of the 4 CASs contain stay(b)"),
    ("expect exactly 1 cas of a contain go(a)", "2 of the 4 CASs contain go(a)"),
    ("expect all status sets of a contain F go(a)", "feasible status sets contain F go(a)"),
    ("expect a lss contains F go(a)", "F go(a) is not in the least status set"),
    ("expect a poss moves = 1", "the POSS has moves = 0"),
    ("expect a poss speed = 1", "no objective named 'speed'"),
])
def test_each_expectation_can_fail(tmp_path, expectation, words):
    path = write(tmp_path, f"scenario s\n  state agent(a).\n  {expectation}\n")
    (outcome,) = outcomes(path)
    assert not outcome.passed and words in outcome.failures[0] and outcome.failures[0].startswith("line 3:")


def test_joint_scenarios_name_the_agent_joint(tmp_path):
    path = write(tmp_path, "scenario s\n  state agent(a). agent(b). blocked(b).\n  joint\n"
                           "  expect joint feasible\n  expect some cas of joint contain go(a)\n"
                           "  expect none cas of joint contain go(b)\n  expect exactly 8 cas of joint\n")
    (outcome,) = outcomes(path)
    assert outcome.passed, outcome.to_dict()


def test_an_infeasible_agent_fails_cas_expectations_in_words(tmp_path):
    path = write(tmp_path, "scenario s\n  state agent(a). told(a). far(a, 5).\n  expect a available stay(a)\n")
    (outcome,) = outcomes(path)
    assert "the agent is infeasible" in outcome.failures[0]


def test_cli_report_and_exit_codes(tmp_path, capsys):
    good = write(tmp_path, PASSING)
    code, out, _ = run(capsys, "norms", "test", good)
    assert code == 0 and "r.test::free PASSED" in out and "==== 4 passed in" in out
    bad = tmp_path / "r.test"
    bad.write_text("scenario s\n  state agent(a).\n  expect a infeasible\n")
    code, out, _ = run(capsys, "norms", "test", bad)
    assert code == 1 and "FAILED" in out and "1 failed" in out and f"FAILED {bad}:1::s" in out
    code, out, _ = run(capsys, "norms", "test", bad, "--format", "json")
    data = json.loads(out)
    assert code == 1 and data["passed"] == 0 and data["scenarios"][0]["failures"]


def test_a_scenario_that_cannot_run_is_an_error(tmp_path, capsys):
    path = write(tmp_path, "scenario s\n  state agent(a).\n  expect nobody feasible\n")
    code, out, _ = run(capsys, "norms", "test", path)
    assert code == 1 and "ERROR" in out and "1 errors" in out


@pytest.mark.parametrize("text, words", [
    ("expect a feasible\n", ":1:1: 'expect' outside a scenario"),
    ("scenario s\n  stat agent(a).\n  expect a feasible\n", ":2:3: unknown word 'stat': did you mean 'state'?"),
    ("scenario s\n  state agent(a).\n  expect a flies\n", ":3:3: cannot read this expectation"),
    ("scenario s\n  state agent(A).\n  expect a feasible\n", "no variables"),
    ("scenario s\n  state agent(a).\n", ":1:1: scenario 's' expects nothing"),
    ("scenario s\n  state agent(a).\n  expect all cas of a\n", "needs `contain ATOM`"),
    ("scenario s\n  state agent(a).\n  expect all status sets of a contain go(a)\n", "a status atom starts with"),
    ("scenario s\n  state missing.lp\n  expect a feasible\n", ":2:3: state file not found"),
    ("scenario s\n  state agent(a).\n  drop told(a).\n  expect a feasible\n", ":3:3: drop told(a): no such fact"),
    ("scenario s\n  state agent(a).\n  param limit = x\n  expect a feasible\n", "param 'limit' needs a number"),
    ("rules nowhere.norms\nscenario s\n  state agent(a).\n  expect a feasible\n", "does not exist"),
    ("", ":1:1: no scenario in the file"),
])
def test_bad_test_files_are_one_line_and_exit_2(tmp_path, capsys, text, words):
    path = write(tmp_path, text)
    code, out, err = run(capsys, "norms", "test", path, "--format", "json")
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert json.loads(out)["error"] == "bad input"


def test_a_path_that_is_not_a_test_file(tmp_path, capsys):
    code, _, err = run(capsys, "norms", "test", tmp_path / "x.norms")
    assert code == 2 and "not a folder or a `.test` file" in err


def test_states_are_checked_against_the_declared_vocabulary(tmp_path):
    rules = "fact agent(A).\nfact blocked(A).\n" + RULES.replace("far(A, D), D > limit", "blocked(A)") \
        .replace("told(A)", "blocked(A)")
    path = write(tmp_path, "scenario s\n  state agent(a). blokced(a).\n  expect a feasible\n", rules)
    (outcome,) = outcomes(path)
    assert outcome.error and "unknown predicate 'blokced'" in outcome.error and "did you mean 'blocked'" in outcome.error
