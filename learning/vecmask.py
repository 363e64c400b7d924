"""Vectorised fast masks: the CAS test of :mod:`learning.fastmask`, evaluated with numpy.

Same fragment, same semantics, same entry point (:func:`cas_entries`) as
:mod:`learning.fastmask`; the difference is the evaluator.  Symbols are interned to int64 ids
(integers stand for themselves, symbols and function terms get ids from ``BASE`` up), every
relation is an (n, arity) int64 array, and a rule body is evaluated a literal at a time on a
*binding table* (one int64 column per variable): positive literals are sort-merge joins,
negative literals anti-joins, comparisons and arithmetic column operations (params stay exact
rationals).  One evaluation per step serves all agents.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np

from .fastmask import FastProgram, Unsupported, next_literal, parse_value, term_bound

BASE = 1 << 40
Sig = tuple[str, int]


class Symbols:
    """Interning of symbols and function terms (persistent across steps: ids stay stable)."""

    def __init__(self) -> None:
        self.ids: dict[Any, int] = {}
        self.values: list[Any] = []
        self.parts: dict[int, tuple[str, tuple[int, ...]]] = {}
        self._comp: dict[tuple[str, int, int], tuple[np.ndarray, np.ndarray, int]] = {}
        self.row_ids: dict[tuple, int] = {}
        self.raw: dict[str, int] = {}

    def intern_raw(self, x: Any) -> int:
        """Id of a fact argument as the adapter gives it (int or clingo-term text)."""
        if isinstance(x, str):
            got = self.raw.get(x)
            if got is None:
                got = self.intern(parse_value(x))
                self.raw[x] = got
            return got
        if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
            return int(x)
        return self.intern(x)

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
            args = tuple(self.intern(x) for x in v[1:])
            got = self.ids.get(v)
            if got is not None:
                return got
            k = BASE + len(self.values)
            self.parts[k] = (v[0], args)
        else:
            k = BASE + len(self.values)
        self.ids[v] = k
        self.values.append(v)
        return k

    def value(self, k: int) -> Any:
        return int(k) if k < BASE else self.values[int(k) - BASE]

    def fmt(self, k: int) -> str:
        v = self.value(k)
        if isinstance(v, tuple):
            from .fastmask import fmt

            return fmt(v)
        return str(v)

    def component(self, ids: np.ndarray, name: str, arity: int, pos: int
                  ) -> tuple[np.ndarray, np.ndarray]:
        """For an id column: (valid mask: is ``name/arity`` term, the pos-th argument id)."""
        key = (name, arity, pos)
        ok, arg, done = self._comp.get(key, (np.zeros(0, bool), np.zeros(0, np.int64), 0))
        n = len(self.values)
        if done < n:
            ok = np.concatenate([ok, np.zeros(n - done, dtype=bool)])
            arg = np.concatenate([arg, np.zeros(n - done, dtype=np.int64)])
            for k in range(done, n):
                part = self.parts.get(BASE + k)
                if part is not None and part[0] == name and len(part[1]) == arity:
                    ok[k] = True
                    arg[k] = part[1][pos]
            self._comp[key] = (ok, arg, n)
        sym = ids >= BASE
        if not sym.any():
            return np.zeros(len(ids), dtype=bool), np.zeros(len(ids), dtype=np.int64)
        idx = np.where(sym, ids - BASE, 0)
        valid = sym & ok[idx]
        return valid, np.where(valid, arg[idx], 0)

    def intern_rows(self, name: str, cols: list[np.ndarray]) -> np.ndarray:
        """Ids of the function terms ``name(c1, ..., ck)`` for each row of the columns."""
        n = len(cols[0])
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        mat = np.stack(cols, axis=1)
        uniq, inv = np.unique(mat, axis=0, return_inverse=True)
        ids = np.empty(len(uniq), dtype=np.int64)
        cache = self.row_ids
        for r, row in enumerate(uniq.tolist()):
            key = (name, *row)
            got = cache.get(key)
            if got is None:
                got = self.intern((name, *(self.value(x) for x in row)))
                cache[key] = got
            ids[r] = got
        return ids[inv.reshape(-1)]


class Table:
    """A binding table: equal-length int64 columns, one per bound variable."""

    __slots__ = ("cols", "n")

    def __init__(self, cols: dict[str, np.ndarray] | None = None, n: int = 1) -> None:
        self.cols = cols or {}
        self.n = n

    def take(self, idx: np.ndarray) -> "Table":
        return Table({k: v[idx] for k, v in self.cols.items()}, len(idx))

    def mask(self, m: np.ndarray) -> "Table":
        return Table({k: v[m] for k, v in self.cols.items()}, int(m.sum()))


def _codes(pairs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Joint integer codes of multi-column keys on both sides."""
    if len(pairs) == 1:
        return pairs[0][0], pairs[0][1]
    n = len(pairs[0][0])
    m = len(pairs[0][1])
    a = np.zeros(n, dtype=np.int64)
    b = np.zeros(m, dtype=np.int64)
    for left, right in pairs:
        u, inv = np.unique(np.concatenate([left, right]), return_inverse=True)
        inv = inv.reshape(-1)
        a = a * len(u) + inv[:n]
        b = b * len(u) + inv[n:]
        if len(u) and a.size and a.max(initial=0) > (1 << 50):
            # re-compact to keep the mixed radix small
            uu, ii = np.unique(np.concatenate([a, b]), return_inverse=True)
            ii = ii.reshape(-1)
            a, b = ii[:n], ii[n:]
    return a, b


