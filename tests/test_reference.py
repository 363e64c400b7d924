"""Unit tests of engine.reference on hand-built ground programs (Definition 4.1, Algorithms 1/11/12)."""

from __future__ import annotations

from itertools import chain, combinations

import pytest

from engine import reference as R
from engine.ground import (
    GroundActionConstraint as AC,
    GroundInvariant as IC,
    GroundProgram,
    GroundRule,
    StatusAtom,
    parse_status,
)

A1, A2, B1 = "act(a,1)", "act(a,2)", "act(b,1)"
OUT = "act(a,9)"  # an action of agent a outside the domain


def ss(*atoms: str) -> frozenset[StatusAtom]:
    return frozenset(parse_status(t) for t in atoms)


def rule(name: str, head: str, *body: str) -> GroundRule:
    return GroundRule(name, parse_status(head), tuple(parse_status(b) for b in body))


def prog(actions=(A1,), pre=None, **kw) -> GroundProgram:
    actions = frozenset(actions)
    return GroundProgram(actions=actions, pre=actions if pre is None else frozenset(pre), **kw)


def _do(status_set) -> frozenset[str]:
    return frozenset(a for op, a in status_set if op == "Do")


def conditions(gp: GroundProgram, status_set, group: str | None = "a") -> list[int]:
    return sorted({v.condition for v in R.check(gp, status_set, group)})


# ------------------------------------------------------------------ Definition 4.1, one condition at a time


def test_cond1_and_cond3_obligation_without_permission() -> None:
    # O a without P a cannot fail condition 1 alone: Do a is either missing (2) or unpermitted (3).
    assert conditions(prog(), ss("O act(a,1)", "Do act(a,1)")) == [1, 3]
    assert conditions(prog(), ss("O act(a,1)")) == [1, 2]


def test_cond2_obligation_not_done() -> None:
    assert conditions(prog(), ss("O act(a,1)", "P act(a,1)")) == [2]


def test_cond3_done_not_permitted() -> None:
    assert conditions(prog(), ss("Do act(a,1)")) == [3]


def test_cond4_permitted_and_forbidden() -> None:
    assert conditions(prog(), ss("P act(a,1)", "F act(a,1)")) == [4]


def test_cond5_precondition_false() -> None:
    gp = prog(pre=())
    assert conditions(gp, ss("P act(a,1)")) == [5]
    assert conditions(gp, ss("F act(a,1)")) == []


def test_cond6_rule_head_missing_names_the_norm() -> None:
    gp = prog(rules=(rule("r1", "F act(a,1)"),))
    (v,) = R.check(gp, ss(), "a")
    assert (v.condition, v.atoms, v.source) == (6, ("F act(a,1)",), "r1")
    assert R.check(gp, ss("F act(a,1)"), "a") == []


def test_cond6_rule_with_status_body() -> None:
    gp = prog((A1, A2), rules=(rule("r1", "O act(a,2)", "P act(a,1)"),))
    assert conditions(gp, ss("P act(a,1)")) == [6]
    assert conditions(gp, ss("P act(a,1)", "O act(a,2)", "P act(a,2)", "Do act(a,2)")) == []
    assert conditions(gp, ss()) == []  # the body does not hold


def test_cond7_denial_constraint() -> None:
    gp = prog((A1, A2), action_constraints=(AC("c1", frozenset({A1, A2})),))
    both = ss("P act(a,1)", "Do act(a,1)", "P act(a,2)", "Do act(a,2)")
    (v,) = R.check(gp, both, "a")
    assert (v.condition, v.source, v.atoms) == (7, "c1", ("Do act(a,1)", "Do act(a,2)"))
    assert conditions(gp, ss("P act(a,1)", "Do act(a,1)", "P act(a,2)")) == []


def test_cond7_definite_constraint() -> None:
    gp = prog((A1, A2), action_constraints=(AC("pair", frozenset({A1}), A2),))
    assert conditions(gp, ss("P act(a,1)", "Do act(a,1)")) == [7]
    assert conditions(gp, ss("P act(a,1)", "Do act(a,1)", "P act(a,2)", "Do act(a,2)")) == []


