"""engine.reference_pareto: Algorithms 2-6 of the seed against brute force (random programs from
tests/strategies.py with 1-3 random objectives) and on hand examples; also the engine's ``poss``
and ``front`` modes against the same brute force."""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine import reference as R
from engine import reference_pareto as P
from engine.ground import GroundInvariant, GroundObjective, GroundProgram, GroundRule, format_status, parse_status
from tests.strategies import cases

SETTINGS = settings(max_examples=int(os.environ.get("PARETO_EXAMPLES", 40)), deadline=None, suppress_health_check=list(HealthCheck))


# ------------------------------------------------------------------ random objectives


@st.composite
def objectives_for(draw, case, sign: int | None = None, do_only: bool = False, n: tuple[int, int] = (1, 3)):
    """1-3 objectives over the case's status atoms. ``sign``: utility sign of every weight
    (+1 monotonic, -1 anti-monotonic, None any); ``do_only``: only Do atoms (strong forms)."""
    names = [a.name for a in case.actions]
    ops = ("Do",) if do_only else ("F", "P", "O", "Do")
    out = []
    for k in range(draw(st.integers(*n))):
        sense = draw(st.sampled_from(("maximize", "minimize")))
        terms = []
        for _ in range(draw(st.integers(1, 4))):
            w = draw(st.integers(1, 3)) if sign is not None else draw(st.integers(-3, 3))
            if sign is not None:
                w *= sign if sense == "maximize" else -sign
            terms.append((w, (draw(st.sampled_from(ops)), draw(st.sampled_from(names)))))
        out.append(GroundObjective(f"o{k}", sense, tuple(terms)))
    return out


def fss_of(gp, group):
    return R.brute_force_fss(gp, group)


def front_vectors(gp, objs, group):
    return {u for u, _ in P.pareto_front_brute_force(gp, objs, group)}


def groups(case):
    return sorted({a.name.split("(")[1].rstrip(")") for a in case.actions})


# ------------------------------------------------------------------ Algorithm 2 and the front


@SETTINGS
@given(st.data())
def test_baseline_returns_a_poss(data) -> None:
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case))
    for g in groups(case):
        result = P.poss_baseline(case.gp, objs, g)
        every = fss_of(case.gp, g)
        if not every:
            assert result.status_set is None
            continue
        assert R.is_feasible(case.gp, result.status_set, g)
        assert result.utilities in front_vectors(case.gp, objs, g)
        assert not any(P.dominates(P.utilities(objs, s), result.utilities) for s in every)


@SETTINGS
@given(st.data())
def test_front_is_non_dominated_and_complete(data) -> None:
    case = data.draw(cases(max_agents=1, max_actions=3))
    objs = data.draw(objectives_for(case))
    g = groups(case)[0]
    every = fss_of(case.gp, g)
    front = P.pareto_front_brute_force(case.gp, objs, g)
    vectors = [u for u, _ in front]
    assert len(vectors) == len(set(vectors))
    for u, sets in front:
        assert sets and all(P.utilities(objs, s) == u for s in sets)
        assert not any(P.dominates(P.utilities(objs, s), u) for s in every)
    on_front = {s for _, sets in front for s in sets}
    for s in every:  # every FSS off the front is dominated by a front vector
        if s not in on_front:
            assert any(P.dominates(u, P.utilities(objs, s)) for u in vectors)


# ------------------------------------------------------------------ Algorithms 3 and 4


def _level_claims(objs, every, result, level):
    """What Algorithms 3/4 guarantee (see the module docstring of engine.reference_pareto):
    the result is on the first feasible level and no FSS above a first-level FSS dominates it;
    if that level is 0 (LSS itself / Do(LSS) is feasible), it is a POSS."""
    first = min(level(s) for s in every)
    assert level(result.status_set) == first
    base = [s for s in every if level(s) == first]
    return first, base