def _join(left_codes: np.ndarray, right_codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All index pairs (i, j) with left_codes[i] == right_codes[j]."""
    order = np.argsort(right_codes, kind="stable")
    rs = right_codes[order]
    lo = np.searchsorted(rs, left_codes, "left")
    hi = np.searchsorted(rs, left_codes, "right")
    counts = hi - lo
    total = int(counts.sum())
    li = np.repeat(np.arange(len(left_codes)), counts)
    if total == 0:
        return li, np.zeros(0, dtype=np.int64)
    starts = np.repeat(lo - (np.cumsum(counts) - counts), counts)
    rj = order[np.arange(total) + starts]
    return li, rj


class VecEval:
    """Vectorised body evaluation over interned relations."""

    def __init__(self, ast: Any, params: Mapping[str, Fraction], syms: Symbols) -> None:
        self.ast = ast
        self.params = dict(params)
        self.syms = syms
        self.rels: dict[Sig, np.ndarray] = {}

    def set_facts(self, facts: Mapping[str, Iterable[Sequence[Any]]]) -> None:
        self.rels = {}
        raw = self.syms.intern_raw
        by_arity: dict[Sig, list[Sequence[Any]]] = defaultdict(list)
        for pred, rows in facts.items():
            for row in rows:
                by_arity[(pred, len(row))].append(row)
        for sig, rows in by_arity.items():
            if sig[1] == 0:
                self.rels[sig] = np.zeros((1, 0), dtype=np.int64)
                continue
            cols = []
            for col in zip(*rows):
                arr = np.asarray(col)
                if arr.dtype.kind in "iu":
                    cols.append(arr.astype(np.int64))
                elif arr.dtype.kind == "U":
                    uniq, inv = np.unique(arr, return_inverse=True)
                    ids = np.array([raw(str(x)) for x in uniq], dtype=np.int64)
                    cols.append(ids[inv.reshape(-1)])
                else:
                    cols.append(np.array([raw(x) for x in col], dtype=np.int64))
            self.rels[sig] = np.stack(cols, axis=1)

    def rel(self, sig: Sig) -> np.ndarray:
        got = self.rels.get(sig)
        if got is None:
            return np.zeros((0, sig[1]), dtype=np.int64)
        return got

    def add(self, sig: Sig, rows: np.ndarray) -> bool:
        old = self.rel(sig)
        if len(rows) == 0:
            return False
        new = np.unique(np.concatenate([old, rows]), axis=0)
        changed = len(new) != len(old)
        self.rels[sig] = new
        return changed

    # ------------------------------------------------------------------ terms
    def bound(self, t: Any, names: set[str]) -> bool:
        return term_bound(self.ast, t, names)

    def const_id(self, t: Any) -> int | None:
        """The id of a ground term without arithmetic, else None."""
        a = self.ast
        if isinstance(t, a.Const):
            if t.name in self.params:
                v = self.params[t.name]
                return int(v) if v.denominator == 1 else None
            return self.syms.intern(t.name)
        if isinstance(t, a.Num):
            return int(t.value) if t.value.denominator == 1 else None
        if isinstance(t, a.Str):
            return self.syms.intern(t.value)
        return None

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
            return np.full(n, v.numerator, dtype=np.int64), v.denominator
        if isinstance(t, a.Neg):
            x, d = self.rational(t.operand, T)
            return -x, d
        if isinstance(t, a.BinOp):
            x, dx = self.rational(t.left, T)
            y, dy = self.rational(t.right, T)
            if t.op == "+":
                return x * dy + y * dx, dx * dy
            if t.op == "-":
                return x * dy - y * dx, dx * dy
            if t.op == "*":
                return x * y, dx * dy
            if dx != 1 or dy != 1:
                raise Unsupported("division involving fractional params")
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
        cid = self.const_id(t)
        if cid is not None:
            return np.full(T.n, cid, dtype=np.int64)
        if isinstance(t, (a.Func, a.Atom)):
            if not t.args:
                return np.full(T.n, self.syms.intern(t.name), dtype=np.int64)
            return self.syms.intern_rows(t.name, [self.value(x, T) for x in t.args])
        num, den = self.rational(t, T)
        if den != 1:
            if (num % den != 0).any():
                raise Unsupported("a fractional value where an integer is needed")
            num = num // den
        return num

    # --------------------------------------------------------------- patterns
    def pattern(self, t: Any, col: np.ndarray, names: set[str]
                ) -> tuple[np.ndarray, list[tuple[str, np.ndarray]], list[tuple[Any, np.ndarray]]]:
        """Match a term against an id column: (row mask, new var columns, bound-term keys)."""
        a = self.ast
        ok = np.ones(len(col), dtype=bool)
        new: list[tuple[str, np.ndarray]] = []
        keys: list[tuple[Any, np.ndarray]] = []
        if isinstance(t, a.Anon):
            return ok, new, keys
        if isinstance(t, a.Var) and t.name not in names:
            return ok, [(t.name, col)], keys
        if isinstance(t, (a.Func, a.Atom)) and t.args and not self.bound(t, names):
            for k, sub in enumerate(t.args):
                valid, comp = self.syms.component(col, t.name, len(t.args), k)
                ok &= valid
                m2, n2, k2 = self.pattern(sub, comp, names)
                ok &= m2
                new += n2
                keys += k2
            return ok, new, keys
        cid = self.const_id(t) if not isinstance(t, a.Var) else None
        if cid is not None:
            return col == cid, new, keys
        return ok, new, [(t, col)]

    # ------------------------------------------------------------------ bodies
    def solve(self, literals: Sequence[Any], T: Table | None = None, lookup: Any = None) -> Table:
        a = self.ast
        T = Table() if T is None else T
        todo = list(literals)
        while todo and T.n:
            names = set(T.cols)
            pick = next_literal(a, todo, names, self.bound, lookup)
            lit = todo.pop(pick)
            if isinstance(lit, a.Comparison):
                T = self._compare(lit, T, names)
            elif lookup is not None and lookup.handles(lit):
                T = lookup.apply(self, lit, T)
            else:
                T = self.literal(lit, self.rel((lit.atom.name, len(lit.atom.args))), T)
        return T

    def literal(self, lit: Any, R: np.ndarray, T: Table, negated: bool | None = None) -> Table:
        """Join (or anti-join) the table with relation rows ``R`` under the literal's args."""
        neg = lit.negated if negated is None else negated
        args = lit.atom.args
        names = set(T.cols)
        if len(R) == 0:
            return T if neg else T.take(np.zeros(0, dtype=np.int64))
        ok = np.ones(len(R), dtype=bool)
        newcols: dict[str, np.ndarray] = {}
        keys: list[tuple[Any, np.ndarray]] = []
        for k, t in enumerate(args):
            m, new, kk = self.pattern(t, R[:, k], names)
            ok &= m
            for name, col in new:
                if name in newcols:  # repeated new variable inside the literal
                    ok &= newcols[name] == col
                else:
                    newcols[name] = col
            keys += kk
        if not ok.all():
            R = R[ok]
            newcols = {k: v[ok] for k, v in newcols.items()}
            keys = [(t, col[ok]) for t, col in keys]
        if neg:
            if not keys:
                return T.take(np.zeros(0, dtype=np.int64)) if len(R) else T
            try:
                pairs = [(self.value(t, T), col) for t, col in keys]
            except _SymbolArith:
                raise Unsupported("arithmetic on symbols") from None
            tc, rc = _codes(pairs)
            return T.mask(~np.isin(tc, rc))
        if keys:
            try:
                pairs = [(self.value(t, T), col) for t, col in keys]
            except _SymbolArith:
                raise Unsupported("arithmetic on symbols") from None
            tc, rc = _codes(pairs)
            li, rj = _join(tc, rc)
        else:
            li = np.repeat(np.arange(T.n), len(R))
            rj = np.tile(np.arange(len(R)), T.n)
        out = T.take(li)
        for name, col in newcols.items():
            out.cols[name] = col[rj]
        return out

    def _compare(self, lit: Any, T: Table, names: set[str]) -> Table:
        lb, rb = self.bound(lit.left, names), self.bound(lit.right, names)
        if not (lb and rb):
            var, expr = (lit.left, lit.right) if rb else (lit.right, lit.left)
            out = Table(dict(T.cols), T.n)
            try:
                out.cols[var.name] = self.value(expr, T)
            except _SymbolArith:
                return T.take(np.zeros(0, dtype=np.int64))
            return out
        if lit.op in ("=", "!="):
            try:
                x, y = self.value(lit.left, T), self.value(lit.right, T)
                m = x == y
            except (Unsupported, _SymbolArith):
                (x, dx), (y, dy) = self.rational(lit.left, T), self.rational(lit.right, T)
                m = x * dy == y * dx
            return T.mask(m if lit.op == "=" else ~m)
        try:
            (x, dx), (y, dy) = self.rational(lit.left, T), self.rational(lit.right, T)
        except _SymbolArith:
            raise Unsupported("order comparison on symbols") from None
        lx, ry = x * dy, y * dx
        m = {"<": lx < ry, "<=": lx <= ry, ">": lx > ry, ">=": lx >= ry}[lit.op]
        return T.mask(m)


class _SymbolArith(Exception):
    pass


# ------------------------------------------------------------------------ program
class VecProgram:
    """Vectorised counterpart of :class:`learning.fastmask.FastProgram`."""

    def __init__(self, program: Any) -> None:
        self.ref = FastProgram(program)  # fragment checks and strata
        self.ast = self.ref.ast
        self.syms = Symbols()

    def _eval(self, facts: Mapping[str, Iterable[Sequence[Any]]]) -> VecEval:
        ev = VecEval(self.ast, self.ref.params, self.syms)
        ev.set_facts(facts)
        for stratum in self.ref._strata:
            heads = {(d.head.name, len(d.head.args)) for d in stratum}
            recursive = any(isinstance(lit, self.ast.StateLiteral) and
                            (lit.atom.name, len(lit.atom.args)) in heads
                            for d in stratum for lit in d.body)
            changed = True
            while changed:
                changed = False
                for d in stratum:
                    sig = (d.head.name, len(d.head.args))
                    T = ev.solve(d.body)
                    if T.n == 0:
                        continue
                    cols = [ev.value(x, T) for x in d.head.args]
                    rows = np.stack(cols, axis=1) if cols else np.zeros((T.n, 0), dtype=np.int64)
                    changed |= ev.add(sig, rows)
                changed &= recursive
        return ev


def cas_entries(vp: VecProgram, facts: Mapping[str, Iterable[Sequence[Any]]],
                agents: Sequence[str], singles: Mapping[str, Sequence[str]],
                ignore: Sequence[str] = ("execute_assigned_action",)
                ) -> dict[str, set[str] | None]:
    """As :func:`learning.fastmask.cas_entries`, vectorised."""
    ast, syms = vp.ast, vp.syms
    ev = vp._eval(facts)
    # --- actions: domain, preconditions, effects
    dom_rows: dict[Sig, list[np.ndarray]] = defaultdict(list)  # sig -> [ids, args...]
    domain: list[np.ndarray] = []
    pre: list[np.ndarray] = []
    add_parts: dict[Sig, list[np.ndarray]] = defaultdict(list)  # sig -> [(act, args...)]
    del_parts: dict[Sig, list[np.ndarray]] = defaultdict(list)
    for item in vp.ref.actions:
        head = item.head
        T = ev.solve(item.domain) if item.domain else Table()
        if T.n == 0:
            continue
        if not ev.bound(head, set(T.cols)):
            raise Unsupported(f"action {head.name}: head variables not bound by 'for'")
        ids = ev.value(head, T)
        T.cols["__act"] = ids
        domain.append(ids)
        sig = (head.name, len(head.args))
        dom_rows[sig].append(np.stack([ids] + [ev.value(x, T) for x in head.args], axis=1))
        P = ev.solve(item.requires, T) if item.requires else T
        pre_ids = np.unique(P.cols["__act"]) if P.n else np.zeros(0, dtype=np.int64)
        pre.append(pre_ids)
        if item.effects and len(pre_ids):
            start = T.mask(np.isin(T.cols["__act"], pre_ids))
            for g in item.effects:
                W = ev.solve(g.when, start) if g.when else start
                if W.n == 0:
                    continue
                acts = W.cols["__act"]
                for atoms, target in ((g.adds, add_parts), (g.deletes, del_parts)):
                    for atom in atoms:
                        asig = (atom.name, len(atom.args))
                        try:
                            cols = [ev.value(x, W) for x in atom.args]
                        except KeyError:
                            raise Unsupported(f"effect {atom.name}: unbound variable") from None
                        target[asig].append(np.stack([acts, *cols], axis=1))
    dom_ids = np.unique(np.concatenate(domain)) if domain else np.zeros(0, dtype=np.int64)
    pre_ids = np.unique(np.concatenate(pre)) if pre else np.zeros(0, dtype=np.int64)
    dom_rel = {sig: np.unique(np.concatenate(v), axis=0) for sig, v in dom_rows.items()}
    # --- norms -> status atoms
    status: dict[str, list[np.ndarray]] = {"F": [], "P": [], "O": [], "Do": []}
    bottom: set[int] = set()
    for n in vp.ref.norms:
        T = ev.solve(n.body)
        if T.n == 0:
            continue
        sig = (n.action.name, len(n.action.args))
        if ev.bound(n.action, set(T.cols)):
            ids = ev.value(n.action, T)
        elif sig in dom_rel:
            R = dom_rel[sig]
            fake = ast.StateLiteral(ast.Atom("__dom", (ast.Var("__id"), *n.action.args)))
            J = ev.literal(fake, R, T, negated=False)
            ids = J.cols["__id"] if J.n else np.zeros(0, dtype=np.int64)
        else:
            continue
        ids = np.unique(ids)
        inside = np.isin(ids, dom_ids)
        status[n.op].append(ids[inside])
        if n.op != "F":
            for k in ids[~inside].tolist():
                v = syms.value(k)
                bottom.add(syms.intern(v[1]) if isinstance(v, tuple) and len(v) > 1 else k)
    S = {op: (np.unique(np.concatenate(v)) if v else np.zeros(0, dtype=np.int64))
         for op, v in status.items()}
    S["Do"] = np.union1d(S["Do"], S["O"])
    S["P"] = np.union1d(np.union1d(S["P"], S["O"]), S["Do"])

    def agent_of(k: int) -> int:
        return syms.parts[int(k)][1][0]

    for k in np.concatenate([np.intersect1d(S["P"], S["F"]),
                             np.setdiff1d(S["P"], pre_ids)]).tolist():
        bottom.add(agent_of(k))
    F = set(S["F"].tolist())
    PRE = set(pre_ids.tolist())
    do_by_agent: dict[int, set[int]] = defaultdict(set)
    for k in S["Do"].tolist():
        do_by_agent[agent_of(k)].add(k)
    ignore_set = set(ignore)
    ign_by_agent: dict[int, list[int]] = defaultdict(list)
    for sig, R in dom_rel.items():
        if sig[0] in ignore_set:
            for k in R[:, 0].tolist():
                if k in PRE and k not in F:
                    ign_by_agent[agent_of(k)].append(k)
    # --- candidates
    cands: list[frozenset[int]] = []
    owner: list[tuple[str, str]] = []
    result: dict[str, set[str] | None] = {}
    for agent in agents:
        av = syms.intern(parse_value(agent))
        if av in bottom:
            result[agent] = None
            continue
        result[agent] = set()
        do0 = frozenset(do_by_agent.get(av, ()))
        extra = [e for e in ign_by_agent.get(av, ()) if e not in do0]
        wanted: list[tuple[str, int | None]] = [("", None)]
        for term in singles.get(agent, ()):
            wanted.append((term, syms.intern(parse_value(term))))
        for base in [do0] + [do0 | {e} for e in extra]:
            rest = {k for k in base if syms.parts[k][0] not in ignore_set}
            for term, act in wanted:
                if act is None:
                    if rest:
                        continue
                    x = base
                else:
                    if act not in PRE or act in F or act not in syms.parts \
                            or agent_of(act) != av or not rest <= {act}:
                        continue
                    x = base | {act}
                cands.append(x)
                owner.append((agent, term))
    add_eff = {sig: np.concatenate(v) for sig, v in add_parts.items()}
    del_eff = {sig: np.concatenate(v) for sig, v in del_parts.items()}
    bad = _violated(vp, ev, cands, add_eff, del_eff) if cands else set()
    for k, (agent, term) in enumerate(owner):
        if k not in bad and result[agent] is not None:
            result[agent].add(term)
    return result


def _violated(vp: VecProgram, ev: VecEval, cands: list[frozenset[int]],
              add_eff: Mapping[Sig, np.ndarray], del_eff: Mapping[Sig, np.ndarray]) -> set[int]:
    syms = vp.syms
    do_rows: dict[Sig, list[list[int]]] = defaultdict(list)
    members: set[tuple[int, int]] = set()
    pairs: list[tuple[int, int]] = []
    for xid, x in enumerate(cands):
        for act in x:
            name, args = syms.parts[act]
            do_rows[(name, len(args))].append([xid, *args])
            members.add((xid, act))
            pairs.append((xid, act))
    do_rel = {sig: np.array(rows, dtype=np.int64) for sig, rows in do_rows.items()}
    cand_acts = np.array(pairs, dtype=np.int64).reshape(len(pairs), 2)
    look = _VecLookup(vp, cands, do_rel, add_eff, del_eff, cand_acts)
    bad: set[int] = set()
    for c in vp.ref.constraints:
        T = ev.solve(c.body, Table(), lookup=look)
        if T.n == 0:
            continue
        xids = T.cols["__xid"]
        if c.head is None:
            bad |= set(xids.tolist())
        else:
            heads = ev.value(c.head, T)
            for x, h in zip(xids.tolist(), heads.tolist()):
                if (x, h) not in members:
                    bad.add(x)
    return bad


class _VecLookup:
    def __init__(self, vp: VecProgram, cands: list[frozenset[int]], do_rel: dict[Sig, np.ndarray],
                 add_eff: Mapping[Sig, np.ndarray], del_eff: Mapping[Sig, np.ndarray],
                 cand_acts: np.ndarray) -> None:
        self.vp, self.ast = vp, vp.ast
        self.cands = cands
        self.cand_acts = cand_acts
        self.do_rel = do_rel
        self.add_eff, self.del_eff = add_eff, del_eff
        self._conc: dict[Sig, tuple[np.ndarray, np.ndarray]] = {}

    def handles(self, lit: Any) -> bool:
        if isinstance(lit, self.ast.StatusLiteral):
            return True
        return isinstance(lit, self.ast.StateLiteral) and \
            (lit.atom.name, len(lit.atom.args)) in self.vp.ref.affected

    def ready(self, lit: Any, names: set[str]) -> bool:
        if isinstance(lit, self.ast.StatusLiteral):
            return True
        if self.handles(lit):
            return "__xid" in names and all(
                isinstance(x, self.ast.Anon) or _bound(self.ast, x, names)
                for x in lit.atom.args)
        return True

    def _effects(self, sig: Sig) -> tuple[np.ndarray, np.ndarray]:
        """(xid, args...) rows of atoms of ``sig`` that each candidate adds / deletes."""
        got = self._conc.get(sig)
        if got is None:
            out = []
            for eff in (self.add_eff, self.del_eff):
                rows = eff.get(sig)
                if rows is None or not len(rows) or not len(self.cand_acts):
                    out.append(np.zeros((0, sig[1] + 1), dtype=np.int64))
                    continue
                li, rj = _join(self.cand_acts[:, 1], rows[:, 0])
                out.append(np.concatenate([self.cand_acts[li, :1], rows[rj, 1:]], axis=1))
            got = (out[0], out[1])
            self._conc[sig] = got
        return got

    def apply(self, ev: VecEval, lit: Any, T: Table) -> Table:
        ast = self.ast
        if isinstance(lit, ast.StatusLiteral):
            sig = (lit.atom.name, len(lit.atom.args))
            R = self.do_rel.get(sig, np.zeros((0, sig[1] + 1), dtype=np.int64))
            fake = ast.StateLiteral(ast.Atom("__do", (ast.Var("__xid"), *lit.atom.args)))
            return ev.literal(fake, R, T, negated=False)
        # affected state literal in conc(X, S): every argument bound (ready() ensures it)
        sig = (lit.atom.name, len(lit.atom.args))
        adds, dels = self._effects(sig)
        xa = ast.StateLiteral(ast.Atom("__x", (ast.Var("__xid"), *lit.atom.args)))
        base = ast.StateLiteral(lit.atom)
        T2 = Table(dict(T.cols), T.n)
        T2.cols["__row"] = np.arange(T.n)
        in_s = np.zeros(T.n, dtype=bool)
        hit = ev.literal(base, ev.rel(sig), T2, negated=False)
        if hit.n:
            in_s[hit.cols["__row"]] = True
        deleted = np.zeros(T.n, dtype=bool)
        if len(dels):
            hd = ev.literal(xa, dels, T2, negated=False)
            if hd.n:
                deleted[hd.cols["__row"]] = True
        added = np.zeros(T.n, dtype=bool)
        if len(adds):
            ha = ev.literal(xa, adds, T2, negated=False)
            if ha.n:
                added[ha.cols["__row"]] = True
        present = (in_s & ~deleted) | added
        return T.mask(~present if lit.negated else present)


def _bound(ast: Any, t: Any, names: set[str]) -> bool:
    if isinstance(t, ast.Var):
        return t.name in names
    if isinstance(t, ast.Anon):
        return False
    if isinstance(t, (ast.Func, ast.Atom)):
        return all(_bound(ast, x, names) for x in t.args)
    if isinstance(t, ast.BinOp):
        return _bound(ast, t.left, names) and _bound(ast, t.right, names)
    return True
