"""Differential tests: every backend's answers must equal the plain-Python reference exactly.

Random small programs (tests/strategies.py) are rendered as norm text + a state and, separately,
as the ground program the reference reads.  For every agent and for joint mode, the engine's
``lss``, ``cas`` and ``full`` answers and its feasible flags must be those of
``engine.reference`` (brute force, closure-based CAS test, Algorithm 1), ``Program.check`` must
agree with ``reference.check`` on random status sets, the reference must answer the same on
``Program.ground`` as on the strategy's own ground program, and every backend of ``which_cas``
(clingo, vectorised, auto) must answer brute force's candidates.

The engine tests skip hypothesis' shrink phase (one example costs ~50 ms, and shrinking a
failure took over five minutes); the ``@example`` cases are minimal reproductions of
disagreements found so far and run first.
"""

from __future__ import annotations

import dataclasses
import random
import zlib
from dataclasses import dataclass

import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from engine import OutsideFragment, RequestError, StateError
from engine import reference as R
from engine.ground import GroundProgram, StatusAtom, format_status
from strategies import Action, Case, Constraint, Invariant, Rule, cases

from engine.program import load
from engine.vectorised import joins

EXAMPLES = 300  # CI runs at least 300 random programs through the engine
JOINT = "joint"
FULL_CAP = 5**6  # the most FSSs 6 actions can have (per action: -, F, P, P+Do, P+Do+O)


def engine_profile(max_examples: int = EXAMPLES) -> settings:
    return settings(
        max_examples=max_examples,
        deadline=None,
        derandomize=True,
        phases=(Phase.explicit, Phase.generate),
        suppress_health_check=[HealthCheck.too_slow],
    )


def _case(actions, rules=(), constraints=(), invariants=(), facts=(), given_=()) -> Case:
    return Case(tuple(actions), tuple(rules), tuple(constraints), tuple(invariants), frozenset(facts),
                frozenset(given_))


A1, A2 = "act_a1(a)", "act_a2(a)"
# A norm's state condition reads the current state S even when an action changes the atom:
# `action act_a1(a) adds q1. action act_a2(a). norm r1: forbid act_a2(a) when not q1, done act_a1(a).`
# with q1 in S: r1 never fires, so {act_a1, act_a2} is a CAS.
NORM_CONDITION_IN_S = _case(
    [Action(A1, None, (), ((frozenset({"q1"}), frozenset(), ()),)), Action(A2, None, (), ())],
    rules=[Rule("r1", ("F", A2), ((False, "q1"),), (("Do", A1),))],
    facts={"q1"},
)
# Likewise an action constraint's state literal: `action act_a1(a) deletes q1.
# constraint c1: never do act_a1(a), q1.` with q1 in S: act_a1 can never be done.
CONSTRAINT_CONDITION_IN_S = _case(
    [Action(A1, None, (), ((frozenset(), frozenset({"q1"}), ()),))],
    constraints=[Constraint("c1", (A1,), None, ((True, "q1"),))],
    facts={"q1"},
)
# Joint mode with an empty domain (`action act_a1(a) for d_a1.`, state {}): {} is feasible.
JOINT_EMPTY_DOMAIN = _case([Action(A1, "d_a1", (), ())])
# An invariant that no action affects but S violates makes condition 8 vacuous (Program.ground
# must keep it): `action act_a1(a) adds q4. invariant i1: never q2. invariant i2: never q4.`, S = {q2}.
INVARIANT_VIOLATED_NOW = _case(
    [Action(A1, None, (), ((frozenset({"q4"}), frozenset(), ()),))],
    invariants=[Invariant("i1", ((True, "q2"),), None), Invariant("i2", ((True, "q4"),), None)],
    facts={"q2"},
)
# A definite action constraint whose head can never be done is not vacuous: act_a1 is impossible.
# `action act_a1(a). action act_b1(b) for d_b1. constraint c1: do act_b1(b) when do act_a1(a).`
DEFINITE_HEAD_OUTSIDE = _case(
    [Action(A1, None, (), ()), Action("act_b1(b)", "d_b1", (), ())],
    constraints=[Constraint("c1", (A1,), "act_b1(b)", ())],
)
REGRESSIONS = (NORM_CONDITION_IN_S, CONSTRAINT_CONDITION_IN_S, JOINT_EMPTY_DOMAIN, INVARIANT_VIOLATED_NOW,
               DEFINITE_HEAD_OUTSIDE)


