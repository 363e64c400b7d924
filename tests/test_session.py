"""engine.session: a session's which_cas answers what a fresh request answers, state after state.

Differential: random programs with random sequences of states (each predicate kept from the
previous state or drawn afresh, so that derived predicates are sometimes taken over and
sometimes grounded again), checked against ``Program.which_cas`` and, inside the vectorised
fragment, against the plain-Python oracle (tests/plain_cas.py); random programs of
tests/strategies.py on random sequences of their states; GUARDIAN episodes.
"""

from __future__ import annotations

import dataclasses
import random
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine import Limits, StateError, load
from engine.diagnostics import GuardianError
from engine.vectorised.fragment import FastProgram
from plain_cas import cas_entries
from strategies import cases

AGENTS = ("a", "b")
PLACES = (1, 2, 3)

# Derived predicates in chains (r3 reads r1 and r2, r5 has two rules), exact comparisons (r4),
# and one that reads an engine-facing predicate of the state (ag) besides state predicates.
DEFINES = """
param k = 1.5.
define r1(X) when e(X, Y), s(Y).
define r2(X) when e(X, Y), not s(Y).
define r3(X) when r1(X), not r2(X).
define r4(X) when u(X, V), e(X, Y), u(Y, W), W >= k * V.
define r5(X) when r3(X).
define r5(X) when t(X).
define near(A, X) when ag(A), e(A, X).
action stay(A) for ag(A).
action go(A, X) for near(A, X) requires not r2(X).
action mark(A, X) for ag(A), t(X) requires s(X).
"""
NORMS = (
    "norm n1: forbid go(A, X) when ag(A), r3(X).",
    "norm n2: oblige stay(A) when ag(A), r4(A).",
    "norm n3: forbid mark(A, X) when ag(A), r5(X), not r4(X).",
    "norm n4: permit go(A, X) when ag(A), r4(X).",
    "norm n5: oblige mark(A, X) when ag(A), t(X), r1(X).",
    "constraint c1: never do go(A, X), do go(A, Y), X != Y.",
    "constraint c2: never do stay(A), do go(A, _).",
)


def _terms() -> list:
    return list(AGENTS) + list(PLACES)


@st.composite
def states(draw, previous: dict | None) -> dict:
    """A state over e/2, s/1, t/1, u/2 and ag/1: each predicate kept from ``previous`` or new."""
    terms = _terms()
    fresh = {
        "ag": [(a,) for a in AGENTS if draw(st.booleans()) or a == "a"],
        "e": sorted(set(draw(st.lists(st.tuples(st.sampled_from(terms), st.sampled_from(terms)), max_size=8))), key=str),
        "s": [(x,) for x in terms if draw(st.booleans())],
        "t": [(x,) for x in terms if draw(st.integers(0, 3)) == 0],
        "u": [(x, draw(st.integers(-4, 6))) for x in terms if draw(st.booleans())],
    }
    if previous is None:
        return fresh
    return {name: rows if draw(st.booleans()) else previous[name] for name, rows in fresh.items()}


@st.composite
def sequences(draw) -> tuple[str, list[dict]]:
    norms = [n for n in NORMS if draw(st.booleans())]
    out = [draw(states(None))]
    for _ in range(draw(st.integers(2, 5))):
        out.append(draw(states(out[-1])))
    return DEFINES + "\n".join(norms) + "\n", out


def _oracle(program, state: dict) -> dict:
    """Per agent, the empty set and the single actions that are CASs, by the plain-Python oracle
    (None: no feasible status set)."""
    agents = [a for (a,) in state["ag"]]
    actions = sorted(program.ground(state).actions)
    singles = {a: [x for x in actions if x.split("(")[1].rstrip(")").split(",")[0] == a] for a in agents}
    return cas_entries(FastProgram(program), state, agents, singles)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(sequences(), st.randoms(use_true_random=False))