def test_cond8_invariant_on_conc() -> None:
    gp = prog(invariants=(IC("i1", frozenset({"s1"})),), adds={A1: frozenset({"s1"})})
    (v,) = R.check(gp, ss("P act(a,1)", "Do act(a,1)"), "a")
    assert (v.condition, v.source) == (8, "i1")
    assert conditions(gp, ss("P act(a,1)")) == []


def test_cond8_is_vacuous_when_the_state_violates_an_invariant() -> None:
    ics = (IC("i1", frozenset({"s1"})), IC("i2", frozenset({"s2"})))
    gp = prog(invariants=ics, state=frozenset({"s1"}), adds={A1: frozenset({"s2"})})
    assert conditions(gp, ss("P act(a,1)", "Do act(a,1)")) == []


def test_cond8_definite_invariant_and_negative_literals() -> None:
    # s2 when s1 (definite); never s3, not s4 (denial with a negative literal)
    ics = (IC("i1", frozenset({"s1"}), head="s2"), IC("i2", frozenset({"s3"}), frozenset({"s4"})))
    gp = prog(
        (A1, A2),
        invariants=ics,
        state=frozenset({"s4"}),
        adds={A1: frozenset({"s1"}), A2: frozenset({"s2", "s3"})},
        deletes={A1: frozenset({"s4"})},
    )
    do1 = ss("P act(a,1)", "Do act(a,1)")
    do2 = ss("P act(a,2)", "Do act(a,2)")
    assert [v.source for v in R.check(gp, do1, "a")] == ["i1"]
    assert conditions(gp, do2) == []  # s3 but s4 still holds
    assert [v.source for v in R.check(gp, do1 | do2, "a")] == ["i2"]  # s2 fixes i1; s4 deleted


def test_conc_add_wins_over_delete() -> None:
    gp = prog((A1, A2), state=frozenset({"s1"}), adds={A1: frozenset({"s2"})},
              deletes={A2: frozenset({"s1", "s2"})})
    assert R.conc(gp, [A1, A2]) == {"s2"}
    assert R.conc(gp, [A2]) == frozenset()
    assert R.conc(gp, []) == {"s1"}


# ------------------------------------------------------------------ non-minimal status sets, brute force


def test_non_minimal_status_sets_are_feasible() -> None:
    gp = prog()
    assert R.brute_force_fss(gp, "a") == sorted(
        [ss(), ss("F act(a,1)"), ss("P act(a,1)"), ss("P act(a,1)", "Do act(a,1)"),
         ss("P act(a,1)", "Do act(a,1)", "O act(a,1)")],
        key=sorted,
    )
    assert R.cas_enumerate(gp, "a") == [frozenset(), frozenset({A1})]


def _all_subsets(atoms):
    atoms = sorted(atoms)
    return chain.from_iterable(combinations(atoms, r) for r in range(len(atoms) + 1))


@pytest.mark.parametrize(
    "gp",
    [
        prog((A1, A2), pre=(A1,), rules=(rule("r1", "F act(a,2)", "P act(a,1)"), rule("r2", "O act(a,1)"))),
        prog((A1, A2), action_constraints=(AC("c", frozenset({A1}), A2),), adds={A2: frozenset({"s"})},
             invariants=(IC("i", frozenset({"s"})),)),
    ],
)
def test_brute_force_equals_checking_every_subset(gp: GroundProgram) -> None:
    naive = [frozenset(t) for t in _all_subsets(R.status_universe(gp.actions)) if R.is_feasible(gp, t, "a")]
    assert R.brute_force_fss(gp, "a") == sorted(naive, key=sorted)


def test_brute_force_refuses_large_universes() -> None:
    gp = prog([f"act(a,{i})" for i in range(10)])
    with pytest.raises(ValueError, match="max_universe"):
        R.brute_force_fss(gp, "a", max_universe=16)


