"""`guardian norms diff`: the differences two rule sets make, each with its smallest state
(checked against every smaller state) and the norm responsible."""

import itertools
import json

import pytest

import engine
from engine import semantic_diff
from engine.cli import main
from engine.facts import read_facts

OLD = """action intercept(O, D) for operator(O), drone(D).
action warn(O, D) for operator(O), drone(D).
norm police_only "Only the police intercept":
    forbid intercept(O, D) when operator(O), drone(D), not role(O, police).
"""
NEW = OLD + """norm no_intercept_crowd "Not over a crowd":
    forbid intercept(O, D) when operator(O), over_crowd(D).
"""
DOMAIN = "operator(p1). role(p1, police). drone(d1). over_crowd(d1). quiet.\n"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture()
def files(tmp_path):
    (tmp_path / "old.norms").write_text(OLD)
    (tmp_path / "new.norms").write_text(NEW)
    (tmp_path / "domain.lp").write_text(DOMAIN)
    return tmp_path


def available(program, facts, action):
    text = "\n".join(f"{f}." for f in facts)
    return any(action in cas for result in program.solve(text, mode="cas").agents.values() for cas in result.cas)


def test_the_witness_is_a_smallest_state_and_names_the_norm(files):
    old, new = engine.load(files / "old.norms"), engine.load(files / "new.norms")
    differences, searched = semantic_diff.compare(old, new, semantic_diff.domain_states(files / "domain.lp", 512))
    (difference,) = differences
    assert searched == 32 and difference.kind == "only-old" and difference.action == "intercept(p1,d1)"
    assert "no_intercept_crowd" in difference.reasons[0] and "O=p1, D=d1" in difference.reasons[0]
    witness = difference.state
    assert available(old, witness, "intercept(p1,d1)") and not available(new, witness, "intercept(p1,d1)")
    facts = [str(symbol) for symbol in read_facts(DOMAIN)]
    for size in range(len(witness)):
        for smaller in itertools.combinations(facts, size):
            assert available(old, smaller, "intercept(p1,d1)") == available(new, smaller, "intercept(p1,d1)")


def test_cli_text_json_and_exit_codes(files, capsys):
    code, out, _ = run(capsys, "norms", "diff", files / "old.norms", files / "new.norms", "--domain", files / "domain.lp")
    assert code == 1 and "intercept(p1,d1) is available under" in out and "1 difference(s) in 32 state(s)" in out
    code, out, _ = run(capsys, "norms", "diff", files / "old.norms", files / "old.norms", "--domain",
                       files / "domain.lp", "--format", "json")
    data = json.loads(out)
    assert code == 0 and data["differences"] == [] and data["states_searched"] == 32
    code, out, _ = run(capsys, "norms", "diff", files / "old.norms", files / "new.norms", "--domain",
                       files / "domain.lp", "--max-states", "8")
    assert code == 0 and "in 8 state(s)" in out  # the witness has 4 facts: not among the first 8 states


def test_feasibility_differences(files, capsys):
    (files / "strict.norms").write_text(OLD + "norm must_warn: oblige warn(O, D) when operator(O), drone(D).\n"
                                        "norm quiet_hours: forbid warn(O, D) when operator(O), drone(D), quiet.\n")
    code, out, _ = run(capsys, "norms", "diff", files / "old.norms", files / "strict.norms", "--domain",
                       files / "domain.lp", "--format", "json")
    kinds = {d["kind"]: d for d in json.loads(out)["differences"]}
    assert code == 1 and kinds["feasible-old"]["state"] == ["operator(p1)", "drone(d1)", "quiet"]
    assert "must_warn" in kinds["feasible-old"]["reasons"][0] and "quiet_hours" in kinds["feasible-old"]["reasons"][0]


def test_a_folder_of_states(files, capsys):
    folder = files / "states"
    folder.mkdir()
    (folder / "a.lp").write_text("operator(p1). role(p1, police). drone(d1).\n")
    (folder / "b.json").write_text(json.dumps({"operator": [["p1"]], "role": [["p1", "police"]],
                                               "drone": [["d1"]], "over_crowd": [["d1"]]}))
    code, out, _ = run(capsys, "norms", "diff", files / "old.norms", files / "new.norms", "--states", folder)
    assert code == 1 and "1 difference(s) in 2 state(s)" in out


@pytest.mark.parametrize("extra, words", [
    (["--states", "nowhere"], "not a folder"),
    (["--domain", "big.lp"], "at most 24"),
    (["--domain", "missing.lp"], "state file not found"),
])
def test_bad_input(files, capsys, extra, words):
    (files / "big.lp").write_text(" ".join(f"p({i})." for i in range(30)))
    argv = [a if a not in ("nowhere", "big.lp", "missing.lp") else files / a for a in extra]
    code, out, err = run(capsys, "norms", "diff", files / "old.norms", files / "new.norms", *argv, "--format", "json")
    assert code == 2 and words in err and json.loads(out)["error"] == "bad input"