def test_a_session_answers_what_fresh_requests_answer(case, rng: random.Random) -> None:
    text, sequence = case
    program = load(text)
    # bounded (grounds what a fresh request grounds) and unbounded (specialised), as masks use it
    sessions = [program.session(), program.session(Limits(max_ground_rules=None))]
    for step, state in enumerate(sequence):
        agents = [a for (a,) in state["ag"]] + ["zz"]  # and an agent with no actions
        where = f"step {step}\n{text}{sequence[:step + 1]}"
        pool = sorted(program.ground(state).actions) + ["go(a,9)"]
        candidates = {a: [rng.sample(pool, rng.randint(0, min(3, len(pool)))) for _ in range(3)]
                      for a in agents}
        for session in sessions:
            assert session.which_cas(state, agents=agents) == program.which_cas(state, agents=agents), where
            assert session.which_cas(state) == program.which_cas(state), where
            assert session.which_cas(state, candidates=candidates) == \
                program.which_cas(state, candidates=candidates), where
        mine = session.which_cas(state, agents=[a for (a,) in state["ag"]])
        for a, allowed in _oracle(program, state).items():
            want = [] if allowed is None else [[] if x == "" else [x] for x in allowed]
            assert sorted(mine[a]) == sorted(want), f"{a} {where}"


def _zero_ary(case, rng: random.Random) -> dict:
    """A random state over a strategies.py case's atoms: its own facts, some dropped, some added."""
    state = {name: list(rows) for name, rows in case.state.items() if rng.random() < 0.7}
    for atom in ("q1", "q2", "q3", "q4"):
        if rng.random() < 0.3:
            state[atom] = [()]
    return state


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(cases(), st.randoms(use_true_random=False))
def test_a_session_agrees_on_random_programs_and_state_sequences(case, rng: random.Random) -> None:
    without_status = dataclasses.replace(case, rules=tuple(dataclasses.replace(r, status=()) for r in case.rules))
    for variant in (case, without_status):  # with status literals the session asks which_cas itself
        program = load(variant.text)
        sessions = [program.session(), program.session(Limits(max_ground_rules=None))]
        agents = variant.gp.agents()
        for _ in range(3):
            state = _zero_ary(variant, rng)
            where = f"{variant.text}{state}"
            fresh = program.which_cas(state, agents=agents)
            assert all(session.which_cas(state, agents=agents) == fresh for session in sessions), where


def test_a_session_takes_over_derived_predicates_only_while_their_inputs_stay() -> None:
    program = load(DEFINES + NORMS[0] + "\n")
    session = program.session()
    state = {"ag": [("a",)], "e": [("a", 1), (1, 2)], "s": [(2,)], "t": [], "u": [(1, 1), (2, 3)]}
    first = session.which_cas(state, agents=["a"])
    again = session.which_cas(dict(state), agents=["a"])
    assert first == again == program.which_cas(state, agents=["a"])
    assert ("r3", 1) in session._previous[2] and ("r4", 1) in session._previous[2]
    state["s"] = [(1,)]  # r1, r2, r3, r5 read s: grounded again; r4 reads only u and e
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    assert ("r4", 1) in session._previous[2] and ("r3", 1) not in session._previous[2]
    state["e"].append((2, 1))  # the caller changes a list in place: the session notices
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    assert ("r4", 1) not in session._previous[2]


def test_a_session_refuses_bad_states_like_a_fresh_request_and_goes_on() -> None:
    program = load(DEFINES)
    session = program.session(Limits(max_ground_rules=None))
    for bad in ({"Ag": [("a",)]}, {"_act": [("a", "stay(a)")]}, {"ag": [(1.5,)]}):
        with pytest.raises(StateError) as fresh:
            program.which_cas(bad)
        with pytest.raises(StateError) as mine:
            session.which_cas(bad)
        assert str(mine.value) == str(fresh.value)
    state = {"ag": [("a",)], "e": [("a", 1)], "s": [], "t": [], "u": []}
    assert session.which_cas(state) == program.which_cas(state)
    assert session.which_cas(None) == program.which_cas(None)  # not a mapping: a fresh request
    rows = {"ag": [("a",)], "e": iter([("a", 1)]), "s": [], "t": [], "u": []}  # an iterator of rows
    try:
        fresh = program.which_cas({**rows, "e": iter([("a", 1)])})
    except StateError as refused:
        with pytest.raises(StateError, match=re.escape(str(refused))):
            session.which_cas(rows)
    else:
        assert session.which_cas(rows) == fresh


