"""Pareto modes against brute force (all FSSs, then the non-dominated filter) and asprin."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from dataclasses import dataclass

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import engine
from engine import reference as R
from engine.ground import GroundObjective, agent_of, format_status
from strategies import BODY_WORD, cases


@dataclass(frozen=True)
class Element:
    weight: int
    op: str
    action: str
    cond: str | None  # a 0-ary state atom that must hold, or None


@dataclass(frozen=True)
class Objective:
    name: str
    sense: str
    elements: tuple[Element, ...]

    def text(self) -> str:
        parts = []
        for e in self.elements:
            cond = f", {e.cond}" if e.cond else ""
            parts.append(f"{e.weight} : {BODY_WORD[e.op]} {e.action}{cond}")
        return f"objective {self.name}: {self.sense} sum {{ {' ; '.join(parts)} }}."

    def ground(self, case) -> GroundObjective:
        terms = tuple((e.weight, (e.op, e.action)) for e in self.elements
                      if e.action in case.gp.actions and (e.cond is None or e.cond in case.facts))
        return GroundObjective(self.name, self.sense, terms)


@st.composite
def pareto_cases(draw):
    case = draw(cases(max_agents=2, max_actions=2, max_rules=4))
    actions = [a.name for a in case.actions]
    objectives = []
    for k in range(draw(st.integers(1, 3))):
        elements = tuple(
            Element(draw(st.integers(-3, 3)), draw(st.sampled_from(("F", "P", "O", "Do"))),
                    draw(st.sampled_from(actions)), draw(st.sampled_from((None, "q1", "q2"))))
            for _ in range(draw(st.integers(1, 3))))
        objectives.append(Objective(f"o{k}", draw(st.sampled_from(("maximize", "minimize"))), elements))
    return case, tuple(objectives)


def brute_front(case, objectives, group):
    """{utility vector: [FSS, ...]} for the non-dominated vectors."""
    ground = [o.ground(case) for o in objectives]
    vectors: dict[tuple[int, ...], list] = {}
    for ss in R.brute_force_fss(case.gp, group):
        vectors.setdefault(tuple(g.utility(ss) for g in ground), []).append(ss)
    best = {v: s for v, s in vectors.items()
            if not any(all(a >= b for a, b in zip(w, v)) and w != v for w in vectors)}
    return best, ground


def user_values(ground, vector):
    return {g.name: (u if g.sense == "maximize" else -u) for g, u in zip(ground, vector)}


def groups_of(case):
    return sorted({agent_of(a) for a in case.gp.actions})


SETTINGS = settings(max_examples=120, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@SETTINGS
@given(pareto_cases())
def test_front_equals_brute_force(data):
    case, objectives = data
    text = case.text + "\n" + "\n".join(o.text() for o in objectives) + "\n"
    program = engine.load(text)
    answer = program.solve(case.state, mode="front")
    for group in groups_of(case):
        best, ground = brute_front(case, objectives, group)
        result = answer[group]
        assert result.feasible == bool(best)
        if not best:
            continue
        expected = sorted(tuple(sorted(user_values(ground, v).items())) for v in best)
        got = sorted(tuple(sorted(p["objectives"].items())) for p in result.front)
        assert got == expected
        for point in result.front:  # each representative is feasible and has its vector
            ss = frozenset(engine.ground.parse_status(a) for a in point["status_set"])
            assert R.is_feasible(case.gp, ss, group)
            assert user_values(ground, tuple(g.utility(ss) for g in ground)) == point["objectives"]
        poss = program.solve(case.state, mode="poss", agents=[group])[group].poss
        assert tuple(sorted(poss["objectives"].items())) in expected and poss["optimal"]


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(pareto_cases(), st.randoms(use_true_random=False))
def test_check_poss_agrees_with_brute_force(data, rnd):
    case, objectives = data
    text = case.text + "\n" + "\n".join(o.text() for o in objectives) + "\n"
    program = engine.load(text)
    for group in groups_of(case):
        every = R.brute_force_fss(case.gp, group)
        if not every:
            continue
        best, ground = brute_front(case, objectives, group)
        ss = rnd.choice(every)
        result = program.check_poss(case.state, [format_status(a) for a in ss], agent=group)
        vector = tuple(g.utility(ss) for g in ground)
        assert result.feasible and result.poss == (vector in best)
        if not result.poss:
            better = frozenset(engine.ground.parse_status(a) for a in result.dominating["status_set"])
            w = tuple(g.utility(better) for g in ground)
            assert R.is_feasible(case.gp, better, group)
            assert all(a >= b for a, b in zip(w, vector)) and w != vector


def test_fractional_weights_are_exact():
    program = engine.load("param w = 0.1.\naction a(x).\naction b(x).\n"
                          "objective o: maximize sum { w : done a(x) ; w : done b(x) }.\n"
                          "constraint one: never do a(X), do b(X).\n")
    front = program.solve(None, mode="front")["x"].front
    assert [p["objectives"]["o"] for p in front] == [0.1]


def test_choose_methods_are_deterministic():
    text = "action a(x, 1..1).\n"
    program = engine.load("action a(x, K) for k(K).\n"
                          "objective o1: maximize sum { K : done a(x, K) }.\n"
                          "objective o2: minimize sum { 1 : done a(x, K), k(K) }.\n"
                          "constraint one: never do a(x, K), do a(x, L), K != L.\n")
    state = {"k": [[1], [2], [3], [4]]}
    front = program.solve(state, mode="front")["x"].front
    assert len(front) == 2  # doing nothing (o2 = 0) or the best single action (o1 = 4)
    for spec in ("random:3", "weighted:o1=1,o2=1", "centrality", "centrality:pagerank"):
        first = program.solve(state, mode="poss", choose=spec)["x"].poss
        again = program.solve(state, mode="poss", choose=spec)["x"].poss
        assert first == again and first["objectives"] in [p["objectives"] for p in front]
    assert program.solve(state, mode="poss", choose="weighted:o1=1,o2=10")["x"].poss["objectives"] == {"o1": 0, "o2": 0}
    with pytest.raises(engine.StatusSetError):
        program.solve(state, mode="poss", choose="weighted:nope=1")
    assert text


TRADE_OFF = ("action a(x, K) for k(K).\n"
             "objective o1: maximize sum { K : done a(x, K) }.\n"
             "objective o2: maximize sum { 7 - K : done a(x, K) }.\n"
             "constraint one: never do a(x, K), do a(x, L), K != L.\n")


def test_centrality_clusters_a_front_of_six_points():
    """Six points (the old 2-point test never reached k-means): the pick is on the front, is the
    same every time, and is the one scikit-learn's k-means gave before SciPy's replaced it."""
    program = engine.load(TRADE_OFF)
    state = {"k": [[i] for i in range(1, 7)]}
    front = [p["objectives"] for p in program.solve(state, mode="front")["x"].front]
    assert len(front) == 6
    picks = {spec: program.solve(state, mode="poss", choose=spec)["x"].poss["objectives"]
             for spec in ("centrality", "centrality:pagerank", "centrality:5")}
    assert all(pick in front for pick in picks.values())
    assert picks == {"centrality": {"o1": 4, "o2": 3}, "centrality:pagerank": {"o1": 6, "o2": 1},
                     "centrality:5": {"o1": 4, "o2": 3}}


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**16), st.integers(2, 4))
def test_scipy_kmeans_finds_the_partition_of_separated_blobs(seed, k):
    """The engine's k-means (SciPy) recovers well-separated clusters exactly, as scikit-learn's does."""
    import numpy as np

    from engine.pareto import _kmeans

    rng = np.random.default_rng(seed)
    centres = np.arange(k)[:, None] * 100.0 + rng.normal(size=(k, 2))
    truth = np.repeat(np.arange(k), 5)
    points = centres[truth] + rng.uniform(-1, 1, size=(len(truth), 2))
    labels = _kmeans(points, k, seed)
    same = truth[:, None] == truth[None, :]
    assert ((labels[:, None] == labels[None, :]) == same).all()


# ---------------------------------------------------------------- asprin, an independent tool

ASPRIN = shutil.which("asprin", path=str(Path(sys.executable).parent)) or shutil.which("asprin")


def asprin_front(program, case, group, objectives) -> set[frozenset]:
    """Run asprin's pareto preference over the same feasibility program; return the vectors."""
    from engine import solver
    from engine.facts import state_to_text

    compiled = program.compiled()
    text = solver.program_text(program._meta, compiled, ["lss", "fss", "one"], state_to_text(case.state))
    # A file run by asprin grounds `base` only: put every part there, and make the group active.
    text = "\n".join(line for line in text.splitlines() if not line.startswith("#program "))
    text = text.replace("#external _active(G) : _grp(G).", "")
    from engine.compiler import OP_CONST

    prefs = []
    for o, ground in zip(objectives, (o.ground(case) for o in objectives)):
        kind = "more(weight)" if o.sense == "maximize" else "less(weight)"
        # one element per ground instance; the weight tuple carries the instance, or equal weights merge
        elements = [f"{w},{k},{OP_CONST[op]},{a} :: _st({OP_CONST[op]},{group},{a})"
                    for k, (w, (op, a)) in enumerate(ground.terms) if agent_of(a) == group]
        prefs.append(f"#preference({o.name},{kind}) {{ {'; '.join(elements) or '0,none :: _none'} }}.")
    body = "\n".join([text, f"_active({group}).", "#defined _none/0.", *prefs,
                      f"#preference(all,pareto) {{ {'; '.join('**' + o.name for o in objectives)} }}.",
                      "#optimize(all).", "#show _st/3."])
    with tempfile.NamedTemporaryFile("w", suffix=".lp", delete=False) as handle:
        handle.write(body)
    out = subprocess.run([ASPRIN, handle.name, "0"], capture_output=True, text=True, timeout=120).stdout
    Path(handle.name).unlink()
    vectors = set()
    for answer in re.findall(r"Answer: \d+\n(.*)\nOPTIMUM FOUND", out):
        atoms = set(re.findall(r"_st\((\w+),[^,]+,(.*?)\)(?= _st|$)", answer))
        ss = frozenset((engine.compiler.CONST_OP[op], action) for op, action in atoms)
        vectors.add(ss)
    return vectors


@pytest.mark.skipif(ASPRIN is None, reason="asprin is a test dependency (pip install asprin)")
@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(pareto_cases())
def test_front_equals_asprin_pareto(data):
    case, objectives = data
    text = case.text + "\n" + "\n".join(o.text() for o in objectives) + "\n"
    program = engine.load(text)
    answer = program.solve(case.state, mode="front")
    for group in groups_of(case)[:1]:
        if not answer[group].feasible:
            continue
        ground = [o.ground(case) for o in objectives]
        sets = asprin_front(program, case, group, objectives)
        asprin_vectors = {tuple(sorted(user_values(ground, tuple(g.utility(s) for g in ground)).items()))
                          for s in sets}
        ours = {tuple(sorted(p["objectives"].items())) for p in answer[group].front}
        assert asprin_vectors == ours