# ------------------------------------------------------------------ Algorithm 1 / LSS


def test_closure_lines_2_to_10_close_the_input() -> None:
    gp = prog((A1, A2))
    assert R.closure(gp, ss("O act(a,1)"), "a") == ss("O act(a,1)", "P act(a,1)", "Do act(a,1)")
    assert R.closure(gp, ss("Do act(a,2)"), "a") == ss("Do act(a,2)", "P act(a,2)")
    assert R.closure(prog(pre=()), ss("Do act(a,1)"), "a") is None
    assert R.closure(gp, ss("P act(a,1)", "F act(a,1)"), "a") is None
    dc = prog((A1, A2), action_constraints=(AC("c", frozenset({A1, A2})),))
    assert R.closure(dc, ss("Do act(a,1)", "Do act(a,2)"), "a") is None
    assert R.closure(dc, ss("Do act(a,1)", "Do act(a,2)"), "a", denial_constraints=()) is not None
    assert R.algorithm11(gp, ss("O act(a,1)"), "a") == R.closure(gp, ss("O act(a,1)"), "a")


def test_lss_chains_rules() -> None:
    rules = (rule("r1", "O act(a,1)"), rule("r2", "F act(a,2)", "Do act(a,1)"),
             rule("r3", "P act(a,3)", "F act(a,2)"))
    gp = prog((A1, A2, "act(a,3)"), rules=rules)
    assert R.least_status_set(gp, "a") == ss(
        "O act(a,1)", "P act(a,1)", "Do act(a,1)", "F act(a,2)", "P act(a,3)"
    )


@pytest.mark.parametrize(
    "gp",
    [
        prog(rules=(rule("r1", "P act(a,1)"), rule("r2", "F act(a,1)"))),  # P and F
        prog(pre=(), rules=(rule("r1", "O act(a,1)"),)),  # obliged, precondition false
        prog((A1, A2), rules=(rule("r1", "Do act(a,1)"), rule("r2", "Do act(a,2)", "P act(a,1)")),
             action_constraints=(AC("c", frozenset({A1, A2})),)),  # denial AC
        prog(rules=(rule("r1", "P act(a,9)"),)),  # head outside the domain
        prog(rules=(rule("r1", "F act(a,1)", "F act(a,9)"),
                    rule("r2", "F act(a,9)"), rule("r3", "O act(a,1)"))),
    ],
)
def test_lss_bottom_means_no_fss(gp: GroundProgram) -> None:
    assert R.least_status_set(gp, "a") is None
    assert R.brute_force_fss(gp, "a") == []
    assert R.cas_enumerate(gp, "a") == []
    assert R.algorithm12(gp, "a", tau=None) is None


def test_lss_not_bottom_but_no_fss() -> None:
    # Definite ACs and invariants are not part of the closure.
    gp = prog((A1, A2), pre=(A1,), rules=(rule("r1", "Do act(a,1)"),),
              action_constraints=(AC("c", frozenset({A1}), A2),))
    assert R.least_status_set(gp, "a") == ss("Do act(a,1)", "P act(a,1)")
    assert R.brute_force_fss(gp, "a") == []
    assert R.algorithm12(gp, "a", tau=None) == []


def test_prop_4_2_lss_in_every_fss() -> None:
    rules = (rule("r1", "P act(a,1)"), rule("r2", "F act(a,2)", "P act(a,1)"),
             rule("r3", "O act(a,3)", "F act(a,2)"))
    gp = prog((A1, A2, "act(a,3)"), rules=rules)
    lss = R.least_status_set(gp, "a")
    fss = R.brute_force_fss(gp, "a")
    assert lss == ss("P act(a,1)", "F act(a,2)", "O act(a,3)", "P act(a,3)", "Do act(a,3)")
    assert fss and all(lss <= s for s in fss) and lss in fss