def regressions(test):
    for case in reversed(REGRESSIONS):
        test = example(case)(test)
    return test


@dataclass(frozen=True)
class Expected:
    lss: list[str] | None
    cas: list[list[str]]
    status_sets: list[list[str]]

    @property
    def feasible(self) -> bool:
        return bool(self.status_sets)


def _fmt(ss) -> list[str]:
    return sorted(format_status(a) for a in ss)


def expected(gp: GroundProgram, group: str | None) -> Expected:
    """The reference answers of one group, in the engine's output form."""
    lss = R.least_status_set(gp, group)
    fss = R.brute_force_fss(gp, group)
    return Expected(
        None if lss is None else _fmt(lss),
        sorted(sorted(x) for x in R.cas_enumerate(gp, group)),
        sorted(_fmt(s) for s in fss),
    )


def _groups(gp: GroundProgram) -> list[tuple[str, str | None]]:
    """(engine's name, reference group) for every per-agent group and the joint group."""
    return [(a, a) for a in gp.agents()] + [(JOINT, None)]


# ---------------------------------------------------------------- the reference against itself


def _do(ss) -> frozenset[str]:
    return frozenset(a for op, a in ss if op == "Do")


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_reference_is_self_consistent(case: Case) -> None:
    """Brute force, the closure-based CAS test, Prop. 4.2 and Algorithm 12 agree."""
    gp = case.gp
    for _, group in _groups(gp):
        v = R.GroupView.of(gp, group)
        lss = R.least_status_set(v)
        fss = R.brute_force_fss(v)
        projections = sorted({_do(s) for s in fss}, key=sorted)
        assert R.cas_enumerate(v) == projections
        assert all(R.check(v, s) == [] for s in fss)
        if lss is None:
            assert fss == [] and R.algorithm12(v, group, tau=None) is None
            continue
        assert all(lss <= s for s in fss)  # Proposition 4.2
        # Algorithm 12 stops at the first level: the FSSs adding fewest Do atoms to the LSS
        low = min((len(_do(s) - _do(lss)) for s in fss), default=None)
        minimal = R.algorithm12(v, group, tau=None)
        assert minimal is not None
        assert sorted(minimal, key=sorted) == [s for s in fss if len(_do(s) - _do(lss)) == low]
        cas = R.algorithm12(v, group, tau=None, exhaustive=True, project=True)
        assert cas is not None and sorted({_do(s) for s in cas}, key=sorted) == projections
        if len(v.actions) <= 4:
            every = R.algorithm12(v, group, tau=None, exhaustive=True)
            assert every is not None and sorted(every, key=sorted) == fss


# ---------------------------------------------------------------- the engine against the reference


@engine_profile()
@regressions
@given(cases())
def test_engine_answers_equal_the_reference(case: Case) -> None:
    """lss, cas, full and the feasible flags, per agent and joint, equal the reference."""
    prog = load(case.text)
    want = {name: expected(case.gp, group) for name, group in _groups(case.gp)}
    for joint in (False, True):
        names = [JOINT] if joint else case.gp.agents()
        for mode in ("lss", "cas", "full"):
            ans = prog.solve(case.state, mode=mode, joint=joint, max_status_sets=FULL_CAP)
            assert sorted(ans.agents) == sorted(names), (mode, joint)
            for name in names:
                got, exp = ans[name], want[name]
                where = f"{name} mode={mode}\n{case.text}{case.state}"
                assert got.lss == exp.lss, where
                assert got.feasible == exp.feasible, where
                if mode == "cas":
                    assert got.cas == exp.cas, where
                if mode == "full":
                    assert got.status_sets == exp.status_sets, where


@engine_profile(max_examples=80)
@regressions
@given(cases())
def test_infeasible_agents_checked_together_answer_as_checked_one_by_one(case: Case) -> None:
    """solve checks every agent without a feasible status set in one more grounding step of its
    control (engine.solver.check_in_place); each agent checked afresh on its own must give the
    same answers, reasons included (a reason names what the LSS violates)."""
    from unittest import mock

    from engine import solver

    prog = load(case.text)
    for joint in (False, True):
        for mode in ("lss", "cas"):
            together = prog.solve(case.state, mode=mode, joint=joint)
            with mock.patch.object(solver, "check_in_place", lambda *args: None):
                one_by_one = prog.solve(case.state, mode=mode, joint=joint)
            assert together.agents == one_by_one.agents, f"mode={mode} joint={joint}\n{case.text}{case.state}"


