"""Every backend reads a state's values alike: the clingo backend and the vectorised one give
the same answer, or the same refusal, for any argument a user can put in a state (odd strings
that read as terms or not, keywords, non-ASCII, integers at clingo's range ends, floats, booleans).
The vectorised backend once read "_x" as a constant, "a b" as an error, "é" as a crash in clingo's
parser, and a column starting with an integer through numpy ("+1" -> 1, 1.5 -> 1, True -> 1)."""

from __future__ import annotations

import numpy as np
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
