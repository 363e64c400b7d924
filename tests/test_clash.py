"""engine.clash (``explain --why-infeasible``) against brute force on random small programs
(tests/strategies.py: norms with status bodies, action constraints, invariants, effects).

* clashes: each reported set, checked on the rule set itself (a program with only those items,
  no guards), makes the agent infeasible, and leaving out any one member makes it feasible; the
  guarded program means the same as the trimmed rule set on random subsets of items; without
  invariants (then leaving items out never makes an agent infeasible) the sets reported are
  exactly the subset-minimal clashes the brute force finds over all subsets of items, whenever
  the search bounds cannot cut it short; the deletion reference (``reference_clash``) gives a
  minimal clash too.
* repairs: every reported change makes the agent feasible (solved on the changed state), no
  smaller change does, and every change of the smallest size is reported.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine import LimitExceeded, clash
from engine.compiler import GUARDED_KINDS
from engine.facts import read_facts, state_to_text
from engine.limits import Budget, Limits
from strategies import Constraint, Rule, cases
from test_exceptions import ATOMS as EXCEPTION_ATOMS
from test_exceptions import programs as exception_programs
from test_exceptions import render as render_exceptions

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def clashing_cases(draw):
    """A random case, often with extra norms on its actions that fire in its state (about half
    of these agents are infeasible, against one in ten of plain cases)."""
    case = draw(cases(max_rules=4))
    actions = [a.name for a in case.actions]
    extra = []
    for k in range(draw(st.integers(0, 3))):
        conds = tuple((True, f) for f in draw(st.lists(st.sampled_from(sorted(case.facts) or ["q1"]), max_size=1)))
        extra.append(Rule(f"r{5 + k}", (draw(st.sampled_from("OFP")), draw(st.sampled_from(actions))), conds, ()))
    constraints = [Constraint(f"c{3 + k}", (draw(st.sampled_from(actions)),), draw(st.sampled_from([None, *actions])),
                              ()) for k in range(draw(st.integers(0, 1)))]
    return replace(case, rules=case.rules + tuple(extra), constraints=case.constraints + tuple(constraints))


def items_of(program) -> list[str]:
    return [item.name for item in program.normfile.items if isinstance(item, GUARDED_KINDS)]


def feasible_with(program, state, agent: str, names) -> bool:
    """Solved on the rule set with only these norms, constraints and invariants (no guards)."""
    return clash.with_only(program, names).solve(state, mode="cas", agents=[agent], limit=1)[agent].feasible


def infeasible_agents(program, state) -> list[str]:
    answer = program.solve(state, mode="cas", limit=1)
    return [agent for agent, result in answer.agents.items() if not result.feasible]


def one_minimal(program, state, agent: str, names: list[str]) -> bool:
    return not feasible_with(program, state, agent, names) and all(
        feasible_with(program, state, agent, [n for n in names if n != m]) for m in names)


@SETTINGS
@given(clashing_cases(), st.randoms(use_true_random=False))
def test_clashes_are_minimal_and_match_brute_force(case, rnd):
    program = engine.load(case.text)
    names = items_of(program)
    infeasible = infeasible_agents(program, case.state)
    for agent in program.solve(case.state, mode="cas", limit=1).agents:
        guarded = clash.guarded_program(program, case.state, agent, False, Budget(program.limits))
        for _ in range(4):  # the guards switch items exactly as leaving them out of the file does
            subset = [n for n in names if rnd.random() < 0.5]
            assert (guarded.clash(subset) is None) == feasible_with(program, case.state, agent, subset), subset
        if agent not in infeasible:
            continue
        found = clash.minimal_clashes(program, case.state, agent)
        assert found, "an infeasible agent gets a clash"
        for members in found:
            assert one_minimal(program, case.state, agent, members), members
        assert one_minimal(program, case.state, agent, clash.reference_clash(program, case.state, agent))
        clashing = [set(s) for k in range(len(names) + 1) for s in itertools.combinations(names, k)
                    if guarded.clash(s) is not None]
        minimal = {frozenset(s) for s in clashing if not any(t < s for t in clashing)}
        if not case.invariants:  # without invariants items are monotone: minimal means subset-minimal
            assert {frozenset(m) for m in found} <= minimal
            if len(names) <= 5 and len(minimal) <= clash.MAX_CLASHES:  # the search cannot be cut short
                assert {frozenset(m) for m in found} == minimal


def changed_state(facts: list[str], remove, add) -> str:
    return " ".join(f"{f}." for f in [f for f in facts if f not in remove] + list(add))


def repaired(program, facts: list[str], agent: str, remove, add) -> bool:
    """Feasible on the changed state, the agent still having an action (as the search asks)."""
    result = program.solve(changed_state(facts, remove, add), mode="cas", limit=1).agents.get(agent)
    return result is not None and result.feasible


@SETTINGS
@given(clashing_cases())
def test_repairs_are_the_smallest_changes_by_brute_force(case):
    program = engine.load(case.text)
    facts = [str(f) for f in dict.fromkeys(read_facts(state_to_text(case.state)))]
    additions = [str(a) for a in clash.candidate_additions(program, read_facts(state_to_text(case.state)),
                                                           clash.MAX_ADDITIONS)[0]]
    for agent in infeasible_agents(program, case.state):
        repairs = clash.smallest_repairs(program, case.state, agent)
        for change in repairs.changes:
            assert repaired(program, facts, agent, change.remove, change.add), change
        # none reported: no change at all works, so none of size <= 2 (the brute force's reach)
        size = repairs.changes[0].size if repairs.changes else None
        moves = [("-", f) for f in facts] + [("+", a) for a in additions]
        best = set()
        for k in range(3 if size is None else size + 1):
            for combo in itertools.combinations(moves, k):
                remove = {f for sign, f in combo if sign == "-"}
                add = sorted(f for sign, f in combo if sign == "+")
                if repaired(program, facts, agent, remove, add):
                    assert k == size, f"a change the search missed or a smaller one: {combo}"
                    best.add((tuple(f for f in facts if f in remove), tuple(add)))
        if repairs.complete and repairs.changes:
            assert best == {(c.remove, c.add) for c in repairs.changes}


def test_an_added_fact_repairs_and_a_declared_vocabulary_types_the_candidates():
    rules = """fact operator(O). fact drone(D). fact threat(D, L). fact siren(O). fact level(O, N: int).