def _summary(violations) -> set[tuple]:
    """What both checkers report alike: the condition, its atoms (1-6) and its source (6-8)."""
    return {(v.condition, tuple(v.atoms) if v.condition <= 6 else (), v.source if v.condition >= 6 else None)
            for v in violations}


def _samples(gp: GroundProgram, group: str | None, rng: random.Random) -> list[frozenset[StatusAtom]]:
    """A few status sets to check: feasible ones, one-atom perturbations, random subsets."""
    v = R.GroupView.of(gp, group)
    universe = sorted(R.status_universe(v.actions) | {r.head for r in v.rules if v.is_outside(r.head)
                                                        and r.head[0] == "F"})
    fss = R.brute_force_fss(v)
    out = rng.sample(fss, min(2, len(fss)))
    out += [out[0] ^ {rng.choice(universe)}] if out and universe else []
    out += [frozenset(a for a in universe if rng.random() < 0.3)]
    return out


@engine_profile(max_examples=100)
@regressions
@given(cases())
def test_engine_check_equals_the_reference(case: Case) -> None:
    prog = load(case.text)
    rng = random.Random(zlib.crc32(case.text.encode()))
    for name, group in _groups(case.gp):
        for ss in _samples(case.gp, group, rng):
            texts = [format_status(a) for a in ss]
            got = prog.check(case.state, texts, joint=True) if group is None else prog.check(
                case.state, texts, agent=name)
            ref = R.check(case.gp, ss, group)
            where = f"{name} {sorted(texts)}\n{case.text}{case.state}\nengine: {got.violations}\nref: {ref}"
            assert got.feasible == (ref == []), where
            assert _summary(got.violations) == _summary(ref), where


@engine_profile(max_examples=100)
@regressions
@given(cases())
def test_engine_ground_program_means_the_strategys(case: Case) -> None:
    """``Program.ground`` may simplify (drop instances that can never matter), but the reference
    must answer the same on it as on the strategy's ground program, per agent and joint."""
    prog = load(case.text)
    for joint in (False, True):
        gp = prog.ground(case.state, joint=joint)
        assert (gp.actions, gp.pre, gp.given) == (case.gp.actions, case.gp.pre, case.gp.given)
        for name, group in _groups(case.gp):
            if (group is None) == joint:
                assert expected(gp, group) == expected(case.gp, group), f"{name}\n{case.text}{case.state}"


# ---------------------------------------------------------------- candidate Do-sets (which_cas)


def _without_status_bodies(case: Case) -> Case:
    """The same program with every status literal dropped from rule bodies: the fragment that
    ``which_cas`` decides by grounding alone."""
    rules = tuple(dataclasses.replace(r, status=()) for r in case.rules)
    return dataclasses.replace(case, rules=rules)


def _in_the_vectorised_fragment(case: Case) -> Case:
    """Also without invariants: the fragment of the vectorised backend (engine/vectorised/), up to
    action constraints over several agents."""
    return dataclasses.replace(_without_status_bodies(case), invariants=())


BACKENDS = ("clingo", "vectorised", "auto")


def _backends(prog, variant: Case) -> list[str]:
    """The backends that must answer this program: all three inside the vectorised fragment;
    outside it ``backend="vectorised"`` must refuse with OutsideFragment, saying why."""
    try:
        prog.vectorised()
    except OutsideFragment as why:
        in_fragment = not (variant.invariants or any(r.status for r in variant.rules))
        assert not in_fragment or "several agents" in str(why), f"{why}\n{variant.text}"
        with pytest.raises(OutsideFragment):
            prog.which_cas(variant.state, backend="vectorised")
        return ["clingo", "auto"]
    return list(BACKENDS)


