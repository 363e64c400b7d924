"""engine.batches: many groups solved in batches, one solver each, answer as one solver does.

A request with many groups grounds the state once, splits the ground program of its search part
into connected components and solves batches of them in solvers of their own. The answers must
be those of the single enumeration: random multi-agent programs (lss and cas, per agent and
joint) and GUARDIAN states, with the split forced down to one component per batch; and hand-made
ground programs where two groups' rules meet, which a split that cut them apart gets wrong.
"""

from __future__ import annotations

from unittest import mock

import clingo
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from strategies import Case, cases

import engine
from engine import batches, solver
from engine.limits import Budget, Limits
from engine.program import load


def _answers(prog, state, **kwargs) -> dict:
    answer = prog.solve(state, **kwargs)
    return {g: (a.feasible, a.lss, a.cas, a.complete, a.reason) for g, a in answer.agents.items()}


def _split_at(groups: int, statements: int):
    return mock.patch.multiple(batches, SPLIT_GROUPS=groups, BATCH_STATEMENTS=statements)


class _Splits:
    """Counts the splits made and refused (a refused split falls back to one group at a time)."""

    def __init__(self) -> None:
        self.made = self.refused = 0
        self._split_step = batches.split_step

    def __call__(self, *args, **kwargs):
        split = self._split_step(*args, **kwargs)
        if split is None:
            self.refused += 1
        else:
            self.made += 1
        return split