action alert(O, D) for operator(O), drone(D) requires siren(O).
norm alert_high: oblige alert(O, D) when operator(O), threat(D, high).
"""
    program = engine.load(rules)
    state = "operator(o1). drone(d1). threat(d1, high). level(o1, 3)."
    repairs = clash.smallest_repairs(program, state, "o1")
    assert {(c.remove, c.add) for c in repairs.changes} == {(("threat(d1,high)",), ()), ((), ("siren(o1)",))}
    additions, (note,) = clash.candidate_additions(program, read_facts(state), clash.MAX_ADDITIONS)
    assert "the declared facts" in note
    assert all(a.arguments[1].type.name == "Number" for a in additions if a.name == "level")


def test_the_candidate_cap_skips_whole_predicates_and_says_so():
    program = engine.load("action a(X) for agent(X) requires p(X, X, X).\n"
                          "norm n: oblige a(X) when agent(X), q(X).\n")
    state = "agent(x1). agent(x2). agent(x3). q(x1)."
    additions, (note,) = clash.candidate_additions(program, read_facts(state), 5)
    assert {a.name for a in additions} == {"q"} and "not over p/3 (27)" in note and "cap of 5" in note
    repairs = clash.smallest_repairs(program, state, "x1", max_additions=5)
    assert {(c.remove, c.add) for c in repairs.changes} == {(("q(x1)",), ())}


JOINT_RULES = """action alert(O, D) for operator(O), drone(D).
norm alert_high: oblige alert(O, D) when operator(O), threat(D, high).
norm no_alert_quiet: forbid alert(O, D) when operator(O), drone(D), quiet.
constraint one_alert: never do alert(P1, D), do alert(P2, D), P1 != P2.
"""


def test_joint_mode_finds_every_clash_and_the_repairs():
    program = engine.load(JOINT_RULES)
    state = "operator(o1). operator(o2). drone(d1). threat(d1, high). quiet."
    found = clash.minimal_clashes(program, state, "joint", joint=True)
    assert sorted(found) == [["alert_high", "no_alert_quiet"], ["alert_high", "one_alert"]]
    repairs = clash.smallest_repairs(program, state, "joint", joint=True)
    assert [(c.remove, c.add) for c in repairs.changes] == [(("threat(d1,high)",), ())]


def test_the_searches_keep_the_request_limits():
    program = engine.load(JOINT_RULES)
    state = "operator(o1). operator(o2). drone(d1). threat(d1, high)."
    for search in (clash.minimal_clashes, clash.smallest_repairs):
        with pytest.raises(LimitExceeded, match="ground rules"):
            search(program, state, "joint", True, Budget(Limits(max_ground_rules=3)))


def test_leaving_out_an_exception_leaves_out_its_override():
    """`e overrides n1` compiles to a definition read by n1: switched off, e no longer silences
    n1, so n1 and n2 clash (and the trimmed rule set, with e and its definition gone, agrees)."""
    program = engine.load("""action a(X) for agent(X).
action c(X) for agent(X).
norm n1: forbid a(X) when agent(X).
norm e overrides n1: permit a(X) when agent(X), r.
norm n2: oblige a(X) when agent(X), q.
norm n5: oblige c(X) when agent(X).
norm n6: forbid c(X) when agent(X).
""")
    state = "agent(x). q. r."
    guarded = clash.guarded_program(program, state, "x", False, Budget(program.limits))
    assert guarded.clash(["n1", "n2"]) == ["n1", "n2"] and not feasible_with(program, state, "x", ["n1", "n2"])
    assert guarded.clash(["n1", "n2", "e"]) is None and feasible_with(program, state, "x", ["n1", "n2", "e"])
    assert clash.minimal_clashes(program, state, "x") == [["n5", "n6"]]


@SETTINGS
@given(exception_programs(), st.sets(st.sampled_from(EXCEPTION_ATOMS)))
def test_guards_mean_leaving_out_on_random_exceptions_and_closed_actions(program_parts, facts):
    """tests/test_exceptions.py's random programs (overrides, closed actions): the guards switch
    a norm with its override and its grant, as leaving it out of the source does (the norm's
    line gone, the overrides naming it dropped, the action open without its closed-world norm)."""
    closed, norms = program_parts
    program = engine.load(render_exceptions(closed, norms))
    state = "agent(x0). " + " ".join(f"{atom}(x0)." for atom in sorted(facts))
    guarded = clash.guarded_program(program, state, "x0", False, Budget(program.limits))
    names = items_of(program)
    for subset in (set(s) for k in range(len(names) + 1) for s in itertools.combinations(names, k)):
        kept = [(name, op, body, tuple(o for o in over if o in subset))
                for name, op, body, over in norms if name in subset]
        source = render_exceptions(closed and "a_closed_world" in subset, kept)
        feasible = engine.load(source).solve(state, mode="cas", agents=["x0"], limit=1)["x0"].feasible
        assert (guarded.clash(subset) is None) == feasible, (subset, source)
