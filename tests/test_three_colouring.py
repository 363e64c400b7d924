"""Theorem 4.1 (seed chapter 4; proof in Appendix B): for a graph, the status set SS of the proof
is a Pareto-optimal feasible status set iff the graph is NOT 3-colourable.

Checked with the plain-Python reference (engine.reference_pareto.check_poss) against a
brute-force colouring check, and -- once the engine has it -- with the engine's check-poss mode
on the same instance written in the norm language."""

from __future__ import annotations

import os

import itertools

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine import reference as R
from engine import reference_pareto as P


def complete(n):
    return list(range(n)), [(i, j) for i in range(n) for j in range(i + 1, n)]


def cycle(n):
    return list(range(n)), [(i, (i + 1) % n) for i in range(n)]


def wheel(n):  # W_n: a cycle of n vertices plus a hub; odd n: not 3-colourable
    vs, es = cycle(n)
    return vs + [n], es + [(i, n) for i in range(n)]


def petersen():
    outer = [(i, (i + 1) % 5) for i in range(5)]
    inner = [(5 + i, 5 + (i + 2) % 5) for i in range(5)]
    spokes = [(i, i + 5) for i in range(5)]
    return list(range(10)), outer + inner + spokes


GRAPHS = {
    "K4": (complete(4), False),
    "W5": (wheel(5), False),
    "C5": (cycle(5), True),
    "Petersen": (petersen(), True),
    "K3": (complete(3), True),
    "W4": (wheel(4), True),
    "single vertex": (([0], []), True),
}


@pytest.mark.parametrize("name", list(GRAPHS))
def test_named_graphs(name) -> None:
    (vs, es), colourable = GRAPHS[name]
    assert P.is_three_colourable(vs, es) == colourable
    inst = P.three_colouring(vs, es)
    assert R.is_feasible(inst.gp, inst.ss, inst.agent)  # "SS is feasible and objf(SS) = 0"
    assert P.values(inst.objectives, inst.ss) == {"colours": 0}
    result = P.check_poss(inst.gp, inst.objectives, inst.agent, inst.ss, time_limit=20)
    assert result.feasible
    assert result.poss == (not colourable)
    if colourable:  # the dominating FSS is the proof's SS' for some 3-colouring
        colour = {}
        for op, a in result.dominating:
            if op == "Do" and a.startswith("coloring_a("):
                _, v, c = a[len("coloring_a("):-1].split(",")
                assert v not in colour
                colour[v] = c
        assert set(colour) == set(inst.vertices)
        assert all(colour[a] != colour[b] for a, b in inst.edges)


def test_monotonicity_of_the_reduction_objective() -> None:
    inst = P.three_colouring(*complete(3))
    assert P.monotonicity(inst.objectives[0]).strongly_monotonic


@st.composite
def graphs(draw, max_vertices=6):
    n = draw(st.integers(1, max_vertices))
    pairs = list(itertools.combinations(range(n), 2))
    edges = [p for p in pairs if draw(st.booleans())] if pairs else []
    return list(range(n)), edges


@settings(max_examples=int(os.environ.get("PARETO_EXAMPLES", 25)), deadline=None, suppress_health_check=list(HealthCheck))
@given(graphs())
def test_random_graphs(graph) -> None:
    vs, es = graph
    inst = P.three_colouring(vs, es)
    result = P.check_poss(inst.gp, inst.objectives, inst.agent, inst.ss, time_limit=20)
    assert result.feasible and result.poss == (not P.is_three_colourable(vs, es))


def test_small_instance_against_every_fss() -> None:
    """On a single edge the Do-set search agrees with plain enumeration of all CASs."""
    inst = P.three_colouring([0, 1], [(0, 1)])
    best = max(P.utilities(inst.objectives, R.closure(inst.gp, {("Do", a) for a in x}, inst.agent))
               for x in R.cas_enumerate(inst.gp, inst.agent))
    assert best == (2,)
    assert not P.check_poss(inst.gp, inst.objectives, inst.agent, inst.ss).poss


# ------------------------------------------------------------------ the same through the engine


def _engine():
    import engine

    return engine


def test_norm_text_is_accepted_and_agrees() -> None:
    """The norm-language version loads, SS is feasible there too, and on a triangle the engine's
    CASs are the reference's."""
    engine = _engine()
    inst = P.three_colouring(*complete(3))
    program = engine.load(inst.text)
    assert program.counts()["objectives"] == 1
    assert program.check(inst.state, inst.ss_text(), agent=inst.agent).feasible
    cas = program.solve(inst.state, mode="cas")[inst.agent].cas
    assert cas == [sorted(x) for x in R.cas_enumerate(inst.gp, inst.agent)]


# The engine's check-poss mode (issue 3).
ENGINE_GRAPHS = ["K4", "W5", "C5", "Petersen", "K3", "single vertex"]


@pytest.mark.parametrize("name", ENGINE_GRAPHS)
def test_engine_check_poss(name) -> None:
    engine = _engine()
    (vs, es), colourable = GRAPHS[name]
    inst = P.three_colouring(vs, es)
    program = engine.load(inst.text)
    result = program.check_poss(inst.state, inst.ss_text(), agent=inst.agent)
    assert result.poss == (not colourable)
    if colourable:
        atoms = result.dominating["status_set"]
        assert atoms
        done = [a.split(" ", 1)[1] for a in atoms if a.startswith("Do coloring_a(")]
        assert len(done) == len(vs)
    else:
        assert not result.dominating


@settings(max_examples=int(os.environ.get("PARETO_EXAMPLES", 10)), deadline=None, suppress_health_check=list(HealthCheck))
@given(graphs(max_vertices=5))
def test_engine_check_poss_random(graph) -> None:
    engine = _engine()
    vs, es = graph
    inst = P.three_colouring(vs, es)
    result = engine.load(inst.text).check_poss(inst.state, inst.ss_text(), agent=inst.agent)
    assert result.poss == (not P.is_three_colourable(vs, es))