@settings(max_examples=120, deadline=None, derandomize=True, phases=(Phase.explicit, Phase.generate),
          suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_batches_answer_as_one_enumeration_on_random_programs(case: Case) -> None:
    prog = load(case.text)
    splits = _Splits()
    for joint in (False, True):
        for mode in ("lss", "cas"):
            with _split_at(10**9, 1):
                whole = _answers(prog, case.state, mode=mode, joint=joint)
            for statements in (1, 4):  # one component per batch; a few per batch
                with _split_at(1, statements), mock.patch.object(batches, "split_step", splits):
                    got = _answers(prog, case.state, mode=mode, joint=joint)
                assert got == whole, f"mode={mode} joint={joint} batch={statements}\n{case.text}{case.state}"
    assert splits.refused == 0  # the answers came from the batches, not from the fallback


@pytest.fixture(scope="module")
def guardian():
    from learning.facts import state_facts
    from learning.world import World, WorldConfig

    prog = engine.load("norms/guardian.norms")
    worlds = [World(WorldConfig(grid=(8, 8), n_blue=12, n_red=12), seed=seed) for seed in range(4)]
    return prog, [state_facts(w) for w in worlds]


@pytest.mark.parametrize("mode", ["cas", "lss"])
def test_batches_answer_as_one_enumeration_on_guardian_states(guardian, mode) -> None:
    prog, states = guardian
    splits = _Splits()
    for state in states:
        with _split_at(10**9, 1):
            whole = _answers(prog, state, mode=mode)
        for statements in (1, 60, 10**6):
            with _split_at(1, statements), mock.patch.object(batches, "split_step", splits):
                assert _answers(prog, state, mode=mode) == whole, statements
    assert splits.made == 3 * len(states) and splits.refused == 0


def test_agents_asked_by_name_and_a_cap_answer_alike(guardian) -> None:
    prog, states = guardian
    state = states[0]
    agents = [row[0] for row in state["blue"]][:5]
    with _split_at(10**9, 1):
        whole = _answers(prog, state, mode="cas", agents=agents)
        capped = _answers(prog, state, mode="cas", limits=Limits(max_answers=2))
    with _split_at(1, 1):
        assert _answers(prog, state, mode="cas", agents=agents) == whole
        assert _answers(prog, state, mode="cas", limits=Limits(max_answers=2)) == capped


# ---------------------------------------------------------------- groups whose ground rules meet

# Three groups. b's y is impossible while a is inactive (t holds then), which is always the case
# when b is focused: a split that put t's constraint apart from b would let y through. c stands
# alone. The groups' externals are those of the encoding's "one" part.
MEETING = """
#external _active(a). #external _active(b). #external _active(c).
{ _do(a,x) } :- _active(a).
{ _do(b,y) } :- _active(b).
{ _do(c,z) } :- _active(c).
t :- not _active(a).
:- t, _do(b,y).
#show _do/2.
"""
# Group a's component cannot be left inactive (u must hold, and only a gives it): no model
# focuses b or c, and a's models are those where x holds.
NEEDS_A = """
#external _active(a). #external _active(b). #external _active(c).
{ _do(a,x) } :- _active(a).
{ _do(b,y) } :- _active(b).
{ _do(c,z) } :- _active(c).
u :- _do(a,x).
:- not u.
#show _do/2.
"""
# Two components that cannot be left inactive: no model at all.
NEEDS_A_AND_B = NEEDS_A + "v :- _do(b,y).\n:- not v.\n"
# A constraint of no group that fails: no model at all.
UNSATISFIABLE = MEETING + "w.\n:- w.\n"
# An aggregate (a weight rule in the ground program) over two groups' atoms: it links them.
WEIGHTED = """
#external _active(a). #external _active(b). #external _active(c).
{ _do(a,x); _do(a,w) } :- _active(a).
{ _do(b,y) } :- _active(b).
{ _do(c,z) } :- _active(c).
s :- 2 #sum { 1,x: _do(a,x); 1,w: _do(a,w); 1,y: _do(b,y) }.
:- s.
#show _do/2.
"""


def _control(program: str) -> clingo.Control:
    control = clingo.Control(["0"], logger=lambda *_: None)
    control.add("base", [], "")
    control.add("step", [], program)
    control.ground([("base", [])])
    return control


def _focus_models(program: str) -> dict[str, list[set]]:
    """The focus part's models, group by group: only that group's external true."""
    control = _control(program)
    control.ground([("step", [])])
    out: dict[str, list[set]] = {}
    for group in "abc":
        for other in "abc":
            control.assign_external(clingo.Function("_active", [clingo.Function(other)]), other == group)
        with control.solve(yield_=True) as handle:
            models = [{(str(s.arguments[0]), str(s.arguments[1])) for s in m.symbols(shown=True)} for m in handle]
        if models:
            out[group] = sorted(models, key=sorted)
    return out


def _batch_models(program: str, statements: int) -> dict[str, list[set]]:
    """batches.solve's models of the program, as (group, action) pairs like _focus_models'."""
    grounded = solver.Grounded(_control(program), ["a", "b", "c"], Budget(Limits()), project=False)
    with _split_at(1, statements):
        assert batches.solve(grounded, ["step"], None)
    return {g: sorted(({(g, action) for _, action in m} for m in models), key=sorted)
            for g, models in grounded.models.items()}


@pytest.mark.parametrize("program", [MEETING, NEEDS_A, NEEDS_A_AND_B, UNSATISFIABLE, WEIGHTED])
@pytest.mark.parametrize("statements", [1, 3, 100])
def test_groups_whose_rules_meet_are_solved_together(program, statements) -> None:
    assert _batch_models(program, statements) == _focus_models(program)


def test_a_split_that_ignores_constraints_would_be_caught() -> None:
    """The mutant: a constraint links only its first atom, so t's constraint stays with t (group
    a) and b, in a batch of its own, gets y. The test above must tell it from the real split."""
    real = batches.statement_atoms_of

    def constraints_link_nothing(numeric, outputs):
        atoms, owners, defines = real(numeric, outputs)
        defining = set(owners[defines].tolist())
        keep, seen = [], set()
        for k, owner in enumerate(owners.tolist()):
            if owner in defining or owner not in seen:
                keep.append(k)
            seen.add(owner)
        return atoms[keep], owners[keep], defines[keep]

    with mock.patch.object(batches, "statement_atoms_of", constraints_link_nothing):
        broken = _batch_models(MEETING, 1)
    assert broken != _focus_models(MEETING)
    assert broken["b"] == [set(), {("b", "y")}]


def test_a_step_the_split_does_not_read_is_left_to_the_fallback() -> None:
    """A shown fact (which batch would show it?), a minimize statement or a name that is not
    ASCII (aspif counts its length in bytes): no split (False: the caller answers one group at
    a time)."""
    for extra in ["#show _do(c,q).", "#minimize { 1,z: _do(c,z) }.", '#show _do(c,"\u00e9") : _do(c,z).']:
        grounded = solver.Grounded(_control(MEETING + extra), ["a", "b", "c"], Budget(Limits()), project=False)
        with _split_at(1, 1):
            assert batches.solve(grounded, ["step"], None) is False


def test_the_ground_rule_bound_counts_the_batched_search_step(guardian) -> None:
    """The search step goes to the aspif file only (the request's solver never builds it, nor
    sees an observer registered before): its rules must still count against max_ground_rules,
    as in one solver (which grounds focus rather than one: a rule or two per group apart)."""
    prog, states = guardian
    counted = {}
    read_lss = solver.read_lss

    def spy(grounded, **kwargs):
        counted["budget"] = grounded.budget
        return read_lss(grounded, **kwargs)

    with mock.patch.object(solver, "read_lss", spy):
        for split in (False, True):
            with _split_at(1 if split else 10**9, 60):
                prog.solve(states[0], mode="cas")
                counted[split] = counted["budget"].ground_rules
    groups = len(states[0]["blue"])
    assert abs(counted[True] - counted[False]) <= 2 * groups + 2, counted


# engine.batches.read_step reads a step's statements as arrays; each statement read on its own
# with str.split must give the same atoms (a name may hold spaces and digits, so an output's
# name is skipped by its length in bytes).
_atom = st.integers(1, 60)
_literal = st.builds(lambda a, negative: -a if negative else a, _atom, st.booleans())


@st.composite
def _statement(draw) -> str:
    kind = draw(st.sampled_from("1345"))
    if kind == "1":
        heads = draw(st.lists(_atom, max_size=3))
        if draw(st.booleans()):
            body = draw(st.lists(_literal, max_size=4))
            body_text = f"0 {len(body)}" + "".join(f" {a}" for a in body)
        else:
            pairs = draw(st.lists(st.tuples(_literal, st.integers(1, 9)), max_size=4))
            body_text = f"1 {draw(st.integers(0, 9))} {len(pairs)}" + "".join(f" {a} {w}" for a, w in pairs)
        return f"1 {draw(st.integers(0, 1))} {len(heads)}" + "".join(f" {a}" for a in heads) + f" {body_text}"
    if kind == "3":
        atoms = draw(st.lists(_atom, max_size=3))
        return f"3 {len(atoms)}" + "".join(f" {a}" for a in atoms)
    if kind == "5":
        return f"5 {draw(_atom)} {draw(st.integers(0, 3))}"
    name = draw(st.text(alphabet='ab_(), "0123456789-', min_size=1, max_size=12))
    condition = draw(st.lists(_literal, min_size=1, max_size=3))
    return f"4 {len(name)} {name} {len(condition)}" + "".join(f" {a}" for a in condition)


def _plain_atoms(line: str) -> tuple[list[int], list[int]]:
    """(atoms it defines, other atoms it mentions) of one statement, read with str.split."""
    t = line.split(" ")
    if t[0] == "1":
        m = int(t[2])
        body = t[5 + m:] if t[3 + m] == "0" else t[6 + m::2]
        return [int(a) for a in t[3:3 + m]], [abs(int(a)) for a in body]
    if t[0] == "4":
        return [], [abs(int(a)) for a in line[4 + len(t[1]) + int(t[1]):].split(" ")[1:]]
    if t[0] == "5":
        return [int(t[1])], []
    return [], []


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(_statement(), max_size=12))
def test_a_step_read_as_arrays_mentions_what_each_statement_read_alone_does(lines) -> None:
    step = batches.read_step("\n".join([*lines, "0", ""]))
    assert step is not None
    assert [step.lines[k] for k in step.line] == lines
    assert step.kinds.tolist() == [int(line[0]) for line in lines]
    atoms, owners, defines = batches.statement_atoms_of(step.values, step)
    read = [([], []) for _ in lines]
    for atom, owner, defining in zip(atoms.tolist(), owners.tolist(), defines.tolist()):
        read[owner][0 if defining else 1].append(atom)
    assert read == [_plain_atoms(line) for line in lines]