@SETTINGS
@given(st.data())
def test_wam(data) -> None:
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case, sign=-1))
    assert all(P.monotonicity(o).weakly_anti_monotonic for o in objs)
    for g in groups(case):
        every = fss_of(case.gp, g)
        result = P.poss_wam(case.gp, objs, g)
        if not every:
            assert result.status_set is None
            continue
        assert R.is_feasible(case.gp, result.status_set, g)
        first, base = _level_claims(objs, every, result, len)
        above = [s for s in every if any(b <= s for b in base)]
        assert not any(P.dominates(P.utilities(objs, s), result.utilities) for s in above)
        if first == len(R.least_status_set(case.gp, g) | R.derived_outside(R.GroupView.of(case.gp, g), R.least_status_set(case.gp, g))):
            assert result.utilities in front_vectors(case.gp, objs, g)


def _do(s):
    return frozenset(a for op, a in s if op == "Do")


@SETTINGS
@given(st.data())
def test_sam(data) -> None:
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case, sign=-1, do_only=True))
    assert all(P.monotonicity(o).strongly_anti_monotonic for o in objs)
    for g in groups(case):
        every = fss_of(case.gp, g)
        result = P.poss_sam(case.gp, objs, g)
        literal = P.poss_sam(case.gp, objs, g, literal=True)
        if not every:
            assert result.status_set is None and literal.status_set is None
            continue
        assert R.is_feasible(case.gp, result.status_set, g)
        assert R.is_feasible(case.gp, literal.status_set, g)
        assert result.utilities == literal.utilities
        first, base = _level_claims(objs, every, result, lambda s: len(_do(s)))
        above = [s for s in every if any(_do(b) <= _do(s) for b in base)]
        assert not any(P.dominates(P.utilities(objs, s), result.utilities) for s in above)
        if first == len(_do(R.least_status_set(case.gp, g))):
            assert result.utilities in front_vectors(case.gp, objs, g)


# ------------------------------------------------------------------ Algorithms 5 and 6


@SETTINGS
@given(st.data(), st.integers(1, 4), st.integers(0, 3))
def test_wma_returns_feasible_or_bottom_exactly_when_none(data, tau, seed) -> None:
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case, sign=1))
    assert all(P.monotonicity(o).weakly_monotonic for o in objs)
    for g in groups(case):
        every = fss_of(case.gp, g)
        result = P.poss_wma(case.gp, objs, g, tau=tau, seed=seed)
        # every FSS lies below some initial set and is reachable by the allowed deletions,
        # so Algorithm 5 answers ⊥ only when there is no FSS at all
        assert (result.status_set is None) == (not every)
        if every:
            assert R.is_feasible(case.gp, result.status_set, g)
            assert result.status_set in every
        again = P.poss_wma(case.gp, objs, g, tau=tau, seed=seed)
        assert again.status_set == result.status_set  # seeded


@SETTINGS
@given(st.data(), st.integers(1, 4), st.integers(0, 3))
def test_sma_returns_feasible(data, tau, seed) -> None:
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case, sign=1, do_only=True))
    assert all(P.monotonicity(o).strongly_monotonic for o in objs)
    for g in groups(case):
        every = fss_of(case.gp, g)
        result = P.poss_sma(case.gp, objs, g, tau=tau, seed=seed)
        if result.status_set is not None:
            assert R.is_feasible(case.gp, result.status_set, g)
        if not every:
            assert result.status_set is None


@SETTINGS
@given(st.data())
def test_check_poss_matches_the_front(data) -> None:
    case = data.draw(cases(max_agents=1, max_actions=3))
    do_only = data.draw(st.booleans())
    objs = data.draw(objectives_for(case, do_only=do_only))
    g = groups(case)[0]
    vectors = front_vectors(case.gp, objs, g)
    for s in fss_of(case.gp, g)[:6]:
        result = P.check_poss(case.gp, objs, g, s)
        assert result.feasible and result.poss == (P.utilities(objs, s) in vectors)
        if not result.poss:
            assert R.is_feasible(case.gp, result.dominating, g)
            assert P.dominates(P.utilities(objs, result.dominating), P.utilities(objs, s))