# ------------------------------------------------------------------ domains, groups, given atoms


def test_outside_prohibition_is_derived_and_read_by_bodies() -> None:
    rules = (rule("r1", "F act(a,9)", "P act(a,1)"), rule("r2", "O act(a,2)", "F act(a,9)"))
    gp = prog((A1, A2), rules=rules)
    fss = R.brute_force_fss(gp, "a")
    with_p = [s for s in fss if ("P", A1) in s]
    assert with_p and all(("F", OUT) in s and ("Do", A2) in s for s in with_p)
    assert all(("F", OUT) not in s for s in fss if ("P", A1) not in s)
    assert R.cas_enumerate(gp, "a") == [frozenset(), frozenset({A1, A2}), frozenset({A2})]
    assert R.algorithm12(gp, "a", None, exhaustive=True) is not None
    assert sorted(R.algorithm12(gp, "a", None, exhaustive=True), key=sorted) == fss


def test_outside_obligation_kills_every_status_set() -> None:
    gp = prog((A1,), rules=(rule("r1", "O act(a,9)", "P act(a,1)"),))
    assert R.least_status_set(gp, "a") == frozenset()
    assert {frozenset(a for op, a in s if op == "Do") for s in R.brute_force_fss(gp, "a")} == {frozenset()}
    assert all(("P", A1) not in s for s in R.brute_force_fss(gp, "a"))


def test_other_agents_status_literals_come_from_given() -> None:
    rules = (rule("r1", "F act(a,1)", "Do act(b,1)"),)
    without = prog((A1, B1), rules=rules)
    with_given = prog((A1, B1), rules=rules, given=ss("Do act(b,1)"))
    assert R.least_status_set(without, "a") == frozenset()
    assert R.least_status_set(with_given, "a") == ss("F act(a,1)")
    assert R.check(with_given, ss(), "a")[0].source == "r1"
    # joint mode reads b's Do from the status set, never from given
    assert R.least_status_set(with_given, None) == frozenset()
    assert R.cas_enumerate(with_given, None) == [frozenset(), frozenset({A1}), frozenset({B1})]


def test_given_atoms_about_own_actions_are_ignored() -> None:
    gp = prog((A1, A2), rules=(rule("r1", "F act(a,2)", "Do act(a,1)"),), given=ss("Do act(a,1)"))
    assert R.least_status_set(gp, "a") == frozenset()


def test_given_atoms_about_actions_outside_the_domain_are_read() -> None:
    # act(a,9) is a's but not in D: its literal reads the state too (and the derived F atoms)
    rules = (rule("r1", "F act(a,1)", "Do act(a,9)"), rule("r2", "F act(a,1)", "F act(b,7)"))
    gp = prog((A1, B1), rules=rules, given=ss("Do act(a,9)"))
    assert R.least_status_set(gp, "a") == ss("F act(a,1)")
    assert R.least_status_set(gp, None) == ss("F act(a,1)")
    joint = prog((A1, B1), rules=(rule("r2", "F act(a,1)", "F act(b,7)"),), given=ss("F act(b,7)"))
    assert R.least_status_set(joint, None) == ss("F act(a,1)")
    constraint = prog((A1,), action_constraints=(AC("c", frozenset({A1, OUT})),), given=ss("Do act(a,9)"))
    assert R.cas_enumerate(constraint, "a") == [frozenset()]


def test_rules_belong_to_their_heads_agent() -> None:
    gp = prog((A1, B1), rules=(rule("r1", "O act(b,1)"),))
    assert R.least_status_set(gp, "a") == frozenset()
    assert R.least_status_set(gp, "b") == ss("O act(b,1)", "P act(b,1)", "Do act(b,1)")
    assert R.cas_enumerate(gp, "a") == [frozenset(), frozenset({A1})]


