"""Compiled key joins for the vectorised evaluator (optional: numba, nopython).

A join or semi-join of a binding table with a relation on ``k`` key columns was some 25 small
numpy calls (the key columns of both sides coded to one int64 per row, a sort, two binary
searches, the index arithmetic of the pairs); the relations of a step are tiny, so those
calls' fixed costs were the join's time.  :func:`_join`, :func:`_member` and :func:`_distinct` (a relation's distinct rows) do the same in one
compiled loop over the stacked key columns, with the same answer *and the same order* as the
numpy functions of :mod:`engine.vectorised.evaluator` (pairs by left row, then by right row;
the numpy code sorts stably for that), so symbols are interned in the same order either way.

Off by default: a consumer that evaluates many states (GUARDIAN's training) turns them on with
:meth:`engine.vectorised.Vectorised.use_compiled_joins`; a one-off request does not pay numba's
import (~0.2 s) and kernel loading.  Without numba, or with ``GUARDIAN_NUMBA=0`` in the
environment, they stay off and the numpy code runs.  Key columns whose value ranges would
overflow the row code (mixed-radix, below 2**62) are left to the numpy code, which ranks them.
"""

from __future__ import annotations

import functools
import importlib.util
import os

import numpy as np

_CODE_LIMIT = 1 << 62


def available() -> bool:
    """Whether numba can be imported (without importing it) and ``GUARDIAN_NUMBA`` is not 0."""
    if os.environ.get("GUARDIAN_NUMBA", "1") == "0":
        return False
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):  # sys.modules["numba"] = None: hidden
        return False


def _row_codes(left: np.ndarray, right: np.ndarray):  # pragma: no cover - compiled
    """One int64 per row of both (n, k) key arrays, equal exactly for equal rows (mixed
    radix over the columns' joint ranges); ``ok`` False where the codes would overflow."""
    n, m, k = left.shape[0], right.shape[0], left.shape[1]
    lc = np.zeros(n, dtype=np.int64)
    rc = np.zeros(m, dtype=np.int64)
    total = 1
    if n == 0 and m == 0:
        return lc, rc, True
    for c in range(k):
        lo = hi = left[0, c] if n else right[0, c]
        for i in range(n):
            lo = min(lo, left[i, c])
            hi = max(hi, left[i, c])
        for j in range(m):
            lo = min(lo, right[j, c])
            hi = max(hi, right[j, c])
        span = hi - lo + 1
        if span <= 0 or span >= _CODE_LIMIT or total >= _CODE_LIMIT // span:
            return lc, rc, False
        total *= span
        for i in range(n):
            lc[i] = lc[i] * span + (left[i, c] - lo)
        for j in range(m):
            rc[j] = rc[j] * span + (right[j, c] - lo)
    return lc, rc, True


def _join(left: np.ndarray, right: np.ndarray):  # pragma: no cover - compiled
    """(li, rj, ok): every (i, j) with equal key rows, by i then j."""
    lc, rc, ok = _row_codes(left, right)
    if not ok:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, False
    order = np.argsort(rc, kind="mergesort")  # stable: equal keys keep the order of j
    rs = rc[order]
    lo = np.searchsorted(rs, lc, side="left")
    hi = np.searchsorted(rs, lc, side="right")
    total = 0
    for i in range(lc.shape[0]):
        total += hi[i] - lo[i]
    li = np.empty(total, dtype=np.int64)
    rj = np.empty(total, dtype=np.int64)
    at = 0
    for i in range(lc.shape[0]):
        for p in range(lo[i], hi[i]):
            li[at] = i
            rj[at] = order[p]
            at += 1
    return li, rj, True


def _member(left: np.ndarray, right: np.ndarray):  # pragma: no cover - compiled
    """(hit, ok): per left row, whether some right row has the same key."""
    lc, rc, ok = _row_codes(left, right)
    hit = np.zeros(lc.shape[0], dtype=np.bool_)
    if not ok or rc.shape[0] == 0:
        return hit, ok
    rs = np.sort(rc)
    pos = np.searchsorted(rs, lc)
    for i in range(lc.shape[0]):
        hit[i] = pos[i] < rs.shape[0] and rs[pos[i]] == lc[i]
    return hit, True


def _distinct(rows: np.ndarray):  # pragma: no cover - compiled
    """(indices, ok): the first occurrence of every distinct row, in the rows' lexicographic
    order (as the evaluator's ``_distinct``: a stable sort of the row codes)."""
    codes, _, ok = _row_codes(rows, rows[:0])
    if not ok:
        return np.zeros(0, dtype=np.int64), False
    order = np.argsort(codes, kind="mergesort")
    keep = np.empty(order.shape[0], dtype=np.int64)
    kept = 0
    for p in range(order.shape[0]):
        if p == 0 or codes[order[p]] != codes[order[p - 1]]:
            keep[kept] = order[p]
            kept += 1
    return keep[:kept], True


@functools.cache
def kernels():
    """(join, member, distinct) compiled (numba imported and njitted on the first call; ``cache=True``
    where a cache directory can be written), ``_row_codes`` among their globals first."""
    import warnings

    import numba

    def njit(fn):
        try:
            return numba.njit(cache=True, nogil=True)(fn)
        except RuntimeError:  # no writable cache location
            warnings.warn(f"numba cannot cache {fn.__name__}; compiling it in each process",
                          RuntimeWarning, stacklevel=3)
            return numba.njit(nogil=True)(fn)

    globals()["_row_codes"] = njit(_row_codes)
    return njit(_join), njit(_member), njit(_distinct)
