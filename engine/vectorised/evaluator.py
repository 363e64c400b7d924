"""The vectorised evaluator: the CAS test of the fragment (:mod:`engine.vectorised.fragment`)
evaluated with numpy (action-constraint state literals are read in the current state; effects
are never evaluated, as no invariants are compiled).
Symbols are interned to int64 ids (integers stand for themselves, symbols and function terms
get ids from ``BASE`` up), every relation is an (n, arity) int64 array, and a rule body is
evaluated a literal at a time on a *binding table* (one int64 column per variable): positive
literals are sort-merge joins (or semi-joins when they bind nothing), negative literals
anti-joins, comparisons and arithmetic column operations (params stay exact rationals).  One
evaluation per step serves all agents.

The relations of one step are tiny (hundreds of rows), so the cost is the number of numpy
calls, not the data.  Hence what does not depend on the state is worked out once per program
and kept across steps: the literal order of every body and how each argument is matched (a
*plan*), and the interned ids of constants and terms.  Within a step, ``define`` strata (and
fact relations) are evaluated when a literal first asks for one of their predicates, so a rule
whose body fails early never pays for the helpers it would have used, and norm and constraint
bodies that begin with the same literals share the evaluation of that beginning.  Across
states, an action's domain and precondition and a norm's ground heads are carried over while
the rows of every relation they read are those of the last state (``VecEval.carried``).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from fractions import Fraction
from functools import partial
from itertools import chain
from typing import Any

import numpy as np

from engine.facts import MAX_INT, MIN_INT, value_symbol

from .fragment import FastProgram, Unsupported, _from_symbol, fmt, next_literal, parse_value, term_bound

BASE = 1 << 40
Sig = tuple[str, int]
_CODE_LIMIT = 1 << 62  # mixed-radix key codes stay below this
_DENSE_SPAN = 1 << 31  # a column spanning more is ranked instead of shifted


class Symbols:
    """Interning of symbols and function terms (persistent across steps: ids stay stable)."""

    def __init__(self) -> None:
        self.ids: dict[Any, int] = {}
        self.values: list[Any] = []
        self.parts: dict[int, tuple[str, tuple[int, ...]]] = {}
        self.raw: dict[str, int] = {}
        self.rows: dict[str, dict[tuple[int, ...], int]] = defaultdict(dict)
        # per symbol (index id - BASE): signature code and argument ids, synced lazily
        self._sig_code: dict[Sig, int] = {}
        self._sig = np.zeros(0, dtype=np.int64)
        self._args: list[np.ndarray] = []
        self._synced = 0
        self._text: dict[int, str] = {}

    def intern_raw(self, x: Any) -> int:
        """Id of a fact argument as the adapter gives it (int or clingo-term text)."""
        if isinstance(x, str):
            got = self.raw.get(x)
            if got is None:
                got = self.intern(parse_value(x))
                self.raw[x] = got
            return got
        if type(x) is int and MIN_INT <= x <= MAX_INT:
            return x
        # anything else as the clingo backend reads it: a worded StateError for booleans,
        # fractions and integers clingo would wrap, 2.0 and numpy scalars as their integers
        return self.intern(_from_symbol(value_symbol(x)))

    def intern(self, v: Any) -> int:
        if isinstance(v, bool):
            v = int(v)
        if isinstance(v, int):
            if abs(v) >= BASE:
                raise Unsupported("integer too large for the vectorised path")
            return v
        got = self.ids.get(v)
        if got is not None:
            return got
        if isinstance(v, tuple):
            return self._new(v, (v[0], tuple(self.intern(x) for x in v[1:])))
        return self._new(v, None)

    def _new(self, v: Any, part: tuple[str, tuple[int, ...]] | None) -> int:
        k = BASE + len(self.values)
        self.ids[v] = k
        self.values.append(v)
        if part is not None:
            self.parts[k] = part
        return k

    def value(self, k: int) -> Any:
        return int(k) if k < BASE else self.values[int(k) - BASE]

    def text(self, k: int) -> str:
        """Clingo's text of an id, kept: ids are stable, and the answers of every state name
        mostly the same terms (formatting them afresh was most of ``norm_heads``)."""
        got = self._text.get(k)
        if got is None:
            got = self._text[k] = fmt(self.value(k))
        return got

    def intern_rows(self, name: str, cols: list[np.ndarray]) -> np.ndarray:
        """Ids of the function terms ``name(c1, ..., ck)`` for each row of the columns."""
        if not len(cols[0]):
            return np.zeros(0, dtype=np.int64)
        cache = self.rows[name]
        keys = list(zip(*[c.tolist() for c in cols]))
        get = cache.get
        ids = list(map(get, keys))
        if None in ids:
            for r, key in enumerate(keys):
                if ids[r] is None:
                    got = get(key)
                    if got is None:
                        got = cache[key] = self._term(name, key)
                    ids[r] = got
        return np.array(ids, dtype=np.int64)

    def _term(self, name: str, args: tuple[int, ...]) -> int:
        """Id of ``name(args)`` from argument ids (no recursive interning of the args)."""
        v = (name, *(self.value(x) for x in args))
        got = self.ids.get(v)
        return got if got is not None else self._new(v, (name, args))

    def _sync(self) -> None:
        """Bring the per-symbol arrays up to the symbols interned since the last call."""
        n, done = len(self.values), self._synced
        if done == n:
            return
        if n > len(self._sig):  # capacity doubles: each step adds a few terms
            cap = max(n, 2 * len(self._sig), 256)
            self._sig = _grown(self._sig, cap, -1)
            self._args = [_grown(col, cap, 0) for col in self._args]
        for k in range(done, n):
            part = self.parts.get(BASE + k)
            if part is None:  # a constant: signature -1
                continue
            name, args = part
            self._sig[k] = self._sig_code.setdefault((name, len(args)), len(self._sig_code))
            while len(self._args) < len(args):
                self._args.append(np.zeros(len(self._sig), dtype=np.int64))
            for pos, a in enumerate(args):
                self._args[pos][k] = a
        self._synced = n

    def sig_code(self, sig: Sig) -> int | None:
        """The code ``sig_codes`` gives the function terms of signature ``sig`` (None: no
        term of it interned)."""
        return self._sig_code.get(sig)

    def sig_codes(self, ids: np.ndarray) -> np.ndarray:
        """Per id, the code of its signature (``sig_code``), -1 for integers and constants."""
        self._sync()
        idx = ids - BASE
        sym = idx >= 0
        return np.where(sym, self._sig[np.where(sym, idx, 0)], -1)

    def of_sig(self, ids: np.ndarray, sig: Sig) -> np.ndarray:
        """Boolean mask of the ids that are function terms of signature ``sig``."""
        self._sync()
        code = self._sig_code.get(sig)
        if code is None:
            return np.zeros(len(ids), dtype=bool)
        idx = ids - BASE
        sym = idx >= 0
        return sym & (self._sig[np.where(sym, idx, 0)] == code)

    def arg(self, ids: np.ndarray, pos: int) -> np.ndarray:
        """The pos-th argument id of function-term ids (of arity > pos; others give junk)."""
        self._sync()
        if pos >= len(self._args):  # no term has that many arguments
            return np.zeros(len(ids), dtype=np.int64)
        return self._args[pos][np.maximum(ids - BASE, 0)]


def _grown(arr: np.ndarray, cap: int, fill: int) -> np.ndarray:
    out = np.full(cap, fill, dtype=np.int64)
    out[: len(arr)] = arr
    return out


class Table:
    """A binding table: equal-length int64 columns, one per bound variable."""

    __slots__ = ("cols", "n")

    def __init__(self, cols: dict[str, np.ndarray] | None = None, n: int = 1) -> None:
        self.cols = cols or {}
        self.n = n

    def take(self, idx: np.ndarray) -> Table:
        return Table({k: v[idx] for k, v in self.cols.items()}, len(idx))

    def mask(self, m: np.ndarray) -> Table:
        return self.take(np.flatnonzero(m))

    def empty(self) -> Table:
        return Table({k: v[:0] for k, v in self.cols.items()}, 0)


# ------------------------------------------------------------ keys, joins, membership
def _dense(col: np.ndarray) -> tuple[np.ndarray, int]:
    """Codes in [0, span) that are equal exactly where the values are."""
    lo = int(col.min())
    span = int(col.max()) - lo + 1
    if span <= _DENSE_SPAN:
        return col - lo, span
    uniq, inv = np.unique(col, return_inverse=True)
    return inv.reshape(-1), len(uniq)


def _row_codes(cols: Sequence[np.ndarray]) -> np.ndarray:
    """One int64 per row, equal exactly for equal rows (mixed radix over the columns)."""
    if len(cols) == 1:
        return cols[0]
    code, total = _dense(cols[0])
    for col in cols[1:]:
        c, span = _dense(col)
        if total * span >= _CODE_LIMIT:  # rank the codes so far: at most one per row
            uniq, inv = np.unique(code, return_inverse=True)
            code, total = inv.reshape(-1), len(uniq)
        code = code * span + c
        total *= span
    return code


def _codes(pairs: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Joint codes of multi-column keys on both sides (left columns, right columns)."""
    if len(pairs) == 1:
        return pairs[0]
    n = len(pairs[0][0])
    code = _row_codes([np.concatenate(p) for p in pairs])
    return code[:n], code[n:]