def test_constraint_with_other_agents_do_reads_given() -> None:
    c = (AC("c", frozenset({A1, B1})),)
    gp = prog((A1, B1), action_constraints=c, given=ss("Do act(b,1)"))
    assert R.cas_enumerate(gp, "a") == [frozenset()]
    assert R.cas_enumerate(prog((A1, B1), action_constraints=c), "a") == [frozenset(), frozenset({A1})]
    assert R.cas_enumerate(gp, None) == [frozenset(), frozenset({A1}), frozenset({B1})]
    definite = prog((A1, B1), action_constraints=(AC("d", frozenset({B1}), A1),), given=ss("Do act(b,1)"))
    assert R.cas_enumerate(definite, "a") == [frozenset({A1})]


# ------------------------------------------------------------------ Algorithm 12


def _three() -> GroundProgram:
    acts = (A1, A2, "act(a,3)")
    return prog(acts, action_constraints=(AC("pair", frozenset({A1}), A2),))


def test_algorithm12_stops_at_the_first_feasible_level() -> None:
    gp = _three()
    first = R.algorithm12(gp, "a", tau=None)
    assert first is not None and {frozenset(a for op, a in s if op == "Do") for s in first} == {frozenset()}
    assert ss() in first and ss("F act(a,1)", "F act(a,2)") in first
    assert len(first) == 3**3  # each action: nothing, F, or P


def test_algorithm12_exhaustive_equals_brute_force_and_tau_bounds() -> None:
    gp = _three()
    every = R.algorithm12(gp, "a", tau=None, exhaustive=True)
    assert every is not None and sorted(every, key=sorted) == R.brute_force_fss(gp, "a")
    assert R.algorithm12(gp, "a", tau=5, exhaustive=True) == every[:5]
    cas = R.algorithm12(gp, "a", tau=None, exhaustive=True, project=True)
    assert cas is not None
    assert sorted({_do(s) for s in cas}, key=sorted) == R.cas_enumerate(gp, "a")


def test_algorithm12_obliged_action_is_in_the_baseline() -> None:
    gp = prog((A1, A2), rules=(rule("r1", "O act(a,1)"),), action_constraints=(AC("c", frozenset({A1, A2})),))
    out = R.algorithm12(gp, "a", tau=None, project=True)
    assert out == [ss("O act(a,1)", "P act(a,1)", "Do act(a,1)")]


def test_algorithm12_hq_suggestion_and_fallback() -> None:
    gp = prog((A1, A2), rules=(rule("r1", "Do act(a,1)"),), action_constraints=(AC("c", frozenset({A1, A2})),))
    taken = R.algorithm12(gp, "a", tau=None, hq=ss("O act(a,1)"), project=True)
    assert taken == [ss("O act(a,1)", "P act(a,1)", "Do act(a,1)")]
    # suggesting act(a,2) clashes with the denial AC: fall back to LSS(∅) and U = SS_HQ
    fallback = R.algorithm12(gp, "a", tau=None, hq=ss("O act(a,2)"))
    assert fallback == [ss("Do act(a,1)", "P act(a,1)")]
    assert R.algorithm12(gp, "a", tau=None, hq=ss("O act(a,2)"), exhaustive=True) == fallback


def test_violation_str_is_readable() -> None:
    gp = prog(rules=(rule("dr1", "F act(a,1)"),))
    assert str(R.check(gp, ss("P act(a,1)", "F act(a,1)"), "a")[0]).startswith("condition 4")
    assert "dr1" in str(R.check(gp, ss(), "a")[0])


def test_per_agent_views_equal_one_at_a_time() -> None:
    gp = prog((A1, A2, B1), rules=(rule("r1", "O act(b,1)"), rule("r2", "F act(a,9)", "P act(b,1)")),
              action_constraints=(AC("c", frozenset({A1, B1})), AC("d", frozenset({A2}), A1)),
              given=ss("Do act(b,1)", "P act(a,1)", "F act(c,1)"))
    views = R.GroupView.per_agent(gp)
    assert sorted(views) == ["a", "b"]
    assert all(views[g] == R.GroupView.of(gp, g) for g in views)