@pytest.mark.parametrize("line", ["2 0 1 5 1",  # minimize: a kind the split does not read
                                  "4 1 a 0",  # a shown fact
                                  '4 4 "\u00e9" 1 5',  # not ASCII: a length in bytes
                                  "4 x a 1 5", "4 9 a 1 5",  # a length that is not one, or too long
                                  "1 0 1 x 0 0"])  # not a number
def test_a_step_the_arrays_cannot_read_is_refused(line) -> None:
    assert batches.read_step(f"5 3 0\n{line}\n0\n") is None


def test_the_active_atoms_read_through_the_c_api_are_the_wrappers() -> None:
    """batches.active_atoms reads (group, literal) through clingo's C API; the wrapper's
    SymbolicAtom must give the same, for every kind of group term (string, tuple, nesting)."""
    control = _control('#external _active(a). #external _active("x, y"). #external _active((1,b)).'
                       "#external _active(f(g(-1),\"q\")). #external _activex(z). { _active(c) }.")
    control.ground([("step", [])])
    wrapped = [(str(atom.symbol.arguments[0]), atom.literal)
               for atom in control.symbolic_atoms.by_signature("_active", 1)]
    assert sorted(batches.active_atoms(control)) == sorted(wrapped)
    assert {group for group, _ in wrapped} == {"a", '"x, y"', "(1,b)", 'f(g(-1),"q")', "c"}
    with mock.patch.object(batches, "_ffi", None):
        assert batches.active_atoms(control) == wrapped


def test_the_batch_solvers_options_change_no_answer(guardian) -> None:
    """Batch solvers run with BATCH_SOLVER_OPTIONS (a cheaper decision heuristic): the answers,
    which are sorted, are clasp's defaults' on GUARDIAN states split down to small batches."""
    prog, states = guardian
    for state in states[:2]:
        with _split_at(1, 60):
            tuned = _answers(prog, state, mode="cas")
            with mock.patch.object(batches, "BATCH_SOLVER_OPTIONS", ()):
                assert _answers(prog, state, mode="cas") == tuned