# ------------------------------------------------------------------ hand examples

X = "x"
K, A, B, C = "act(x,k)", "act(x,a)", "act(x,b)", "act(x,c)"


def counterexample() -> tuple[GroundProgram, list[GroundObjective]]:
    """LSS = {Do k, P k} is infeasible: k adds `bad`, which the invariant allows only with
    `fix`; a and b both add `fix`, but b needs c (rule Do c <- Do b).  Objective -5 [Do a]."""
    acts = frozenset({K, A, B, C})
    gp = GroundProgram(
        actions=acts, pre=acts,
        rules=(GroundRule("force", ("Do", K)), GroundRule("needs_c", ("Do", C), (("Do", B),))),
        invariants=(GroundInvariant("fixed", frozenset({"bad"}), frozenset({"fix"})),),
        state=frozenset(), adds={K: frozenset({"bad"}), A: frozenset({"fix"}), B: frozenset({"fix"})},
    )
    return gp, [GroundObjective("cost", "minimize", ((5, ("Do", A)),))]


def test_wam_sam_not_exact_in_general() -> None:
    """Theorems 4.3/4.4 as stated fail: the first feasible level holds only {Do a} (cost 5),
    but {Do b, Do c} on a higher level costs 0 and contains no first-level FSS."""
    gp, objs = counterexample()
    assert all(P.monotonicity(o).strongly_anti_monotonic for o in objs)
    best = P.poss_baseline(gp, objs, X)
    assert best.values == {"cost": 0} and set(best.cas) == {K, B, C}
    for algorithm in (P.poss_wam, P.poss_sam):
        result = algorithm(gp, objs, X)
        assert result.values == {"cost": 5} and set(result.cas) == {K, A}
        check = P.check_poss(gp, objs, X, result.status_set)
        assert not check.poss and _do(check.dominating) == {K, B, C}


def test_wam_returns_lss_when_feasible() -> None:
    acts = frozenset({A, B})
    gp = GroundProgram(actions=acts, pre=acts, rules=(GroundRule("p", ("P", A)),))
    objs = [GroundObjective("shifts", "minimize", ((1, ("Do", A)), (1, ("P", B))))]
    result = P.poss_wam(gp, objs, X)
    assert result.status_set == frozenset({("P", A)}) and result.inspected == 1
    assert P.check_poss(gp, objs, X, result.status_set).poss
    assert P.poss_sam(gp, objs, X).status_set == frozenset({("P", A)})


def test_approximations_on_a_hand_example() -> None:
    # a and b cannot both be done (definite-free denial via invariant); rewards for doing
    acts = frozenset({A, B})
    gp = GroundProgram(actions=acts, pre=acts,
                       invariants=(GroundInvariant("one", frozenset({"ra", "rb"})),),
                       adds={A: frozenset({"ra"}), B: frozenset({"rb"})})
    objs = [GroundObjective("ga", "maximize", ((1, ("Do", A)),)), GroundObjective("gb", "maximize", ((1, ("Do", B)),))]
    front = P.pareto_front_brute_force(gp, objs, X)
    assert [u for u, _ in front] == [(0, 1), (1, 0)]
    for algorithm in (P.poss_wma, P.poss_sma):
        for seed in range(5):
            r = algorithm(gp, objs, X, tau=2, seed=seed)
            assert R.is_feasible(gp, r.status_set, X)
    assert P.poss_baseline(gp, objs, X).utilities == (1, 0)  # lexicographic pick


def test_bottom_everywhere() -> None:
    gp = GroundProgram(actions=frozenset({A}), pre=frozenset(), rules=(GroundRule("o", ("O", A)),))
    objs = [GroundObjective("o", "maximize", ((1, ("Do", A)),))]
    for name, algorithm in P.ALGORITHMS.items():
        assert algorithm(gp, objs, X).status_set is None, name


