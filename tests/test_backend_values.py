"""Every backend reads a state's values alike: the clingo backend and the vectorised one give
the same answer, or the same refusal, for any argument a user can put in a state (odd strings
that read as terms or not, keywords, non-ASCII, integers at clingo's range ends, floats, booleans).
The vectorised backend once read "_x" as a constant, "a b" as an error, "é" as a crash in clingo's
parser, and a column starting with an integer through numpy ("+1" -> 1, 1.5 -> 1, True -> 1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import engine
from engine.diagnostics import GuardianError, OutsideFragment

PROGRAM = engine.load("""action a(X, V) for p(X, V).
action b(X, V) for p(X, V).
norm n1 "no b": forbid b(X, V) when p(X, V).
""")

ODD = ["x", "_x", "__x", "a b", "Abc", '"q"', "not", "f(not)", "not_a", "f(a,b)", "f(a, b)", "f(_x)", "4", "-3",
       "0", "-0", "01", "+1", " 2", "1_0", "1.5", "é", "x'", " x", "(1,2)", "()", "(1,)", 'f("s")', "f(x,Y)",
       "2147483647", "2147483648", "-2147483649", "a\nb", "f()", "f(1,", "#show", "x_", "f(g(1),2)", "f(-0)",
       "f(01)", "\\", 'a"b']
VALUES = st.one_of(st.sampled_from(ODD), st.text(max_size=5),
                   st.integers(-(2**31) - 2, 2**31 + 1), st.sampled_from([2**40, -(2**40), 2**62]),
                   st.sampled_from([1.0, 1.5, -2.0, True, False, np.int32(7), np.int64(-3)]))


def _answer(state, backend):
    try:
        return PROGRAM.which_cas(state, backend=backend)
    except OutsideFragment:
        return "outside"
    except GuardianError as refused:
        return type(refused).__name__


@settings(max_examples=300, deadline=None)
@given(st.lists(VALUES, min_size=1, max_size=3))
def test_the_vectorised_backend_reads_state_values_as_clingo_does(values):
    state = {"p": [["x", 1]] + [["x", v] for v in values]}
    clingo_answer = _answer(state, "clingo")
    vectorised = _answer(state, "vectorised")
    if vectorised == "outside":  # outside the fragment: "auto" must then be clingo's answer
        assert _answer(state, "auto") == clingo_answer
    else:
        assert vectorised == clingo_answer, (values, clingo_answer, vectorised)


def test_each_odd_value_alone():
    for value in ODD:
        test_the_vectorised_backend_reads_state_values_as_clingo_does.hypothesis.inner_test([value])


STRING_AGENTS = {"p": [["a b", 1], ["a b", 3], ['"q"', 4], ["", 0], ["x", 1], ["é", 2]]}


def test_every_agent_an_answer_lists_can_be_asked_for_by_that_name():
    # An agent whose name is a string ("a b" in a state) was listed by which_cas() as '"a b"'
    # but refused by which_cas(agents=['"a b"']), solve and check ("not an agent name").
    listed = PROGRAM.which_cas(STRING_AGENTS)
    assert {'"a b"', '""', '"\\"q\\""', '"é"', "x"} == set(listed)
    for agent, sets in listed.items():
        want = {agent: sets}
        assert PROGRAM.which_cas(STRING_AGENTS, agents=[agent]) == want
        assert PROGRAM.which_cas(STRING_AGENTS, agents=[agent], backend="auto") == want
        for session in (PROGRAM.session(), PROGRAM.session(engine.Limits(max_ground_rules=None))):
            assert session.which_cas(STRING_AGENTS, agents=[agent]) == want
            assert session.which_cas(STRING_AGENTS, candidates=want) == want
        assert [c for c in PROGRAM.solve(STRING_AGENTS, mode="cas", agents=[agent])[agent].cas if len(c) <= 1] == sets
        for fss in PROGRAM.solve(STRING_AGENTS, mode="full", agents=[agent])[agent].status_sets:
            assert PROGRAM.check(STRING_AGENTS, fss, agent=agent).feasible, (agent, fss)


# Sessions rewrite the program per state (comparisons decided on the state's values, derived
# predicates carried over from the previous state, candidates pruned): over a sequence of states
# with odd values each must answer what a fresh request answers, as must the vectorised backend
# (where inside its fragment) and "auto", with explicit candidates too.
SEQUENCE_PROGRAMS = [engine.load(text) for text in (
    """action a(X, V) for p(X, V).
