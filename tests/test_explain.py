"""`guardian explain` (why / why-not / why-infeasible), provenance in `solve --format json`, and
`solve`'s exit status 4 on an infeasible agent. Small rule sets, each reason checked by name."""

import itertools
import json
from pathlib import Path

import pytest

import engine
from engine import explain
from engine.clash import reference_clash
from engine.cli import main
from engine.limits import Limits

NORMS = Path(__file__).resolve().parents[1] / "norms"

RULES = """action jam(O, D) for operator(O), drone(D) requires jammer(O), not grounded(D).
action alert(O, D) for operator(O), drone(D).
action track(O, D) for operator(O), drone(D).
norm no_jam_crowd "No jamming over a crowd": forbid jam(O, D) when operator(O), over_crowd(D).
norm alert_high "Alert on a high threat": oblige alert(O, D) when operator(O), threat(D, high).
norm no_alert_quiet "No alerts in quiet hours": forbid alert(O, D) when operator(O), drone(D), quiet.
constraint one_response "One response per drone": never do alert(O, D), do track(O, D).
"""


@pytest.fixture()
def program(tmp_path):
    path = tmp_path / "r.norms"
    path.write_text(RULES)
    return engine.load(path)


def reasons(result, kind):
    return [r for r in result.reasons if r["kind"] == kind]


def test_why_cites_the_norm_with_its_binding_and_line(program):
    result = explain.why(program, "operator(o1). drone(d1). over_crowd(d1).", "F jam(o1,d1)")
    (rule,) = reasons(result, "rule")
    assert result.holds and rule["rule"] == "no_jam_crowd" and rule["line"] == 4
    assert rule["bindings"] == {"O": "o1", "D": "d1"} and "No jamming over a crowd" in rule["text"]


def test_why_of_an_atom_the_closure_adds(program):
    result = explain.why(program, "operator(o1). drone(d1). threat(d1, high).", "Do alert(o1,d1)")
    assert result.holds and reasons(result, "rule")[0]["via"] == "O"


def test_why_of_an_atom_not_derived(program):
    result = explain.why(program, "operator(o1). drone(d1).", "F jam(o1,d1)")
    assert not result.holds and reasons(result, "not-derived")


def test_why_not_names_the_missing_fact_of_a_precondition(program):
    result = explain.why_not(program, "operator(o1). drone(d1).", "jam(o1,d1)")
    (failed,) = reasons(result, "precondition")
    assert "requires jammer(o1)" in failed["text"] and "the state lacks jammer(o1)" in failed["text"]


def test_why_not_names_the_fact_that_must_be_absent(program):
    result = explain.why_not(program, "operator(o1). drone(d1). jammer(o1). grounded(d1).", "jam(o1,d1)")
    assert "the state holds grounded(d1)" in reasons(result, "precondition")[0]["text"]


def test_why_not_outside_the_domain(program):
    result = explain.why_not(program, "operator(o1). drone(d1).", "jam(o1,d2)")
    assert "not an action in this state" in reasons(result, "not-an-action")[0]["text"]
    assert "drone(d2)" in result.reasons[0]["text"]


def test_why_not_names_the_forbidding_norm(program):
    result = explain.why_not(program, "operator(o1). drone(d1). jammer(o1). over_crowd(d1).", "jam(o1,d1)")
    (forbidden,) = reasons(result, "forbidden")
    assert forbidden["rule"] == "no_jam_crowd" and forbidden["bindings"] == {"O": "o1", "D": "d1"}


def test_why_not_names_the_constraint(program):
    result = explain.why_not(program, "operator(o1). drone(d1). threat(d1, high).", "track(o1,d1)")
    (condition,) = reasons(result, "condition")
    assert condition["condition"] == 7 and condition["rule"] == "one_response"


def test_why_not_of_an_available_action(program):
    result = explain.why_not(program, "operator(o1). drone(d1).", "track(o1,d1)")
    assert result.holds and reasons(result, "available")


INFEASIBLE = "operator(o1). drone(d1). threat(d1, high). quiet. jammer(o1)."


def test_why_infeasible_gives_a_minimal_clash_and_state_repairs(program):
    result = explain.why_infeasible(program, INFEASIBLE, "o1")
    assert not result.holds
    assert [r["rules"] for r in reasons(result, "clash")] == [["alert_high", "no_alert_quiet"]]
    changes = {(tuple(r["remove"]), tuple(r["add"])) for r in reasons(result, "repair")}
    assert changes == {(("threat(d1,high)",), ()), (("quiet",), ())}
    assert "- quiet" in result.text() and "20 candidates" in reasons(result, "repair-note")[0]["text"]


