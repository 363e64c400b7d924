"""The compiled key joins (engine.vectorised.joins) against the numpy joins of the evaluator:
the same pairs in the same order, the same membership and distinct rows, and the overflow
case left to numpy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.vectorised import joins
from engine.vectorised.evaluator import BASE, _codes, _distinct, _join, _member

pytestmark = pytest.mark.skipif(not joins.available(), reason="numba absent or GUARDIAN_NUMBA=0")

# small domains (many equal keys, duplicates on the right), symbol ids, negative integers
VALUES = st.sampled_from([-3, 0, 1, 2, 5, BASE, BASE + 1, BASE + 7])


@st.composite
def key_tables(draw):
    k = draw(st.integers(1, 3))
    n = draw(st.integers(0, 40))
    m = draw(st.integers(1, 40))
    left = np.array(draw(st.lists(st.tuples(*[VALUES] * k), min_size=n, max_size=n)),
                    dtype=np.int64).reshape(n, k)
    right = np.array(draw(st.lists(st.tuples(*[VALUES] * k), min_size=m, max_size=m)),
                     dtype=np.int64).reshape(m, k)
    return left, right


def _pairs(left: np.ndarray, right: np.ndarray) -> list:
    return [(left[:, c], right[:, c]) for c in range(left.shape[1])]


@settings(max_examples=200, deadline=None, derandomize=True)
@given(key_tables())
def test_join_and_member_equal_the_numpy_ones_in_order(tables) -> None:
    left, right = tables
    join, member, distinct = joins.kernels()
    li, rj, ok = join(left, right)
    hit, ok2 = member(left, right)
    if not ok:  # mixed symbols and integers in several columns: the codes would overflow
        assert not ok2
        return
    want_li, want_rj = _join(*_codes(_pairs(left, right)))
    assert li.tolist() == want_li.tolist() and rj.tolist() == want_rj.tolist()
    assert hit.tolist() == _member(*_codes(_pairs(left, right))).tolist()
    brute = [(i, j) for i in range(len(left)) for j in range(len(right))
             if left[i].tolist() == right[j].tolist()]
    assert list(zip(li.tolist(), rj.tolist())) == brute
    idx, ok3 = distinct(right)
    assert ok3 and idx.tolist() == _distinct(list(right.T), len(right)).tolist()


def test_overflowing_codes_are_refused_not_wrapped() -> None:
    left = np.array([[0, 0, 0], [BASE, BASE, BASE]], dtype=np.int64)
    join, member, distinct = joins.kernels()
    assert join(left, left)[2] is False and member(left, left)[1] is False
    assert distinct(left)[1] is False


def test_guardian_numba_0_turns_them_off(monkeypatch) -> None:
    monkeypatch.setenv("GUARDIAN_NUMBA", "0")
    assert not joins.available()