def test_a_session_validates_the_new_rows_among_rows_it_met_before() -> None:
    """An RL step hands mostly rows met before and a few new ones: only the new ones are
    converted, each validated as a fresh request validates (a bad one refused with the same
    words, the session going on), the rows met before kept."""
    program = load(DEFINES + "\n".join(NORMS) + "\n")
    for limits in (None, Limits(max_ground_rules=None)):
        session = program.session(limits)
        state = {"ag": [("a",), ("b",)], "e": [("a", 1), (1, 2), ("b", 2)], "s": [(2,)], "t": [(1,)],
                 "u": [(1, 1), (2, 3)]}
        assert session.which_cas(state) == program.which_cas(state)
        for new_rows in ([(2, 1)], [(1, 2**40)], [("b", "x\x00")], [(3, "a"), ("a", 3)], [(1, -2147483647)]):
            later = {**state, "e": state["e"] + new_rows, "u": [(1, 1), (3, 2)] + new_rows}
            assert _outcome(lambda: session.which_cas(later)) == _outcome(lambda: program.which_cas(later)), new_rows
            assert session.which_cas(state) == program.which_cas(state)


@pytest.mark.parametrize("agent", ["a", "b_1", "a'", "zZ9", " a", "a\n", "A", "_a", "1", '"a"', "f(a)", "a b",
                                   "-a", "", "not", "f(not)", "not_a"])
def test_a_session_reads_agent_names_as_a_fresh_request_reads_them(agent: str) -> None:
    program = load(DEFINES + NORMS[0] + "\n")
    session = program.session(Limits(max_ground_rules=None))
    state = {"ag": [("a",)], "e": [("a", 1)], "s": [], "t": [], "u": []}
    def outcome(ask):
        try:
            return ask()
        except GuardianError as refused:
            return (type(refused).__name__, str(refused))

    assert outcome(lambda: session.which_cas(state, agents=[agent, "a"])) == \
        outcome(lambda: program.which_cas(state, agents=[agent, "a"]))


def test_a_session_keeps_the_ground_rule_bound() -> None:
    from engine import LimitExceeded

    program = load("define pair(X, Y) when p(X), p(Y).\naction a(X) for p(X).\n")
    state = {"p": [(i,) for i in range(200)]}
    with pytest.raises(LimitExceeded):
        program.session(Limits(max_ground_rules=5_000)).which_cas(state)


def test_a_session_answers_what_fresh_requests_answer_on_guardian_episodes() -> None:
    np = pytest.importorskip("numpy")
    learning = pytest.importorskip("learning")
    from learning.facts import state_facts

    program = load("norms/guardian.norms")
    session = program.session(Limits(max_ground_rules=None))  # as learning.masks makes it
    compared = 0
    for seed in range(2):
        env = learning.parallel_env(grid=32, blue=12, norms=None, seed=seed, max_steps=8)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            facts = state_facts(env.world)
            blue = [d for (d,) in facts["blue"]]
            assert session.which_cas(facts, agents=blue) == program.which_cas(facts, agents=blue)
            compared += 1
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
            obs, *_ = env.step(acts)
    assert compared >= 10