def test_timeouts() -> None:
    acts = frozenset(f"act(x,{i})" for i in range(12))
    gp = GroundProgram(actions=acts, pre=acts)
    objs = [GroundObjective("n", "maximize", tuple((1, ("P", a)) for a in sorted(acts)))]
    with pytest.raises(P.ReferenceTimeout):
        P.poss_baseline(gp, objs, X, time_limit=0.05)


def test_dominates_and_monotonicity() -> None:
    assert P.dominates((1, 2), (1, 1)) and not P.dominates((1, 1), (1, 1)) and not P.dominates((2, 0), (1, 1))
    assert P.non_dominated([(1, 1), (2, 0), (0, 0), (1, 1)]) == [(1, 1), (2, 0)]
    m = P.monotonicity(GroundObjective("o", "minimize", ((1, ("Do", A)), (2, ("Do", B)))))
    assert m.labels() == ["weakly anti-monotonic", "strongly anti-monotonic"]
    m = P.monotonicity(GroundObjective("o", "maximize", ((1, ("P", A)),)))
    assert m.labels() == ["weakly monotonic"]
    m = P.monotonicity(GroundObjective("o", "maximize", ((1, ("P", A)), (-1, ("Do", B)))))
    assert m.labels() == []
    assert P.monotonicity(GroundObjective("o", "maximize", ())).labels() == [
        "weakly monotonic", "strongly monotonic", "weakly anti-monotonic", "strongly anti-monotonic"]
    assert P.flip(GroundObjective("o", "maximize", ((1, ("P", A)),))).sense == "minimize"


# ------------------------------------------------------------------ the engine against brute force


def objective_text(objs: list[GroundObjective]) -> str:
    words = {"F": "forbidden", "P": "permitted", "O": "obligatory", "Do": "done"}
    lines = []
    for o in objs:
        elements = " ; ".join(f"{w} : {words[op]} {a}" for w, (op, a) in o.terms)
        lines.append(f"objective {o.name}: {o.sense} sum {{ {elements} }}.")
    return "\n".join(lines) + "\n"


def _engine():
    import engine

    return engine


@settings(max_examples=int(os.environ.get("PARETO_EXAMPLES", 30)), deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_engine_front_and_poss_match_brute_force(data) -> None:
    engine = _engine()
    case = data.draw(cases(max_agents=2, max_actions=2))
    objs = data.draw(objectives_for(case))
    program = engine.load(case.text + objective_text(objs))
    together = program.solve(case.state, mode="front")
    for g in groups(case):
        front = program.solve(case.state, mode="front", agents=[g])
        poss = program.solve(case.state, mode="poss", agents=[g])
        if g in together.agents:  # an agent without domain actions is only answered when named
            assert together.agents[g] == front.agents.get(g)
        expected = front_vectors(case.gp, objs, g)
        answer = front.agents.get(g)
        if not expected:
            assert answer is None or not answer.feasible
            continue
        got = {tuple(o.utility(frozenset(parse_status(a) for a in point["status_set"])) for o in objs)
               for point in answer.front}
        assert got == expected
        p = poss[g].poss
        assert tuple(o.utility(frozenset(parse_status(a) for a in p["status_set"])) for o in objs) in expected
        assert R.is_feasible(case.gp, frozenset(parse_status(a) for a in p["status_set"]), g)


def test_engine_front_several_agents_in_one_call() -> None:
    engine = _engine()
    text = ("action act_a1(a).\naction act_b1(b).\n"
            "objective o0: minimize sum { -1 : forbidden act_b1(b) }.\n")
    program = engine.load(text)
    alone = program.solve({}, mode="front", agents=["b"])["b"].front
    together = program.solve({}, mode="front")["b"].front
    assert alone == [{"status_set": ["F act_b1(b)"], "cas": [], "objectives": {"o0": -1}}]
    assert together == alone


def test_format_roundtrip() -> None:
    assert parse_status(format_status(("Do", A))) == ("Do", A)
