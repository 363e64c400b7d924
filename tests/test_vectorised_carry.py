"""engine.vectorised: values carried from the previous state answer as a fresh evaluation does.

One backend evaluating a sequence of states keeps, per action domain and per norm, the value of
the last state with the rows of the relations it reads (``VecEval.carried``), and reuses it
while those rows are equal.  Here a state is edited one relation at a time (so most relations
keep their rows, some as the same list, some as an equal copy), and every answer of the
persistent backend must equal a fresh backend's for the same state, which can carry nothing,
and clingo's ``which_cas``.
"""

from __future__ import annotations

import copy

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.vectorised import Vectorised
from test_vectorised_strata import PROGRAM, _singles, states

RELATIONS = ("ag", "at", "e", "u")


@st.composite
def edited_sequences(draw) -> list[dict]:
    """A state, then states that each replace one relation of the one before (or none)."""
    state = draw(states())
    sequence = [state]
    for _ in range(draw(st.integers(1, 5))):
        new = draw(states())
        edited = {k: (v if draw(st.booleans()) else copy.deepcopy(v)) for k, v in state.items()}
        which = draw(st.sampled_from((*RELATIONS, None)))
        if which is not None:
            edited[which] = new[which]
        # `at` names only placed agents: keep it to the agents of `ag`
        agents = {a for (a,) in edited["ag"]}
        edited["at"] = [row for row in edited["at"] if row[0] in agents] or \
            [(a, 1) for a in sorted(agents)]
        sequence.append(edited)
        state = edited
    return sequence


def _answers(backend: Vectorised, state: dict) -> tuple:
    evaluation = backend.evaluate(state)
    singles = _singles(state)
    agents = [a for (a,) in state["ag"]]
    return (evaluation.single_cas(singles), evaluation.norm_heads(),
            evaluation.which_cas(agents, None))


@settings(max_examples=120, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(edited_sequences())
def test_carried_values_answer_as_a_fresh_evaluation(sequence) -> None:
    persistent = Vectorised(PROGRAM)
    for state in sequence:
        got = _answers(persistent, state)
        assert got == _answers(Vectorised(PROGRAM), state), state
        agents = [a for (a,) in state["ag"]]
        assert got[2] == PROGRAM.which_cas(state, agents=agents, backend="clingo"), state


def test_an_equal_state_reuses_the_carried_values() -> None:
    """The second of two equal states evaluates no action domain or norm body again."""
    state = {"ag": [("a",)], "at": [("a", 1)], "e": [(1, 2), (2, 3)],
             "u": [(1, 1), (2, 5), (3, 3)]}
    backend = Vectorised(PROGRAM)
    first = _answers(backend, state)
    carried = dict(backend._vp.carry)
    assert carried  # every domain and norm of PROGRAM reads only state relations
    second = _answers(backend, copy.deepcopy(state))
    assert second == first
    assert all(backend._vp.carry[k][1] is v[1] for k, v in carried.items())