def test_the_rewrites_stay_on_for_guardians_rule_file(monkeypatch) -> None:
    """The session's rewrites read the meta-encoding's rule text (engine.session._LSS_READERS,
    the compiler's exact-comparison aggregate): if encodings/fss.lp or the compiler change
    that text, they switch off silently (answers stay exact, the mask path gets slower), so
    this fails instead: on a GUARDIAN state no rule instance is grounded as _fire/5, no exact
    comparison as an aggregate, fewer action constraints than the program has, and the
    fire-cell and move domains with their preconditions."""
    learning = pytest.importorskip("learning")
    from learning.facts import state_facts

    program = load("norms/guardian.norms")
    session = program.session(Limits(max_ground_rules=None))
    seen = _grounded_rules(monkeypatch, session)
    env = learning.parallel_env(grid=32, blue=12, norms=None, seed=0, max_steps=8)
    env.reset(seed=0)
    facts = state_facts(env.world)
    blue = [d for (d,) in facts["blue"]]
    assert session.which_cas(facts, agents=blue) == program.which_cas(facts, agents=blue)
    grounded = seen[-1]
    assert not [rule for rule in grounded if rule.startswith("_fire(")]
    assert not [rule for rule in grounded if "#count" in rule]
    every = [str(s.node) for s in session._statements]
    constraints = sum(rule.startswith("_k_acv(") for rule in grounded)
    assert 0 < constraints < sum(rule.startswith("_k_acv(") for rule in every)
    # the preconditions joined into the domains (_PreconditionsInDomain): a drone's fire cells
    # other than its own and its blocked moves get no _act atom
    (cell,) = [rule for rule in grounded if rule.startswith("_act(D,fire_at_cell(")]
    (move,) = [rule for rule in grounded if rule.startswith("_act(D,move_to(")]
    assert "position(D,I,J); has_payload(D)" in cell and "not move_blocked(" in move


# Preconditions joined into action domains (engine.session._PreconditionsInDomain): local
# variables of a precondition named like the domain's own (hop's Y), comparisons, a predicate
# derived from the state, an action without one, and done/1 atoms (whose rule reads
# `not _act(G, A)`: no joining then).
DOMAINS = """
define r1(X) when e(X, Y), s(Y).
define far(A, Y) when e(A, X), e(X, Y).
action stay(A) for ag(A) requires not s(A).
action go(A, X) for ag(A), e(A, X) requires e(X, Y), s(Y), Y != A.
action hop(A, X) for ag(A), e(A, X), u(X, Y) requires e(X, Y), not s(Y).
action jump(A, Y) for far(A, Y) requires u(Y, V), V > 1, r1(Y).
action mark(A, X) for ag(A), t(X).
"""
DOMAIN_NORMS = (
    "norm d1: forbid go(A, X) when ag(A), r1(X).",
    "norm d2: oblige stay(A) when ag(A), t(A).",
    "norm d3: permit jump(A, Y) when ag(A), s(Y).",
    "norm d4: forbid hop(A, X) when ag(A), t(X).",
    "norm d5: oblige hop(A, X) when ag(A), e(A, X), s(X).",
    "constraint d6: never do go(A, X), do go(A, Y), X != Y.",
    "constraint d7: never do stay(A), t(A).",  # with done(stay(a)) outside a's domain
)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_an_unbounded_session_joins_preconditions_into_domains_as_a_fresh_request_answers(data) -> None:
    norms = [n for n in DOMAIN_NORMS if data.draw(st.booleans())]
    text = DOMAINS + "\n".join(norms) + "\n"
    program = load(text)
    session = program.session(Limits(max_ground_rules=None))
    state = data.draw(states(None))
    for step in range(data.draw(st.integers(2, 5))):
        if data.draw(st.integers(0, 2)) == 0:  # done/1 atoms: the join is off for that state
            state = {**state, "done": [("stay(a)",)], "s": state["s"] + [("a",)]}
        agents = [a for (a,) in state["ag"]] + ["zz"]
        where = f"step {step}\n{text}{state}"
        assert session.which_cas(state, agents=agents) == program.which_cas(state, agents=agents), where
        assert session.which_cas(state) == program.which_cas(state), where
        state = data.draw(states({k: v for k, v in state.items() if k != "done"}))