@engine_profile(max_examples=150)
@given(cases(), st.randoms(use_true_random=False))
def test_which_cas_equals_brute_force(case: Case, rng: random.Random) -> None:
    """Every backend of ``which_cas`` (clingo: grounding without status rules, search with them;
    vectorised: numpy inside its fragment; auto) answers which candidate Do-sets are
    Do-projections of brute-force feasible status sets: the default (the empty set and every
    single action) and random explicit candidates, including an action outside every domain."""
    for variant in (case, _without_status_bodies(case), _in_the_vectorised_fragment(case)):
        prog = load(variant.text)
        agents = variant.gp.agents()
        projections = {a: {_do(s) for s in R.brute_force_fss(variant.gp, a)} for a in agents}
        pool = sorted(variant.gp.actions) + ["act_zz(a)"]
        candidates = {a: [rng.sample(pool, rng.randint(0, min(3, len(pool)))) for _ in range(4)]
                      for a in agents}
        for backend in _backends(prog, variant):
            where = f"backend={backend}\n{variant.text}{variant.state}"
            got = prog.which_cas(variant.state, agents=agents, backend=backend)
            assert prog.which_cas(variant.state, backend=backend) == got, where  # every agent, ⊥ ones too
            for a in agents:
                own = sorted(x for x in variant.gp.actions if x.endswith(f"({a})"))
                want = [[]] * (frozenset() in projections[a]) + [[x] for x in own if frozenset([x]) in projections[a]]
                assert got[a] == want, f"{a} {where}"
            got = prog.which_cas(variant.state, candidates=candidates, backend=backend)
            for a in agents:
                want = [sorted(c) for c in candidates[a] if frozenset(c) in projections[a]]
                assert got[a] == want, f"{a} {candidates[a]} {where}"


def test_an_unknown_backend_is_an_error() -> None:
    with pytest.raises(RequestError, match="backend must be one of"):
        load("action a(x).").which_cas(backend="numpy")


def test_the_vectorised_backend_refuses_a_program_outside_its_fragment_in_words() -> None:
    prog = load("action a(x).\nnorm n: forbid a(x) when done a(x).")
    with pytest.raises(OutsideFragment, match="status literal in the body of norm n"):
        prog.vectorised()
    assert prog.which_cas(backend="auto") == prog.which_cas() == {"x": [[]]}  # doing a(x) forbids it


def test_the_backends_agree_on_agents_named_by_numbers_and_bad_states() -> None:
    """On the first cut the vectorised backend read the agent "1" as a symbol and found no
    agent; a float in a state must be refused by both backends alike."""
    prog = load("action a(X) for k(X).\nnorm n: forbid a(X) when k(X), big(X).")
    state = {"k": [[1], [2], ["b"]], "big": [["2"], ["b"]]}
    want = {"1": [[], ["a(1)"]], "2": [[]], "b": [[]]}
    assert prog.which_cas(state) == prog.which_cas(state, backend="vectorised") == want
    for backend in BACKENDS:
        with pytest.raises(StateError):
            prog.which_cas({"k": [[1.5]]}, backend=backend)


def _vectorised(case: Case):
    """The case moved into the vectorised fragment, and the backend for it (None outside it)."""
    variant = _in_the_vectorised_fragment(case)
    try:
        return variant, load(variant.text).vectorised()
    except OutsideFragment:
        return variant, None