def test_the_clash_is_minimal_by_brute_force(program, tmp_path):
    """Every subset of the program's norms and constraints: the agent is infeasible exactly when
    the subset contains the reported clash (it is the only one here), which is also the one the
    deletion reference finds."""
    clash = set(reasons(explain.why_infeasible(program, INFEASIBLE, "o1"), "clash")[0]["rules"])
    assert clash == set(reference_clash(program, INFEASIBLE, "o1"))
    names = ["no_jam_crowd", "alert_high", "no_alert_quiet", "one_response"]
    lines = {name: next(line for line in RULES.splitlines() if f" {name} " in line or f" {name}:" in line)
             for name in names}
    base = "\n".join(line for line in RULES.splitlines() if line.startswith("action"))
    for size in range(len(names) + 1):
        for subset in itertools.combinations(names, size):
            path = tmp_path / "sub.norms"
            path.write_text(base + "\n" + "\n".join(lines[n] for n in subset) + "\n")
            feasible = engine.load(path).solve(INFEASIBLE, mode="cas", agents=["o1"])["o1"].feasible
            assert feasible == (not clash <= set(subset)), subset


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_explain_cli(tmp_path, capsys):
    norms = tmp_path / "r.norms"
    norms.write_text(RULES)
    state = tmp_path / "s.lp"
    state.write_text("operator(o1). drone(d1).\n")
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why-not", "jam(o1,d1)")
    assert code == 0 and "the state lacks jammer(o1)" in out
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why-not", "jam(o1,d1)", "--format", "json")
    assert code == 0 and json.loads(out)["reasons"][0]["kind"] == "precondition"
    state.write_text(INFEASIBLE + "\n")
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why-infeasible", "--agent", "o1")
    assert code == 0 and "alert_high" in out and "no_alert_quiet" in out and "(1 fact): - quiet" in out
    code, out, _ = run(capsys, "explain", norms, "--state", state, "--why-infeasible", "--agent", "o1",
                       "--format", "json")
    repairs = [r for r in json.loads(out)["reasons"] if r["kind"] == "repair"]
    (clash,) = [r for r in json.loads(out)["reasons"] if r["kind"] == "clash"]
    assert [(m["rule"], m["kind"], m["line"]) for m in clash["members"]] == [("alert_high", "norm", 5),
                                                                             ("no_alert_quiet", "norm", 6)]
    assert code == 0 and {"remove": ["quiet"], "add": [], "size": 1} in [
        {k: r[k] for k in ("remove", "add", "size")} for r in repairs]
    code, out, err = run(capsys, "explain", norms, "--state", state, "--why-infeasible", "--agent", "o9")
    assert code == 2 and "o9" in err


@pytest.mark.parametrize("argv, words", [
    (["--why", "X jam(o1,d1)"], "a status atom starts with F, P, O or Do"),
    (["--why-not", "Jam"], "is not a ground action"),
    (["--why-not", "fly(o1)"], "fly/1 is not a declared action"),
    (["--why-infeasible"], "--why-infeasible needs --agent"),
])
def test_explain_bad_input(tmp_path, capsys, argv, words):
    norms = tmp_path / "r.norms"
    norms.write_text(RULES)
    state = tmp_path / "s.lp"
    state.write_text("operator(o1). drone(d1).\n")
    code, out, err = run(capsys, "explain", norms, "--state", state, *argv, "--format", "json")
    assert code == 2 and words in err and json.loads(out)["error"] == "bad input"


def test_solve_json_carries_provenance_and_exits_4_when_infeasible(tmp_path, capsys):
    norms = tmp_path / "r.norms"
    norms.write_text(RULES)
    state = tmp_path / "s.lp"
    state.write_text("operator(o1). drone(d1). over_crowd(d1). jammer(o1).\n")
    code, out, _ = run(capsys, "solve", norms, "--state", state, "--format", "json", "--mode", "lss")
    (cited,) = json.loads(out)["agents"]["o1"]["provenance"]["F jam(o1,d1)"]
    assert code == 0 and cited["rule"] == "no_jam_crowd" and cited["file"].endswith("r.norms")
    assert cited["line"] == 4 and cited["bindings"] == {"O": "o1", "D": "d1"} and cited["title"]
    state.write_text(INFEASIBLE + "\n")
    assert run(capsys, "solve", norms, "--state", state)[0] == 4


def test_the_clash_stands_when_the_repair_search_passes_a_limit(program):
    """One budget for the whole answer: the repair search (bigger than the clash search here)
    stops at the ground-rule bound and says so; the clash is still given."""
    program.limits = Limits(max_ground_rules=120)
    result = explain.why_infeasible(program, INFEASIBLE, "o1")
    assert [r["rules"] for r in reasons(result, "clash")] == [["alert_high", "no_alert_quiet"]]
    assert not reasons(result, "repair")
    assert "not searched to the end: grounding exceeded 120 ground rules" in reasons(result, "repair-note")[0]["text"]


def test_why_infeasible_on_a_state_with_many_cass(program):
    """Each solve under assumptions stops at its first model: 25 operators and drones give the
    agent about 2**50 CASs once a member is left out (enumerating them would never end)."""
    state = " ".join(f"operator(o{i}). jammer(o{i}). drone(d{i}). threat(d{i}, high)." for i in range(25)) + " quiet."
    result = explain.why_infeasible(program, state, "o1")
    assert [r["rules"] for r in reasons(result, "clash")] == [["alert_high", "no_alert_quiet"]]
    assert [(r["remove"], r["add"]) for r in reasons(result, "repair")] == [(["quiet"], [])]