def test_an_unbounded_session_joins_a_precondition_with_its_own_local_variables(monkeypatch) -> None:
    program = load(DOMAINS)
    session = program.session(Limits(max_ground_rules=None))
    seen = _grounded_rules(monkeypatch, session)
    state = {"ag": [("a",), ("b",)], "e": [("a", 1), (1, 2), (1, 3), ("b", 1)], "s": [(2,)], "t": [],
             "u": [(1, 3), (2, 2), (3, 1)]}
    assert session.which_cas(state, agents=["a", "b"]) == program.which_cas(state, agents=["a", "b"])
    (hop,) = [rule for rule in seen[-1] if rule.startswith("_act(A,hop(")]
    assert "u(X,Y)" in hop and "e(X,_PreY); not s(_PreY)" in hop
    # done(stay(a)) with stay(a)'s precondition false: `_kv(do,G,_K,A) :- _given(do,A); _cand(G,_K);
    # not _act(G,A).` reads the domain without the precondition, so nothing is joined
    program = load(DOMAINS + DOMAIN_NORMS[-1] + "\n")
    session = program.session(Limits(max_ground_rules=None))
    done = {**state, "s": [("a",), (2,)], "t": [("a",)], "done": [("stay(a)",)]}
    assert session.which_cas(done, agents=["a"]) == program.which_cas(done, agents=["a"])
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])


# Predicates that states give sometimes (absent, empty or not), 0-ary facts read under `not`,
# chains through them, and done/1 (read by the meta-encoding): the session grounds only the
# rules that can fire (engine.session._Pruning), and must answer the same whatever is absent.
SPARSE = """
define some_t when t(_).
define no_s when ag(_), not s(_).
define near_w(A) when ag(A), w(A).
define w_chain(X) when near_w(A), e(A, X).
define t_chain(X) when r5(X), t(X).
action order(A, X) for ag(A), w(X).
"""
SPARSE_NORMS = (
    "norm m1: oblige stay(A) when ag(A), not some_t.",
    "norm m2: forbid go(A, X) when ag(A), w_chain(X).",
    "norm m3: forbid mark(A, X) when ag(A), t_chain(X).",
    "norm m4: permit stay(A) when ag(A), no_s.",
    "norm m5: forbid stay(A) when near_w(A), some_t.",
    # one Do-atom of a candidate that must bring another (kept: a single mark is such a candidate)
    "constraint m6: do stay(A) when do mark(A, X).",
    "constraint m7: do mark(A, 1) when do order(A, X).",  # no w/1: no order action at all
    "constraint m8: never do order(A, X), do order(A, Y), X != Y.",
    "constraint m9: never do order(A, X), do go(A, X).",
    "constraint m10: never do go(A, X), X != 1.",  # one action and a `!=`: kept
)


@st.composite
def sparse_sequences(draw) -> tuple[str, list[dict]]:
    norms = [n for n in NORMS + SPARSE_NORMS if draw(st.booleans())]
    out = [draw(states(None))]
    for _ in range(draw(st.integers(2, 5))):
        out.append(draw(states(out[-1])))
    for state in out:
        for name in ("s", "t", "u"):
            if draw(st.integers(0, 3)) == 0:
                del state[name]  # absent, not only empty
        choice = draw(st.integers(0, 2))
        if choice:
            state["w"] = [(a,) for a in AGENTS if choice == 2 and draw(st.booleans())]
        if draw(st.integers(0, 3)) == 0:
            state["done"] = [(draw(st.sampled_from(["stay(b)", "go(b,1)", "mark(a,2)"])),)]
    return DEFINES + SPARSE + "\n".join(norms) + "\n", out


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(sparse_sequences(), st.randoms(use_true_random=False))
def test_a_session_answers_fresh_requests_when_predicates_come_and_go(case, rng: random.Random) -> None:
    text, sequence = case
    program = load(text)
    # bounded (every rule that can fire) and unbounded (only those the answer reads), as masks use it
    sessions = [program.session(), program.session(Limits(max_ground_rules=None))]
    for step, state in enumerate(sequence):
        agents = [a for (a,) in state["ag"]]
        where = f"step {step}\n{text}{sequence[:step + 1]}"
        pool = sorted(program.ground(state).actions) + ["stay(b)"]
        candidates = {a: [rng.sample(pool, rng.randint(0, min(2, len(pool)))) for _ in range(rng.randint(0, 2))]
                      for a in agents}
        for asked in ({"agents": agents}, {}, {"agents": []}, {"candidates": candidates}):
            fresh = program.which_cas(state, **asked)
            for session in sessions:
                assert session.which_cas(state, **asked) == fresh, f"{asked} {where}"