action b(X, V) for p(X, V).
define big(V) when q(V), V > 2.
norm n1: forbid b(X, V) when p(X, V), big(V).
norm n2: forbid a(X, V) when q(V), V != "a b".
""",
    """action a(X, V) for p(X, V).
action c(X) for p(X, _).
define r(X) when p(X, V), q(V).
norm n1: forbid a(X, V) when r(X), V <= 0.
norm n2: oblige c(X) when p(X, V), V = "a b".
""",
    """action mv(X, V) for p(X, V) requires q(V).
norm n1: forbid mv(X, V) when p(X, V), V < 3.
norm n2: permit mv(X, V) when q(V), V >= -3.
""")]
AGENT_VALUES = st.sampled_from(["x", "y", 1, -2, "f(1)", "a b", "(x,y)", "é"])
ROWS = st.lists(st.tuples(AGENT_VALUES, VALUES) | st.lists(st.one_of(AGENT_VALUES, VALUES), min_size=2, max_size=2),
                min_size=1, max_size=3)
SEQUENCE_STATES = st.lists(st.fixed_dictionaries({"p": ROWS, "q": st.lists(st.tuples(VALUES), max_size=2)}),
                           min_size=1, max_size=4)


def _asked(ask):
    try:
        return ask()
    except OutsideFragment:
        return "outside"
    except GuardianError as refused:
        return type(refused).__name__


def _alike(want, answers: dict) -> None:
    for name, got in answers.items():
        assert got == want or (name == "vectorised" and got == "outside"), (name, want, got)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(SEQUENCE_PROGRAMS), SEQUENCE_STATES, st.data())
def test_sessions_and_backends_answer_a_sequence_of_odd_states_as_a_fresh_request(program, states, data):
    sessions = [program.session(), program.session(engine.Limits(max_ground_rules=None, max_answers=3))]
    for state in states:
        want = _asked(lambda: program.which_cas(state))
        answers = {backend: _asked(lambda: program.which_cas(state, backend=backend))
                   for backend in ("vectorised", "auto")}
        answers.update({f"session {i}": _asked(lambda: s.which_cas(state)) for i, s in enumerate(sessions)})
        _alike(want, answers)
        if not isinstance(want, dict) or not want:
            continue
        pool = sorted({a for sets in want.values() for cas in sets for a in cas}) + ['a(x,"a b")', "c(x)"]
        candidates = {agent: data.draw(st.lists(st.lists(st.sampled_from(pool), max_size=2), max_size=3))
                      for agent in want}
        want = _asked(lambda: program.which_cas(state, candidates=candidates))
        answers = {backend: _asked(lambda: program.which_cas(state, candidates=candidates, backend=backend))
                   for backend in ("vectorised", "auto")}
        answers.update({f"session {i}": _asked(lambda: s.which_cas(state, candidates=candidates))
                        for i, s in enumerate(sessions)})
        _alike(want, answers)


@pytest.mark.parametrize("text", ["action a(X) for p(X).\nnorm n: forbid a(X) when p(X), q.",
                                  "action a(X) for p(X).\nnorm n: forbid a(X) when done a(X).",  # status body
                                  "action a(X) for p(X).\nnorm n: oblige a(X) when p(X), permitted a(X)."])
@pytest.mark.parametrize("ask", [dict(agents=["zz"]), dict(agents=["x", "zz"]), dict(agents=["zz", "x"]),
                                 dict(candidates={"zz": [[], ["a(zz)"]], "x": [[], ["a(x)"]]})])
def test_an_agent_nothing_names_gets_the_empty_set_whatever_the_program(text, ask):
    # which_cas answers an agent with no action and no fact (a drone gone from the state) with
    # the empty set alone; with a status literal in a rule body it went through solve(), which
    # refused it (UnknownAgentError), so the answer depended on the program's form
    program, state = engine.load(text), {"p": [["x"]]}
    want = program.which_cas(state, **ask)
    assert want["zz"] == [[]]
    assert list(want) == list(ask.get("agents") or ask.get("candidates"))
    assert program.which_cas(state, backend="auto", **ask) == want
    assert program.session().which_cas(state, **ask) == want
    with pytest.raises(engine.UnknownAgentError, match="zz"):  # solve still refuses the typo
        program.solve(state, agents=["zz"])
