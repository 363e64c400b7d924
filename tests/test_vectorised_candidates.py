"""engine.vectorised: ``_Candidates.some_has_all`` (which action constraints can be skipped)
answers as brute force over the candidates' actions, with few and with many signatures (its bit
sets are OR-ed by numpy below 63 signatures and by Python beyond), and ``some_has_two`` (the
constraints whose do literals must bind two distinct actions of one signature)."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

import engine
from engine.vectorised.evaluator import Symbols, _Candidates

ROOT = Path(__file__).resolve().parents[1]


@st.composite
def candidate_sets(draw):
    """(signature names, candidates' actions as (candidate, name, arity), the question)."""
    names = [f"a{k}" for k in range(draw(st.sampled_from((3, 70))))]
    n = draw(st.integers(1, 8))
    action = st.tuples(st.integers(0, n - 1), st.sampled_from(names), st.integers(1, 2))
    pairs = draw(st.lists(action, min_size=1, max_size=40))
    asked = draw(st.lists(st.tuples(st.sampled_from(names + ["never"]), st.integers(1, 2)),
                          min_size=1, max_size=3))
    return n, pairs, asked


@settings(max_examples=300, deadline=None, derandomize=True)
@given(candidate_sets())
def test_some_has_all_equals_brute_force(case) -> None:
    n, pairs, asked = case
    syms = Symbols()
    acts = [syms.intern((name, *(["d"] * arity))) for _, name, arity in pairs]
    cands = _Candidates(syms, [x for x, _, _ in pairs], acts)
    held = [{(name, arity) for x, name, arity in pairs if x == k} for k in range(n)]
    want = any(all(sig in h for sig in asked) for h in held)
    assert cands.some_has_all(asked, n) == want
    assert cands.some_has_all(asked[:1], n) == any(asked[0] in h for h in held)


def test_many_signatures_take_the_python_bit_sets() -> None:
    syms = Symbols()
    pairs = [(k % 3, f"a{k}") for k in range(70)]  # 70 signatures over 3 candidates
    cands = _Candidates(syms, [x for x, _ in pairs], [syms.intern((name, "d")) for _, name in pairs])
    assert cands.some_has_all([("a0", 1), ("a69", 1)], 3)  # both on candidate 0
    assert not cands.some_has_all([("a0", 1), ("a68", 1)], 3)  # candidates 0 and 2
    assert len(cands._bit) == 70


@st.composite
def distinct_cases(draw):
    """(candidates, their actions as (candidate, name, argument)): a few names and arguments,
    so that candidates hold one action twice as well as two of one signature."""
    n = draw(st.integers(1, 6))
    action = st.tuples(st.integers(0, n - 1), st.sampled_from(["a", "b"]),
                       st.sampled_from(["x", "y", "z"]))
    return n, draw(st.lists(action, min_size=1, max_size=30))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(distinct_cases())
def test_some_has_two_equals_brute_force(case) -> None:
    n, pairs = case
    syms = Symbols()
    acts = [syms.intern((name, arg)) for _, name, arg in pairs]
    cands = _Candidates(syms, [x for x, _, _ in pairs], acts)
    for name in ("a", "b"):
        want = any(len({arg for x, nm, arg in pairs if x == k and nm == name}) >= 2
                   for k in range(n))
        assert cands.some_has_two((name, 1)) == want
    assert not cands.some_has_two(("never", 1))


def test_constraints_that_need_two_distinct_actions() -> None:
    """``_distinct_do_sigs`` on GUARDIAN's constraints: those whose do literals of one
    signature a ``!=`` tells apart, and no other."""
    vp = engine.load(ROOT / "norms" / "guardian.norms").vectorised()._vp
    two = {c.name: sigs for c, sigs in zip(vp.ref.constraints, vp.constraint_two_sigs) if sigs}
    assert two == {"ac1": (("fire_at_drone", 2),), "one_move": (("move_to", 2),),
                   "one_fire_cctv": (("fire_at_cctv", 2),),
                   "one_fire_cell_row": (("fire_at_cell", 3),),
                   "one_fire_cell_col": (("fire_at_cell", 3),)}