def test_a_session_grounds_fewer_rules_when_predicates_are_empty() -> None:
    program = load(DEFINES + SPARSE + "\n".join(NORMS + SPARSE_NORMS) + "\n")
    session = program.session()
    state = {"ag": [("a",)], "e": [("a", 1)], "s": [], "t": [(1,)], "u": []}
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    (live,) = session._pruning._pruned.values()
    every = [s.node for s in session._statements]
    dropped = [str(node) for node in every if node not in live]
    assert any("w(A)" in rule for rule in dropped)  # no w/1 in the state
    assert any("not _some_want" in rule for rule in dropped)  # agents named: _some_want is a fact
    assert any("not some_t" in rule for rule in dropped)  # t/1 has an atom: some_t is a fact
    assert not any(rule.startswith("some_t :-") for rule in dropped)


def test_a_session_takes_a_row_it_met_before_only_with_the_same_argument_types() -> None:
    program = load(DEFINES + NORMS[0] + "\n")
    session = program.session()
    state = {"ag": [("a",)], "e": [("a", 1), (1, 2)], "s": [(2,)], "t": [], "u": [(1, 1)]}
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    for odd in [("a", True), ("a", 1.5)]:  # equal to (a, 1) in Python, or not a term: refused
        bad = {**state, "e": [odd, (1, 2)]}
        with pytest.raises(StateError) as fresh:
            program.which_cas(bad, agents=["a"])
        with pytest.raises(StateError) as mine:
            session.which_cas(bad, agents=["a"])
        assert str(mine.value) == str(fresh.value)
    same = {**state, "e": [("a", 1.0), [1, 2]]}  # a float that is an integer, a list row: accepted
    assert session.which_cas(same, agents=["a"]) == program.which_cas(same, agents=["a"])


# Exact comparisons (the compiler's #count aggregates over clingo's 32-bit arithmetic), which an
# unbounded session decides on the state's integer ranges: values around the comparisons' bound
# (715827882 for 2*W >= 3*V and 3*V > 7; 195225786 is lambda = 1.1's), clingo's extremes, and values that are no
# Python int (a str that reads as a number, a float that is an integer, a bool, a constant).
EXACT = """
param k = 1.5.
param h = 3.
define big(X) when u(X, V), e(X, Y), u(Y, W), W >= k * V.
define tri(X) when u(X, V), V * h > 7.
define low(X) when u(X, V), e(X, Y), u(Y, W), W < k * V, V < 2.
action stay(A) for ag(A).
action go(A, X) for ag(A), e(A, X).
norm x1: forbid go(A, X) when ag(A), big(X).
norm x2: oblige stay(A) when ag(A), tri(A).
norm x3: permit go(A, X) when ag(A), tri(X), not low(X).
norm x4: forbid stay(A) when ag(A), low(A).
"""
EDGE_VALUES = (0, 1, -3, 5, 195225786, 195225787, -195225787, 715827882, 715827883, -715827883,
               2147483647, -2147483647, "a", "5", 2.0, True)


@st.composite
def exact_states(draw, previous: dict | None) -> dict:
    terms = _terms()
    small = st.integers(-6, 8)
    value = st.one_of(small, st.sampled_from(EDGE_VALUES)) if draw(st.booleans()) else small
    row = st.sampled_from([tuple, list])
    fresh = {
        "ag": [(a,) for a in AGENTS if draw(st.booleans()) or a == "a"],
        "e": sorted(set(draw(st.lists(st.tuples(st.sampled_from(terms), st.sampled_from(terms)), max_size=8))), key=str),
        "u": [draw(row)((x, draw(value))) for x in terms if draw(st.booleans())],
    }
    if previous is None:
        return fresh
    return {name: rows if draw(st.booleans()) else previous[name] for name, rows in fresh.items()}