def _distinct(cols: Sequence[np.ndarray], n: int) -> np.ndarray:
    """Row indices of the first occurrence of every distinct row."""
    if not cols:
        return np.arange(min(n, 1))
    code = _row_codes(cols)
    order = np.argsort(code, kind="stable")
    s = code[order]
    keep = np.ones(n, dtype=bool)
    keep[1:] = s[1:] != s[:-1]
    return order[keep]


def _member(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """For each left code: does it occur among the right codes?"""
    if not len(right):
        return np.zeros(len(left), dtype=bool)
    rs = np.sort(right)
    pos = np.minimum(np.searchsorted(rs, left), len(rs) - 1)
    return rs[pos] == left


def _join(left_codes: np.ndarray, right_codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All index pairs (i, j) with left_codes[i] == right_codes[j]."""
    order = np.argsort(right_codes, kind="stable")  # pairs by i, then j (as joins.join)
    rs = right_codes[order]
    lo = np.searchsorted(rs, left_codes, "left")
    counts = np.searchsorted(rs, left_codes, "right") - lo
    li = np.repeat(np.arange(len(left_codes)), counts)
    if not len(li):
        return li, li
    starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
    return li, order[np.arange(len(li)) + starts]


# ----------------------------------------------------------------------- plans
# An argument pattern, compiled once for the variables bound when the literal is reached:
#   None                 anonymous, matches anything
#   ("new", name)        binds a variable
#   ("same", name)       a variable bound earlier in the same literal: equality filter
#   ("const", id)        a ground constant: equality filter
#   ("key", term)        a term bound by the table: join key
#   ("func", name, arity, subpatterns)  a function term with unbound parts: decomposed
Pattern = Any


def _compile(vp: VecProgram, args: Sequence[Any], names: set[str]
             ) -> tuple[tuple[Pattern, ...], set[str]]:
    """Compile the arguments of one literal against the bound ``names``: (patterns, the
    variables they bind)."""
    a = vp.ast
    fresh: set[str] = set()

    def pattern(t: Any) -> Pattern:
        if isinstance(t, a.Anon):
            return None
        if isinstance(t, a.Var) and t.name not in names:
            if t.name in fresh:
                return ("same", t.name)
            fresh.add(t.name)
            return ("new", t.name)
        if isinstance(t, (a.Func, a.Atom)) and t.args and not term_bound(a, t, names):
            return ("func", t.name, len(t.args), tuple(pattern(x) for x in t.args))
        cid = vp.const_id(t)
        return ("key", t) if cid is None else ("const", cid)

    return tuple(pattern(t) for t in args), fresh


class _Plan:
    """Literal order and compiled argument patterns of one body, for given bound variables.

    Steps: ("lit", sig, negated, patterns), ("do", sig, patterns over (__xid, args..)),
    ("cmp", literal), ("assign", variable, term).  State literals are "lit" steps in every
    body, action constraints included: they read the current state.  ``prefixes[k]`` numbers
    the first k + 1 steps (with the start variables): bodies that begin alike get the same
    numbers."""

    def __init__(self, vp: VecProgram, literals: Sequence[Any], names: Iterable[str]) -> None:
        ast = vp.ast
        self.names = set(names)
        start = frozenset(names)
        self.steps: list[tuple] = []
        todo = list(literals)
        bound = partial(term_bound, ast)
        while todo:
            lit = todo.pop(next_literal(ast, todo, self.names, bound))
            if isinstance(lit, ast.Comparison):
                self.steps.append(self._comparison(ast, lit))
            elif isinstance(lit, ast.StatusLiteral):
                args = (ast.Var("__xid"), *lit.atom.args)
                self.steps.append(("do", _sig(lit.atom), self._patterns(vp, args)))
            else:
                pats = self._patterns(vp, lit.atom.args)
                self.steps.append(("lit", _sig(lit.atom), lit.negated, pats))
        self.prefixes = [vp.prefix_id((start, *self.steps[:k + 1]))
                         for k in range(len(self.steps))]
        # the relations of the positive state literals: one of them empty, no binding
        self.positive = list(dict.fromkeys(st[1] for st in self.steps
                                           if st[0] == "lit" and not st[2]))
        # the first step that reads the request's candidates: the prefixes from it on depend
        # on them (VecEval.solve_shared keeps those with the candidates)
        self.first_do = next((k for k, st in enumerate(self.steps) if st[0] == "do"),
                             len(self.steps))

    def _patterns(self, vp: VecProgram, args: Sequence[Any]) -> tuple[Pattern, ...]:
        pats, fresh = _compile(vp, args, self.names)
        self.names |= fresh
        return pats

    def _comparison(self, ast: Any, lit: Any) -> tuple:
        lb = term_bound(ast, lit.left, self.names)
        rb = term_bound(ast, lit.right, self.names)
        if lb and rb:
            return ("cmp", lit)
        var, expr = (lit.left, lit.right) if rb else (lit.right, lit.left)
        self.names.add(var.name)
        return ("assign", var.name, expr)


def _sig(atom: Any) -> Sig:
    return (atom.name, len(atom.args))


# ------------------------------------------------------------------ evaluation
class VecEval:
    """Vectorised body evaluation over the interned relations of one state."""

    def __init__(self, vp: VecProgram, facts: Mapping[str, Iterable[Sequence[Any]]]) -> None:
        self.vp = vp
        self.ast = vp.ast
        self.params = vp.ref.params
        self.syms = vp.syms
        self.rels: dict[Sig, np.ndarray] = {}
        self._raw: dict[Sig, list[Sequence[Any]]] = {}  # facts not read yet: converted then
        self._pending = dict(vp.stratum_of)  # define heads whose stratum has not run yet
        self._shared: dict[int, Table] = {}  # prefix number -> its table (solve_shared)
        self.given: dict[Sig, list[Sequence[Any]]] = {}  # the rows as loaded, kept (carried)
        self._load(facts)

    # ------------------------------------------------------------------ relations
    def _load(self, facts: Mapping[str, Iterable[Sequence[Any]]]) -> None:
        """Facts as the adapter gives them: arguments are ints or clingo-term text."""
        for pred, rows in facts.items():
            rows = list(rows)
            arities = set(map(len, rows))
            for arity in arities:
                group = rows if len(arities) == 1 else [r for r in rows if len(r) == arity]
                self._raw[(pred, arity)] = self.given[(pred, arity)] = group

    def _array(self, rows: list[Sequence[Any]], arity: int) -> np.ndarray:
        if arity == 0:
            return np.zeros((1, 0), dtype=np.int64)
        if all(type(x) is int for x in rows[0]):  # all-integer relations convert at once
            try:
                flat = np.fromiter(chain.from_iterable(rows), np.int64, len(rows) * arity)
                return flat.reshape(len(rows), arity)
            except (TypeError, ValueError):
                pass
        return _stacked([self._column(col) for col in zip(*rows)])

    def _column(self, col: tuple) -> np.ndarray:
        if type(col[0]) is str:
            ids = list(map(self.syms.raw.get, col))
            if None not in ids:
                return np.array(ids, dtype=np.int64)
        elif set(map(type, col)) == {int}:  # numpy would read "+1", 1.5 and True as 1
            ints = np.fromiter(col, np.int64, len(col))
            if MIN_INT <= ints.min() and ints.max() <= MAX_INT:
                return ints
        raw = self.syms.intern_raw
        return np.array([raw(x) for x in col], dtype=np.int64)

    def _convert(self, sig: Sig) -> None:
        rows = self._raw.pop(sig, None)
        if rows is not None:
            self.rels[sig] = self._array(rows, sig[1])

    def carried(self, key: Any, reads: tuple[Sig, ...] | None, compute: Callable[[], Any]) -> Any:
        """``compute()``, or its value from an earlier state of this program whose fact rows
        of the relations ``reads`` (``VecProgram.reads``) were equal (==) to this state's: the
        value is a function of those rows alone (ids are stable across states), and in
        consecutive states of a simulation most relations keep their rows (teams, cameras,
        payloads), so action domains and norm bodies over them need not be evaluated
        again.  ``reads`` None: never carried.  Only the last state's value is kept per key.
        Rows compare with ``==`` (1 and True alike): a carried value's relations are not
        converted again, so their argument types are checked as those of any relation that
        this state's evaluation does not read, not at all."""
        if reads is None:
            return compute()
        rows = tuple(self.given.get(sig, _NO_ROWS) for sig in reads)
        kept = self.vp.carry.get(key)
        if kept is not None and kept[0] == rows:
            return kept[1]
        value = compute()
        self.vp.carry[key] = (rows, value)
        return value

    def rel(self, sig: Sig) -> np.ndarray:
        self._convert(sig)
        k = self._pending.get(sig)
        if k is not None:
            self._run_stratum(k)
        got = self.rels.get(sig)
        return got if got is not None else np.zeros((0, sig[1]), dtype=np.int64)

    def _run_stratum(self, k: int) -> None:
        """Evaluate one stratum of define rules (lower strata are pulled in by ``rel``)."""
        rules, recursive = self.vp.strata[k]
        for d in rules:
            self._pending.pop(_sig(d.head), None)
        # A stratum that does not read its own heads reads only final relations (facts and
        # lower strata), so its bodies share evaluated prefixes with each other and with the
        # norms and domains: rule sets define several helpers over the same join (GUARDIAN's
        # four utility predicates all begin utility, adjacent, utility).
        solve = self.solve if recursive else self.solve_shared
        changed = True
        while changed:
            changed = False
            for d in rules:
                T = solve(d.body)
                if T.n:
                    changed |= self.add(_sig(d.head), [self.value(x, T) for x in d.head.args],
                                        T.n)
            changed &= recursive

    def add(self, sig: Sig, cols: list[np.ndarray], n: int) -> bool:
        self._convert(sig)  # facts of a defined predicate come first
        old = self.rels.get(sig)
        rows = _stacked(cols) if cols else np.zeros((n, 0), dtype=np.int64)
        if old is not None and len(old):
            rows = np.concatenate([old, rows])
        new = rows[self._distinct_rows(rows)]
        self.rels[sig] = new
        return old is None or len(new) != len(old)

    def _distinct_rows(self, rows: np.ndarray) -> np.ndarray:
        """``_distinct`` of a relation's rows, compiled where the program uses the compiled
        joins (the same indices)."""
        compiled = self.vp.joins
        if compiled is not None and rows.shape[1] and len(rows) and rows.dtype == np.int64:
            idx, ok = compiled[2](np.ascontiguousarray(rows))
            if ok:
                return idx
        return _distinct([rows[:, k] for k in range(rows.shape[1])], len(rows))

    # ------------------------------------------------------------------ terms
    def rational(self, t: Any, T: Table) -> tuple[np.ndarray, int]:
        """Numeric value of a term per row as (numerators, common denominator)."""
        a = self.ast
        n = T.n
        if isinstance(t, a.Var):
            col = T.cols[t.name]
            if (col >= BASE).any():
                raise _SymbolArith
            return col, 1
        if isinstance(t, a.Num) or (isinstance(t, a.Const) and t.name in self.params):
            v = Fraction(t.value) if isinstance(t, a.Num) else self.params[t.name]
            return np.full(n, v.numerator, dtype=np.int64 if abs(v.numerator) < _EXACT_LIMIT else object), \
                v.denominator
        if isinstance(t, a.Neg):
            x, d = self.rational(t.operand, T)
            return -x, d
        if isinstance(t, a.BinOp):
            x, dx = self.rational(t.left, T)
            y, dy = self.rational(t.right, T)
            if t.op == "+":
                return exact_mul(x, dy) + exact_mul(y, dx), dx * dy
            if t.op == "-":
                return exact_mul(x, dy) - exact_mul(y, dx), dx * dy
            if t.op == "*":
                return exact_mul(x, y), dx * dy
            if dx != 1 or dy != 1:
                raise Unsupported("division involving fractional params")
            x, y = _int64(x), _int64(y)
            with np.errstate(divide="ignore", invalid="ignore"):
                if t.op == "/":
                    q = np.where(y != 0, np.trunc(x / np.where(y == 0, 1, y)), 0).astype(np.int64)
                else:
                    q = np.where(y != 0, x - np.trunc(x / np.where(y == 0, 1, y)).astype(np.int64)
                                 * y, 0)
            return q, 1
        raise _SymbolArith

    def value(self, t: Any, T: Table) -> np.ndarray:
        """Id column of a bound term (ints for numbers; fractional results raise)."""
        a = self.ast
        if isinstance(t, a.Var):
            return T.cols[t.name]
        cid = self.vp.const_id(t)
        if cid is not None:
            return np.full(T.n, cid, dtype=np.int64)
        if isinstance(t, (a.Func, a.Atom)):
            return self.syms.intern_rows(t.name, [self.value(x, T) for x in t.args])
        num, den = self.rational(t, T)
        if den != 1:
            if (num % den != 0).any():
                raise Unsupported("a fractional value where an integer is needed")
            num = num // den
        return _int64(num)

    # ------------------------------------------------------------------ bodies
    def solve(self, literals: Sequence[Any], T: Table | None = None,
              look: _Candidates | None = None) -> Table:
        """All bindings of ``literals`` extending ``T``; ``look`` resolves the ``do``
        literals of action constraints."""
        T = Table() if T is None else T
        if not literals or not T.n:
            return T
        for step in self.vp.plan(literals, T.cols).steps:
            T = self._step(step, T, look)
            if not T.n:
                break
        return T

    def solve_shared(self, literals: Sequence[Any], look: _Candidates | None = None) -> Table:
        """``solve`` from the empty table, sharing evaluated prefixes with the other bodies
        solved so this step (rule sets often begin every action domain and norm with the same
        type literal, such as ``agent(D)``).  Only for bodies over final
        relations: not for the rules of a stratum being evaluated.  A prefix that has read
        the candidates ``look`` (from the plan's first ``do`` step on) is kept with them, not
        with the state: one evaluated state answers several requests (``StateEvaluation``),
        each with its own candidates."""
        if not literals:
            return Table()
        plan = self.vp.plan(literals, ())
        if any(self._known_empty(sig) for sig in plan.positive):
            return Table({}, 0)  # a positive literal over an empty relation: no binding
        state, asked = self._shared, look.shared if look is not None else None
        T, start = Table(), 0
        for k in range(len(plan.steps) - 1, -1, -1):
            got = (state if k < plan.first_do else asked).get(plan.prefixes[k])
            if got is not None:
                T, start = got, k + 1
                break
        for k in range(start, len(plan.steps)):
            if not T.n:
                break
            T = self._step(plan.steps[k], T, look)
            (state if k < plan.first_do else asked)[plan.prefixes[k]] = T
        return Table(dict(T.cols), T.n)  # the caller may add columns

    def _known_empty(self, sig: Sig) -> bool:
        """Whether the relation ``sig`` is empty, known without evaluating anything: facts
        (given or not), or a define stratum already evaluated."""
        if sig in self._pending:
            return False
        raw = self._raw.get(sig)
        if raw is not None:
            return not raw
        got = self.rels.get(sig)
        return got is None or not len(got)

    def _step(self, step: tuple, T: Table, look: _Candidates | None) -> Table:
        kind = step[0]
        if kind == "lit":
            return self.literal(T, self.rel(step[1]), step[3], step[2])
        if kind == "do":
            return self.literal(T, look.do_rel(step[1]), step[2], False)
        if kind == "cmp":
            return self._compare(step[1], T)
        return self._assign(step[1], step[2], T)

    def _match(self, R: np.ndarray, pats: Sequence[Pattern]
               ) -> tuple[dict[str, np.ndarray], list[tuple[Any, np.ndarray]]] | None:
        """Match the rows of ``R`` against compiled patterns: (new variable columns, join
        keys), restricted to the matching rows; None when no row matches."""
        filters: list[np.ndarray] = []
        new: dict[str, np.ndarray] = {}
        keys: list[tuple[Any, np.ndarray]] = []
        for k, p in enumerate(pats):
            if p is not None:
                self._match_col(p, R[:, k], filters, new, keys)
        if filters:
            ok = filters[0]
            for f in filters[1:]:
                ok = ok & f
            sel = np.flatnonzero(ok)
            if not len(sel):
                return None
            new = {k: v[sel] for k, v in new.items()}
            keys = [(t, c[sel]) for t, c in keys]
        return new, keys

    def _match_col(self, p: Pattern, col: np.ndarray, filters: list, new: dict,
                   keys: list) -> None:
        kind = p[0]
        if kind == "new":
            new[p[1]] = col
        elif kind == "same":
            filters.append(new[p[1]] == col)
        elif kind == "const":
            filters.append(col == p[1])
        elif kind == "key":
            keys.append((p[1], col))
        else:  # function term with unbound parts
            _, name, arity, subs = p
            filters.append(self.syms.of_sig(col, (name, arity)))
            for pos, sub in enumerate(subs):
                if sub is not None:
                    self._match_col(sub, self.syms.arg(col, pos), filters, new, keys)

    def _key_pairs(self, T: Table, keys: list[tuple[Any, np.ndarray]]
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
        """(table column, relation column) per join key."""
        try:
            return [(self.value(t, T), col) for t, col in keys]
        except _SymbolArith:
            raise Unsupported("arithmetic on symbols") from None

    def _compiled(self, kernel: int, pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple | None:
        """``joins.join`` (0) or ``joins.member`` (1) of the key pairs where the program uses
        the compiled joins and the keys fit them, else None (the numpy code then)."""
        compiled = self.vp.joins
        if compiled is None or any(x.dtype != np.int64 for p in pairs for x in p):
            return None
        got = compiled[kernel](_stacked([x for x, _ in pairs]),
                               _stacked([y for _, y in pairs]))
        return got if got[-1] else None

    def _join_keys(self, T: Table, keys: list[tuple[Any, np.ndarray]]
                   ) -> tuple[np.ndarray, np.ndarray]:
        pairs = self._key_pairs(T, keys)
        got = self._compiled(0, pairs)
        return (got[0], got[1]) if got is not None else _join(*_codes(pairs))

    def _member_keys(self, T: Table, keys: list[tuple[Any, np.ndarray]]) -> np.ndarray:
        pairs = self._key_pairs(T, keys)
        got = self._compiled(1, pairs)
        return got[0] if got is not None else _member(*_codes(pairs))

    def literal(self, T: Table, R: np.ndarray, pats: Sequence[Pattern], neg: bool) -> Table:
        """Join (or anti-join) the table with relation rows ``R`` under compiled patterns."""
        got = self._match(R, pats) if len(R) else None
        if got is None:
            return T if neg else T.empty()
        new, keys = got
        if not new:  # a filter: semi-join, or anti-join when negated
            if not keys:
                return T.empty() if neg else T
            hit = self._member_keys(T, keys)
            return T.mask(~hit if neg else hit)
        m = len(next(iter(new.values())))
        if keys:
            li, rj = self._join_keys(T, keys)
            out = T.take(li)
            for name, col in new.items():
                out.cols[name] = col[rj]
            return out
        if T.n == 1:  # the common first literal: the relation's columns are the table
            out = T.take(np.zeros(m, dtype=np.intp)) if T.cols else Table({}, m)
            out.cols.update(new)
            return out
        out = T.take(np.repeat(np.arange(T.n), m))
        for name, col in new.items():
            out.cols[name] = np.tile(col, T.n)
        return out

    def _assign(self, name: str, expr: Any, T: Table) -> Table:
        out = Table(dict(T.cols), T.n)
        try:
            out.cols[name] = self.value(expr, T)
        except _SymbolArith:
            return T.empty()
        return out

    def _compare(self, lit: Any, T: Table) -> Table:
        if lit.op in ("=", "!="):
            try:
                x, y = self.value(lit.left, T), self.value(lit.right, T)
                m = x == y
            except (Unsupported, _SymbolArith):
                (x, dx), (y, dy) = self.rational(lit.left, T), self.rational(lit.right, T)
                m = (exact_mul(x, dy) == exact_mul(y, dx)).astype(bool)
            return T.mask(m if lit.op == "=" else ~m)
        try:
            (x, dx), (y, dy) = self.rational(lit.left, T), self.rational(lit.right, T)
        except _SymbolArith:
            raise Unsupported("order comparison on symbols") from None
        lx, ry = exact_mul(x, dy), exact_mul(y, dx)
        m = {"<": lx < ry, "<=": lx <= ry, ">": lx > ry, ">=": lx >= ry}[lit.op]
        return T.mask(m.astype(bool))


def _stacked(cols: Sequence[np.ndarray]) -> np.ndarray:
    """Int64 columns side by side as one C-contiguous (n, k) array, k >= 1: what
    ``np.column_stack`` gives, in a few cheap calls (the arrays are tiny, and column_stack's
    own overhead was a tenth of an evaluation)."""
    if len(cols) == 1:
        return np.ascontiguousarray(cols[0]).reshape(-1, 1)
    out = np.empty((len(cols[0]), len(cols)), dtype=np.int64)
    for k, col in enumerate(cols):
        out[:, k] = col
    return out


_NO_ROWS: list = []  # the rows of a relation the state does not give (VecEval.carried)


class _SymbolArith(Exception):
    pass


# Exact arithmetic on numerator columns: int64 while the operands' magnitudes prove that the
# product fits, Python integers (object arrays) beyond, as fractional params with many digits
# need (the clingo path compares them exactly too, engine.compiler.ExactArithmetic).
_EXACT_LIMIT = 1 << 62


def _magnitude(x: np.ndarray | int) -> int:
    if isinstance(x, np.ndarray):
        return int(np.abs(x).max()) if len(x) else 0
    return abs(int(x))


def exact_mul(x: np.ndarray, y: np.ndarray | int) -> np.ndarray:
    """``x * y`` elementwise (``y`` a column or an integer), without int64 overflow."""
    if isinstance(y, np.ndarray) and y.dtype == object or x.dtype == object or \
            _magnitude(x) * _magnitude(y) >= _EXACT_LIMIT:
        x = x.astype(object)
        y = y.astype(object) if isinstance(y, np.ndarray) else int(y)
    return x * y


def _int64(x: np.ndarray) -> np.ndarray:
    """An exact integer column back as int64 ids; beyond the integer ids, outside the fragment."""
    if x.dtype != object:
        return x
    if _magnitude(x) >= BASE:
        raise Unsupported("integer too large for the vectorised path")
    return x.astype(np.int64)


# ------------------------------------------------------------------------ program
class VecProgram:
    """The compiled program: the fragment checks and strata of :class:`FastProgram`, plans
    and interned symbols kept across states."""

    def __init__(self, program: Any) -> None:
        self.ref = FastProgram(program)  # fragment checks and strata
        self.ast = self.ref.ast
        self.syms = Symbols()
        self.joins: tuple | None = None  # joins.kernels() once use_compiled_joins turns them on
        self._plans: dict[tuple, tuple[Sequence[Any], _Plan]] = {}
        self._patterns: dict[tuple, tuple[Sequence[Any], tuple[Pattern, ...]]] = {}
        self._prefixes: dict[tuple, int] = {}
        self.carry: dict[Any, tuple[tuple, Any]] = {}  # VecEval.carried: key -> (rows, value)
        self._reads: dict[tuple, tuple[tuple, tuple[Sig, ...] | None]] = {}
        self.strata: list[tuple[list[Any], bool]] = []
        self.stratum_of: dict[Sig, int] = {}
        for k, rules in enumerate(self.ref._strata):
            heads = {_sig(d.head) for d in rules}
            recursive = any(isinstance(lit, self.ast.StateLiteral) and _sig(lit.atom) in heads
                            for d in rules for lit in d.body)
            self.strata.append((rules, recursive))
            self.stratum_of.update((s, k) for s in heads)
        self.dom_args = [(self.ast.Var("__id"), *n.action.args) for n in self.ref.norms]
        self.norm_reads = [_norm_reads(self, n) for n in self.ref.norms]
        # per action constraint, the distinct signatures of its do literals (never negated)
        self.constraint_do_sigs = [
            list(dict.fromkeys(_sig(x.atom) for x in c.body if isinstance(x, self.ast.StatusLiteral)))
            for c in self.ref.constraints]
        self.constraint_two_sigs = [_distinct_do_sigs(self.ast, c.body)
                                    for c in self.ref.constraints]

    def plan(self, literals: Sequence[Any], names: Iterable[str]) -> _Plan:
        key = (id(literals), frozenset(names))
        got = self._plans.get(key)
        if got is None:  # the body is kept with its plan, so its id stays its own
            got = (literals, _Plan(self, literals, key[1]))
            self._plans[key] = got
        return got[1]

    def reads(self, *bodies: Sequence[Any]) -> tuple[Sig, ...] | None:
        """The relations whose given rows decide the bindings of ``bodies`` (literal
        sequences that live as long as the program): their state literals' predicates and,
        through the define rules of those that are defined, the predicates of those rules'
        bodies, in a fixed order; None where a body has a status literal (the candidates',
        not the state's)."""
        key = tuple(map(id, bodies))
        if key not in self._reads:
            found: dict[Sig, None] = {}
            ok = all(self._collect_reads(body, found) for body in bodies)
            self._reads[key] = (bodies, tuple(found) if ok else None)  # bodies kept: ids stay theirs
        return self._reads[key][1]

    def _collect_reads(self, body: Sequence[Any], found: dict[Sig, None]) -> bool:
        ast = self.ast
        for lit in body:
            if isinstance(lit, ast.Comparison):
                continue
            if not isinstance(lit, ast.StateLiteral):
                return False
            sig = _sig(lit.atom)
            if sig in found:
                continue
            found[sig] = None  # given facts of a defined predicate count too
            k = self.stratum_of.get(sig)
            if k is not None and not all(self._collect_reads(d.body, found)
                                         for d in self.strata[k][0]):
                return False
        return True

    def prefix_id(self, steps: tuple) -> int:
        return self._prefixes.setdefault(steps, len(self._prefixes))

    def patterns(self, args: Sequence[Any], names: Iterable[str]) -> tuple[Pattern, ...]:
        """Compiled patterns of a literal made up by the caller (``args`` must live as long
        as the program: its id is the key)."""
        key = (id(args), frozenset(names))
        got = self._patterns.get(key)
        if got is None:
            got = (args, _compile(self, args, set(key[1]))[0])
            self._patterns[key] = got
        return got[1]

    def const_id(self, t: Any) -> int | None:
        """The id of a ground term without arithmetic, else None."""
        a = self.ast
        if isinstance(t, a.Const):
            if t.name in self.ref.params:
                v = self.ref.params[t.name]
                return int(v) if v.denominator == 1 else None
            return self.syms.intern(t.name)
        if isinstance(t, a.Num):
            return int(t.value) if t.value.denominator == 1 else None
        if isinstance(t, a.Str):
            return self.syms.intern(t.value)
        if isinstance(t, (a.Func, a.Atom)) and not t.args:
            return self.syms.intern(t.name)
        return None


# ----------------------------------------------------------------------- masks
class _Actions:
    """Domains and preconditions of all agents."""

    def __init__(self, vp: VecProgram, ev: VecEval) -> None:
        self.domain: set[int] = set()
        self.pre: set[int] = set()
        self.dom_rel: dict[Sig, list[np.ndarray]] = defaultdict(list)  # sig -> [id, args..]
        for k, item in enumerate(vp.ref.actions):
            got = ev.carried(("action", k), vp.reads(item.domain, item.requires),
                             partial(self._action, vp, ev, item))
            if got is not None:
                domain, rows, pre = got
                self.domain.update(domain)
                self.dom_rel[_sig(item.head)].append(rows)
                self.pre.update(pre)

    @staticmethod
    def _action(vp: VecProgram, ev: VecEval, item: Any
                ) -> tuple[list[int], np.ndarray, list[int]] | None:
        """One action's (domain ids, domain rows [id, args..], ids with their precondition),
        None for an empty domain."""
        head = item.head
        T = ev.solve_shared(item.domain)
        if not T.n:
            return None
        if not term_bound(vp.ast, head, set(T.cols)):
            raise Unsupported(f"action {head.name}: head variables not bound by 'for'")
        args = [ev.value(x, T) for x in head.args]
        ids = vp.syms.intern_rows(head.name, args)
        T.cols["__act"] = ids
        P = ev.solve(item.requires, T) if item.requires else T
        return ids.tolist(), _stacked([ids, *args]), P.cols["__act"].tolist() if P.n else []

    def rel(self, sig: Sig) -> np.ndarray | None:
        rows = self.dom_rel.get(sig)
        return np.concatenate(rows) if rows else None


def _agent_of(syms: Symbols, k: int) -> int:
    """The agent of an action id: its first argument (a constant action is its own agent)."""
    part = syms.parts.get(k)
    return part[1][0] if part and part[1] else k


class _Status:
    """The least status set of every agent: F, Do per agent, and the agents at bottom."""

    def __init__(self, vp: VecProgram, acts: _Actions, heads: Sequence[np.ndarray],
                 ignore: frozenset[str]) -> None:
        self.syms = vp.syms
        S: dict[str, set[int]] = {"F": set(), "P": set(), "O": set(), "Do": set()}
        self.bottom: set[int] = set()
        for n, ids in zip(vp.ref.norms, heads):
            self._norm(acts, n.op, ids, S)
        S["Do"] |= S["O"]
        S["P"] |= S["O"] | S["Do"]
        for k in (S["P"] & S["F"]) | (S["P"] - acts.pre):
            self.bottom.add(self._agent(k))
        self.F = S["F"]
        self.do_by_agent: dict[int, set[int]] = defaultdict(set)
        for k in S["Do"]:
            self.do_by_agent[self._agent(k)].add(k)
        self.ignored: dict[int, list[int]] = defaultdict(list)  # agent -> ignorable actions
        for sig, rows in acts.dom_rel.items():
            if sig[0] in ignore:
                for k in dict.fromkeys(np.concatenate(rows)[:, 0].tolist()):
                    if k in acts.pre and k not in self.F:
                        self.ignored[self._agent(k)].append(k)

    def _agent(self, k: int) -> int:
        return _agent_of(self.syms, k)

    def _norm(self, acts: _Actions, op: str, ids: np.ndarray, S: dict[str, set[int]]) -> None:
        """Status atoms of one norm from its ground heads (``_norm_head_ids``); an O/P/Do head
        outside the domain puts its agent at bottom."""
        got = set(ids.tolist())
        S[op] |= got & acts.domain
        if op != "F":
            self.bottom.update(self._agent(k) for k in got - acts.domain)


class _Candidates:
    """The candidate CASs of all agents as (candidate, action) pairs, with the ``do``
    relations that action constraints read."""

    def __init__(self, syms: Symbols, xids: list[int], acts: list[int]) -> None:
        self.syms = syms
        self.X = np.array(xids, dtype=np.int64)
        self.A = np.array(acts, dtype=np.int64)
        self._bit: dict[int, int] | None = None  # some_has_all: signature code -> its bit
        self._two: set[int] | None = None  # some_has_two: codes some candidate holds twice
        self._held: set[int] = set()  # some_has_all: the distinct bit sets of the candidates
        self._do: dict[Sig, np.ndarray] = {}
        self.shared: dict[int, Table] = {}  # VecEval.solve_shared's prefixes that read these

    def some_has_all(self, sigs: Sequence[Sig], n: int) -> bool:
        """Whether some candidate (of ``n``) holds an action of each signature of ``sigs``
        (the ``do`` literals of a body, all on the same candidate ``__xid``): else no body
        with those literals holds on any candidate, and its joins can be skipped.  Each
        candidate's signatures are worked out once, as a bit set; a state's candidates have
        only a few distinct ones, so each body's question is a few integer tests."""
        if self._bit is None:
            self._signature_sets(n)
        want = 0
        for sig in sigs:
            bit = self._bit.get(self.syms.sig_code(sig))
            if bit is None:  # no candidate's action has this signature
                return False
            want |= bit
        return any(held & want == want for held in self._held)

    def some_has_two(self, sig: Sig) -> bool:
        """Whether some candidate holds two distinct actions of signature ``sig``: else a body
        whose ``do`` literals must bind two of them (``_distinct_do_sigs``) holds on none."""
        if self._two is None:
            codes = self.syms.sig_codes(self.A)
            order = np.lexsort((self.A, codes, self.X))  # by candidate, signature, action
            x, c, a = self.X[order], codes[order], self.A[order]
            two = (x[1:] == x[:-1]) & (c[1:] == c[:-1]) & (a[1:] != a[:-1])
            self._two = set(c[1:][two].tolist())
        code = self.syms.sig_code(sig)
        return code is not None and code in self._two

    def _signature_sets(self, n: int) -> None:
        """``_bit`` and ``_held`` (candidates with no action hold the empty set, 0)."""
        codes, bit_of = np.unique(self.syms.sig_codes(self.A), return_inverse=True)
        self._bit = {c: 1 << k for k, c in enumerate(codes.tolist())}
        if len(codes) < 63:  # the bit sets fit an int64: OR-ed per candidate by numpy
            held = np.zeros(n, dtype=np.int64)
            np.bitwise_or.at(held, self.X, np.left_shift(1, bit_of.reshape(-1)))
            self._held = set(held.tolist())
            return
        per = [0] * n
        for x, k in zip(self.X.tolist(), bit_of.reshape(-1).tolist()):
            per[x] |= 1 << k
        self._held = set(per)

    def do_rel(self, sig: Sig) -> np.ndarray:
        """(candidate, args..) rows of the candidates' actions of signature ``sig``."""
        got = self._do.get(sig)
        if got is None:
            sel = np.flatnonzero(self.syms.of_sig(self.A, sig))
            ids = self.A[sel]
            got = _stacked([self.X[sel]] + [self.syms.arg(ids, k) for k in range(sig[1])])
            self._do[sig] = got
        return got


class StateEvaluation:
    """One state evaluated once: its relations and define rules (``VecEval``), the action
    domains and preconditions (``_Actions``), the ground heads of every norm and, per set of
    ignorable actions, the least status sets (``_Status``).  ``cas_entries``, ``norm_heads`` and
    ``which_cas`` of the same state all read this one evaluation; each part is worked out when
    first asked for and kept."""

    def __init__(self, vp: VecProgram, facts: Mapping[str, Iterable[Sequence[Any]]]) -> None:
        self.vp = vp
        self.ev = VecEval(vp, facts)
        self.acts = _Actions(vp, self.ev)
        self._heads: list[np.ndarray] | None = None
        self._status: dict[frozenset[str], _Status] = {}
        self._done: dict[int, list[int]] | None = None

    @property
    def heads(self) -> list[np.ndarray]:
        """Per norm (in program order): the ids of its ground head actions."""
        if self._heads is None:
            vp = self.vp
            self._heads = [
                self.ev.carried(("norm", k), vp.norm_reads[k],
                                partial(_norm_head_ids, vp, self.ev, self.acts, n, dom_args))
                for k, (n, dom_args) in enumerate(zip(vp.ref.norms, vp.dom_args))]
        return self._heads

    def done_outside(self, agent: int) -> list[int]:
        """The agent's actions outside its domain that the state says are done (``done(A)``
        facts): its action constraints read them as part of every candidate's Do-set, as
        clingo and the reference do (docs/semantics.md); ``done`` facts about actions of the
        domain are read from the status set instead, and those about another agent's actions
        concern only that agent's constraints (each constraint speaks about one agent)."""
        if self._done is None:
            self._done = defaultdict(list)
            for k in dict.fromkeys(self.ev.rel(("done", 1))[:, 0].tolist()):
                if k not in self.acts.domain:
                    self._done[_agent_of(self.vp.syms, k)].append(k)
        return self._done.get(agent, [])

    def status(self, ignore: frozenset[str] = frozenset()) -> _Status:
        got = self._status.get(ignore)
        if got is None:
            got = self._status[ignore] = _Status(self.vp, self.acts, self.heads, ignore)
        return got


def cas_entries(vp: VecProgram, facts: Mapping[str, Iterable[Sequence[Any]]],
                agents: Sequence[str], singles: Mapping[str, Sequence[str]],
                ignore: Sequence[str] = ()) -> dict[str, set[str] | None]:
    """For each agent, which of ``""`` (no action) and its ``singles`` (action texts) are CASs
    up to the actions named in ``ignore`` (:meth:`engine.vectorised.Vectorised.single_cas`);
    ``None`` when the agent has no feasible status set."""
    return evaluation_cas_entries(StateEvaluation(vp, facts), agents, singles, ignore)


def evaluation_cas_entries(se: StateEvaluation, agents: Sequence[str],
                           singles: Mapping[str, Sequence[str]], ignore: Sequence[str] = ()
                           ) -> dict[str, set[str] | None]:
    """``cas_entries`` read from an evaluated state."""
    vp, ev, acts = se.vp, se.ev, se.acts
    ignored = frozenset(ignore)
    status = se.status(ignored)
    result: dict[str, set[str] | None] = {}
    xids: list[int] = []
    pairs: list[int] = []
    owner: list[tuple[str, str]] = []
    syms = vp.syms
    for agent in agents:
        av = syms.intern_raw(agent)
        if av in status.bottom:
            result[agent] = None
            continue
        result[agent] = set()
        done = se.done_outside(av)
        if not done and av not in status.do_by_agent and not status.ignored.get(av):
            # the common case, written out (a step asks it for every drone): Do(LSS) holds
            # nothing of the agent, so its candidates are {} ("") and {a} per single a that
            # _agent_candidates keeps, in that order
            owner.append((agent, ""))
            for term, a in _possible_singles(syms, acts, status, av, singles.get(agent, ())):
                xids.append(len(owner))
                pairs.append(a)
                owner.append((agent, term))
            continue
        for term, x in _agent_candidates(syms, acts, status, av, singles.get(agent, ()),
                                         ignored):
            xids += [len(owner)] * (len(x) + len(done))
            pairs += x
            pairs += done
            owner.append((agent, term))
    bad = _violated(vp, ev, _Candidates(vp.syms, xids, pairs), len(owner)) \
        if pairs else np.zeros(len(owner), dtype=bool)
    for (agent, term), broken in zip(owner, bad.tolist()):
        if not broken:
            result[agent].add(term)
    return result


def _agent_candidates(syms: Symbols, acts: _Actions, status: _Status, av: int,
                      singles: Sequence[str], ignore: frozenset[str]
                      ) -> list[tuple[str, tuple[int, ...]]]:
    """(single action term, CAS) candidates of one agent: Do(LSS), possibly with one ignorable
    action, plus at most one of the single actions that has its precondition and is not
    forbidden (``""`` is the CAS with no single action)."""
    parts = syms.parts
    ok = _possible_singles(syms, acts, status, av, singles)
    do0 = tuple(status.do_by_agent.get(av, ()))
    out: list[tuple[str, tuple[int, ...]]] = []
    for base in [do0] + [(*do0, e) for e in status.ignored.get(av, ()) if e not in do0]:
        rest = [k for k in base if parts[k][0] not in ignore]
        if len(rest) > 1:
            continue
        if not rest:
            out.append(("", base))
        out += [(term, base if a in base else (*base, a))
                for term, a in ok if not rest or rest[0] == a]
    return out


def _possible_singles(syms: Symbols, acts: _Actions, status: _Status, av: int,
                      singles: Sequence[str]) -> list[tuple[str, int]]:
    """(term, id) of the single actions of agent ``av`` that have their precondition and
    are not forbidden."""
    parts, pre, forbidden, known = syms.parts, acts.pre, status.F, syms.raw
    ok = []
    for term in singles:
        a = known.get(term)
        if a is None:
            a = syms.intern_raw(term)
        if a in pre and a not in forbidden and parts[a][1][0] == av:
            ok.append((term, a))
    return ok


def _violated(vp: VecProgram, ev: VecEval, cands: _Candidates, n: int) -> np.ndarray:
    """Per candidate: does it break an action constraint?"""
    bad = np.zeros(n, dtype=bool)
    for c, sigs, twice in zip(vp.ref.constraints, vp.constraint_do_sigs,
                              vp.constraint_two_sigs):
        if not cands.some_has_all(sigs, n):
            continue  # no candidate holds an action of every do literal: the body cannot hold
        if not all(cands.some_has_two(sig) for sig in twice):
            continue  # nor when it needs two distinct actions of a signature no candidate has
        T = ev.solve_shared(c.body, cands)
        if not T.n:
            continue
        xids = T.cols["__xid"]
        if c.head is not None:  # "do head when body": broken where head is not in X
            heads = ev.value(c.head, T)
            xids = xids[~_member(*_codes([(xids, cands.X), (heads, cands.A)]))]
        bad[xids] = True
    return bad


def _distinct_do_sigs(ast: Any, body: Sequence[Any]) -> tuple[Sig, ...]:
    """Signatures of which ``body`` can only hold on two distinct actions of one candidate:
    two ``do`` literals of that signature with variables at one argument position that a
    ``!=`` of the body tells apart (``do move_to(D, X), do move_to(D, Y), X != Y``): bound
    to one action, those arguments would be equal."""
    apart = {frozenset((x.left.name, x.right.name)) for x in body
             if isinstance(x, ast.Comparison) and x.op == "!="
             and isinstance(x.left, ast.Var) and isinstance(x.right, ast.Var)}
    dos = [x.atom for x in body if isinstance(x, ast.StatusLiteral) and x.op == "Do"]
    out = [_sig(a) for k, a in enumerate(dos) for b in dos[k + 1:]
           if _sig(a) == _sig(b) and any(
               isinstance(s, ast.Var) and isinstance(t, ast.Var)
               and frozenset((s.name, t.name)) in apart and s.name != t.name
               for s, t in zip(a.args, b.args))]
    return tuple(dict.fromkeys(out))


def _norm_reads(vp: VecProgram, n: Any) -> tuple[Sig, ...] | None:
    """What a norm's ground heads read (``VecEval.carried``): its body and, for a head the
    body leaves free, the domains of the actions it may range over."""
    sig = _sig(n.action)
    domains = [b for item in vp.ref.actions if _sig(item.head) == sig
               for b in (item.domain, item.requires)]
    return vp.reads(n.body, *domains)


def _norm_head_ids(vp: VecProgram, ev: VecEval, acts: _Actions, n: Any, dom_args: tuple
                   ) -> np.ndarray:
    T = ev.solve_shared(n.body)
    none = np.zeros(0, dtype=np.int64)
    if not T.n:
        return none
    if term_bound(vp.ast, n.action, set(T.cols)):
        return ev.value(n.action, T)
    R = acts.rel(_sig(n.action))
    if R is None:
        return none
    J = ev.literal(T, R, vp.patterns(dom_args, T.cols), False)
    return J.cols["__id"] if J.n else none


def which_cas(vp: VecProgram, facts: Mapping[str, Iterable[Sequence[Any]]],
              agents: Iterable[str] | None, candidates: Mapping[str, Iterable[Iterable[str]]] | None
              ) -> dict[str, list[list[str]]]:
    """``Program.which_cas`` on this backend: per agent, the candidate action sets that are CASs
    (default: the empty set and every single action of the agent's domain, in sorted order)."""
    return evaluation_which_cas(StateEvaluation(vp, facts), agents, candidates)


def evaluation_which_cas(se: StateEvaluation, agents: Iterable[str] | None,
                         candidates: Mapping[str, Iterable[Iterable[str]]] | None
                         ) -> dict[str, list[list[str]]]:
    """``which_cas`` read from an evaluated state."""
    vp, ev, acts = se.vp, se.ev, se.acts
    syms = vp.syms
    status = se.status()
    own: dict[int, list[int]] = defaultdict(list)
    for k in acts.domain:
        own[status._agent(k)].append(k)
    if candidates is None:
        wanted = list(agents) if agents is not None else sorted(syms.text(g) for g in own)
        groups = {g: [[]] + [[t] for t in sorted(syms.text(k) for k in own.get(syms.intern_raw(g), ()))]
                  for g in wanted}
    else:
        groups = {g: [sorted(set(c)) for c in sets] for g, sets in candidates.items()}
    xids: list[int] = []
    pairs: list[int] = []
    owner: list[tuple[str, int]] = []
    for g, sets in groups.items():
        gid = syms.intern_raw(g)
        if gid not in own:  # no action of it here: the clingo backend tells unknown from idle
            raise Unsupported(f"agent {g} has no action in this state")
        if gid in status.bottom:
            continue
        do0 = status.do_by_agent.get(gid, set())
        done = se.done_outside(gid)
        for k, x in enumerate(sets):
            ids = [syms.intern_raw(t) for t in x]
            if do0 <= set(ids) and all(a in acts.pre and a not in status.F and status._agent(a) == gid
                                       for a in ids):
                xids += [len(owner)] * (len(ids) + len(done))
                pairs += ids
                pairs += done
                owner.append((g, k))
    bad = _violated(vp, ev, _Candidates(syms, xids, pairs), len(owner)) \
        if pairs else np.zeros(len(owner), dtype=bool)
    passed: dict[str, set[int]] = defaultdict(set)
    for (g, k), broken in zip(owner, bad.tolist()):
        if not broken:
            passed[g].add(k)
    return {g: [x for k, x in enumerate(sets) if k in passed[g]] for g, sets in groups.items()}