@engine_profile(max_examples=100)
@given(cases(), st.randoms(use_true_random=False))
def test_one_evaluation_answers_what_the_separate_calls_and_brute_force_do(
        case: Case, rng: random.Random) -> None:
    """``Vectorised.evaluate(state)`` evaluates a state once and answers ``single_cas``,
    ``norm_heads`` and ``which_cas`` from it: each answer equals the backend's separate call on
    the state, ``single_cas`` equals brute force's single-action CASs, and asking again, in
    another order or with other candidates, changes nothing (the prefixes that read one
    request's candidates are not reused by the next)."""
    variant, vec = _vectorised(case)
    if vec is None:
        return
    agents = variant.gp.agents()
    own = {a: sorted(x for x in variant.gp.actions if x.endswith(f"({a})")) for a in agents}
    singles = {a: rng.sample(own[a], rng.randint(0, len(own[a]))) for a in agents}
    pool = sorted(variant.gp.actions)
    candidates = {a: [rng.sample(pool, rng.randint(0, min(3, len(pool)))) for _ in range(3)]
                  for a in agents}
    where = f"{variant.text}{variant.state}"
    ev = vec.evaluate(variant.state)
    asks = {"which": lambda: ev.which_cas(agents), "heads": ev.norm_heads,
            "singles": lambda: ev.single_cas(singles)}
    order = rng.sample(sorted(asks), len(asks))
    first = {name: asks[name]() for name in order}
    got = ev.which_cas(candidates=candidates)
    assert got == vec.which_cas(variant.state, candidates=candidates), where
    assert first == {name: asks[name]() for name in reversed(order)}, where
    assert first["which"] == vec.which_cas(variant.state, agents), where
    assert first["heads"] == vec.norm_heads(variant.state), where
    assert first["singles"] == vec.single_cas(variant.state, singles), where
    for a in agents:
        projections = {_do(s) for s in R.brute_force_fss(variant.gp, a)}
        want = {x for x in singles[a] if frozenset([x]) in projections}
        want |= {""} if frozenset() in projections else set()
        answer = first["singles"][a]
        assert (set() if answer is None else answer) == want, f"{a} {where}"
        assert answer is not None or not projections, f"{a} {where}"


@pytest.mark.skipif(not joins.available(), reason="numba absent or GUARDIAN_NUMBA=0")
@engine_profile(max_examples=100)
@given(cases(), st.randoms(use_true_random=False))
def test_compiled_joins_answer_as_the_numpy_joins(case: Case, rng: random.Random) -> None:
    """``Vectorised.use_compiled_joins`` (numba's key joins) changes no answer: which_cas
    (default and random candidates), single_cas and norm_heads equal the numpy joins' ones,
    which the tests above hold to brute force."""
    variant, vec = _vectorised(case)
    if vec is None:
        return
    agents = variant.gp.agents()
    pool = sorted(variant.gp.actions)
    candidates = {a: [rng.sample(pool, rng.randint(0, min(3, len(pool)))) for _ in range(3)]
                  for a in agents}
    singles = {a: [x for x in pool if x.endswith(f"({a})")] for a in agents}

    def answers() -> tuple:
        ev = vec.evaluate(variant.state)
        return (ev.which_cas(agents), ev.which_cas(candidates=candidates),
                ev.single_cas(singles), ev.norm_heads())

    try:
        assert vec.use_compiled_joins(False) is False
        plain = answers()
        assert vec.use_compiled_joins() is True
        assert answers() == plain, f"{variant.text}{variant.state}"
    finally:
        vec.use_compiled_joins(False)


def test_an_evaluation_asked_with_other_candidates_reads_them_not_the_first_ones() -> None:
    """A constraint body that begins with a ``do`` literal: its table depends on the request's
    candidates, so a second request on the same evaluation must not reuse the first's."""
    prog = load("action a(X) for k(X).\naction b(X) for k(X).\n"
                "constraint c: do b(X) when do a(X), k(X).")
    state = {"k": [["x"]]}
    ev = prog.vectorised().evaluate(state)
    both, alone = {"x": [["a(x)", "b(x)"]]}, {"x": [["a(x)"]]}
    assert ev.which_cas(candidates=both) == both
    assert ev.which_cas(candidates=alone) == {"x": []} == prog.which_cas(state, candidates=alone)
    assert ev.which_cas(candidates=both) == both == prog.which_cas(state, candidates=both)


def test_done_facts_about_actions_outside_the_domain_reach_the_vectorised_constraints() -> None:
    """Found by the test above: the vectorised backend left ``done(A)`` facts out of the
    Do-set its action constraints read, so ``never do act_a1(a)`` with ``act_a1(a)`` done
    (and outside the domain: ``d_a1`` does not hold) let ``a`` act where clingo and brute
    force find no feasible status set at all."""
    prog = load("action act_a1(a) for d_a1.\naction act_a3(a).\n"
                "constraint c2: never do act_a1(a).")
    state = {"done": [("act_a1(a)",)]}
    assert prog.which_cas(state, backend="vectorised") == prog.which_cas(state) == {"a": []}
    assert prog.vectorised().single_cas(state, {"a": ["act_a3(a)"]}) == {"a": set()}
    assert prog.which_cas({}, backend="vectorised") == {"a": [[], ["act_a3(a)"]]}