def _outcome(ask):
    try:
        return ask()
    except StateError as refused:
        return ("refused", str(refused))


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_an_unbounded_session_decides_exact_comparisons_as_a_fresh_request(data) -> None:
    program = load(EXACT)
    session = program.session(Limits(max_ground_rules=None))
    state = data.draw(exact_states(None))
    for step in range(data.draw(st.integers(2, 5))):
        agents = [a for (a,) in state["ag"]]
        for asked in ({"agents": agents}, {}):
            assert _outcome(lambda: session.which_cas(state, **asked)) == \
                _outcome(lambda: program.which_cas(state, **asked)), f"step {step} {asked} {state}"
        state = data.draw(exact_states(state))


def _grounded_rules(monkeypatch, session) -> list[list[str]]:
    """The statements each of the session's controls is handed, as text, call after call."""
    from engine.session import Session

    seen: list[list[str]] = []
    handed = Session._control

    def spy(statements):
        seen.append([str(node) for node in statements])
        return handed(statements)

    monkeypatch.setattr(session, "_control", spy)
    return seen


def test_an_unbounded_session_grounds_exact_comparisons_as_plain_ones_inside_the_bound(monkeypatch) -> None:
    program = load(EXACT)
    session = program.session(Limits(max_ground_rules=None))
    seen = _grounded_rules(monkeypatch, session)
    state = {"ag": [("a",)], "e": [("a", 1), (1, 2)], "u": [("a", 3), (1, 4), (2, 9)]}
    assert session.which_cas(state) == program.which_cas(state)
    assert not any("#count" in rule for rule in seen[-1])
    assert any(rule.startswith("big(X) :- ") and "(2*W) >= (3*V)" in rule for rule in seen[-1]), seen[-1]
    state["u"].append((2, 715827883))  # beyond the bound of 2*W >= 3*V: the aggregate as written
    assert session.which_cas(state) == program.which_cas(state)
    assert any(rule.startswith("big(X) :- ") and "#count" in rule for rule in seen[-1])
    state["u"][-1] = (2, "5")  # a str: clingo decides
    assert session.which_cas(state) == program.which_cas(state)
    assert any(rule.startswith("big(X) :- ") and "#count" in rule for rule in seen[-1])


def test_a_session_grounds_no_constraint_that_a_single_action_cannot_break(monkeypatch) -> None:
    program = load(DEFINES + SPARSE + "\n".join(NORMS + SPARSE_NORMS) + "\n")
    session = program.session(Limits(max_ground_rules=None))
    seen = _grounded_rules(monkeypatch, session)
    state = {"ag": [("a",)], "e": [("a", 1), ("a", 2)], "s": [], "t": [(1,)], "u": [], "zz": [(1,)]}
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    constraints = {rule.split(",")[0].removeprefix("_k_acv(") for rule in seen[-1] if rule.startswith("_k_acv(")}
    assert {"m6", "m10"} <= constraints  # a single mark(a, X) or go(a, 2) breaks them
    assert not constraints & {"c1", "c2", "m7", "m8", "m9"}  # two actions, or an order (no w/1)
    atoms = session._previous[1].symbolic_atoms
    assert not list(atoms.by_signature("zz", 1))  # no rule reads zz/1: not added
    state["done"] = [("go(a,1)",)]  # another action done: a candidate's Do-atoms are not its own
    assert session.which_cas(state, agents=["a"]) == program.which_cas(state, agents=["a"])
    assert any(rule.startswith("_k_acv(c1,") for rule in seen[-1])


def test_an_unbounded_session_agrees_on_every_pair_of_values_at_the_bounds() -> None:
    program = load(EXACT)
    session = program.session(Limits(max_ground_rules=None))
    ints = [v for v in EDGE_VALUES if type(v) is int] + [-715827882, 715827881, 1073741823, 1073741824]
    for v in ints:
        for w in [None, *ints]:  # one row (a column of one value), or two
            state = {"ag": [("a",)], "e": [("a", 1), (1, "a")], "u": [("a", v)] + ([(1, w)] if w is not None else [])}
            assert session.which_cas(state) == program.which_cas(state), state
