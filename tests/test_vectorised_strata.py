"""engine.vectorised: define strata that share evaluated body prefixes answer as clingo does.

The vectorised evaluator shares the evaluation of a body's beginning between the rules of a
non-recursive stratum, the action domains and the norms (``VecEval.solve_shared``); a recursive
stratum re-evaluates its bodies while its own relation grows, so it must not.  The program
below has both: four helpers over the same three-literal join that differ only in their last
comparison (as GUARDIAN's utility predicates do), a transitive closure whose two rules begin
like those helpers, and norms and domains that read all of them.  On random states the
vectorised backend must answer clingo's ``which_cas`` and the plain-Python oracle.
"""

from __future__ import annotations

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from engine import load
from engine.vectorised.fragment import FastProgram
from plain_cas import cas_entries

AGENTS = ("a", "b")
PLACES = (1, 2, 3, 4)

PROGRAM = load("""
param k = 1.5.
define below(X) when u(X, V), e(X, Y), u(Y, W), W < V.
define not_below_k(X) when u(X, V), e(X, Y), u(Y, W), W >= k * V.
define below_k(X) when u(X, V), e(X, Y), u(Y, W), W < k * V.
define far_above(X) when u(X, V), e(X, Y), u(Y, W), W >= 2 * V.
define low(X) when below(X), not not_below_k(X).
define all_above(X) when u(X, _), not below_k(X).
define reach(X, Y) when u(X, V), e(X, Y).
define reach(X, Z) when u(X, V), e(X, Y), reach(Y, Z).
action stay(A) for ag(A).
action go(A, X) for ag(A), at(A, P), reach(P, X) requires not low(X).
action mark(A, X) for ag(A), at(A, P), e(P, X), u(X, _).
norm n1: forbid go(A, X) when ag(A), at(A, P), reach(P, X), far_above(X).
norm n2: oblige stay(A) when ag(A), at(A, P), all_above(P), not low(P).
norm n3: forbid mark(A, X) when ag(A), at(A, P), e(P, X), below(X).
norm n4: permit go(A, X) when ag(A), at(A, P), e(P, X), low(X).
constraint c1: never do go(A, X), do go(A, Y), X != Y.
constraint c2: never do stay(A), do go(A, _).
constraint c3: never do mark(A, X), do go(A, _).
""")


@st.composite
def states(draw) -> dict:
    """Agents placed on random places of a random graph with random values."""
    pairs = st.tuples(st.sampled_from(PLACES), st.sampled_from(PLACES))
    agents = [a for a in AGENTS if draw(st.booleans()) or a == "a"]
    return {
        "ag": [(a,) for a in agents],
        "at": [(a, draw(st.sampled_from(PLACES))) for a in agents],
        "e": sorted(set(draw(st.lists(pairs, max_size=10)))),
        "u": [(x, draw(st.integers(-3, 8))) for x in PLACES if draw(st.integers(0, 4))],
    }


def _singles(state: dict) -> dict[str, list[str]]:
    actions = sorted(PROGRAM.ground(state).actions)
    return {a: [x for x in actions if x.split("(")[1].rstrip(")").split(",")[0] == a]
            for (a,) in state["ag"]}


# A path of three edges: reach(1, 4) needs the recursive rule's third round, which a shared
# (hence stale) prefix of that rule would never run.
CHAIN = {"ag": [("a",)], "at": [("a", 1)], "e": [(1, 2), (2, 3), (3, 4)],
         "u": [(1, 1), (2, 1), (3, 3), (4, 1)]}


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(states(), min_size=1, max_size=3))
@example([CHAIN])
def test_shared_prefixes_in_define_strata_answer_as_clingo_and_the_oracle(sequence) -> None:
    backend = PROGRAM.vectorised()  # one backend across the states: its caches carry over
    for state in sequence:
        agents = [a for (a,) in state["ag"]]
        assert PROGRAM.which_cas(state, agents=agents, backend="vectorised") == \
            PROGRAM.which_cas(state, agents=agents, backend="clingo"), state
        singles = _singles(state)
        want = cas_entries(FastProgram(PROGRAM), state, agents, singles)
        got = backend.single_cas(state, singles)
        assert got == {a: None if w is None else set(w) for a, w in want.items()}, state
        evaluation = backend.evaluate(state)
        assert evaluation.single_cas(singles) == got
        assert evaluation.norm_heads() == backend.norm_heads(state)
