"""The CAS test of the vectorised backend's fragment in plain Python: an oracle for tests.

The plain-Python evaluator that came with the fast mask path (learning/fastmask.py), kept as an
independent second reading of the same test: bottom-up evaluation with Python sets and dicts,
binding by binding, where ``engine.vectorised`` joins numpy columns.  It shares only the
fragment checks and strata (:class:`engine.vectorised.fragment.FastProgram`) and the literal
order (``next_literal``).  Tests compare ``cas_entries`` here with
``engine.vectorised.evaluator.cas_entries`` on random states.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from fractions import Fraction
from typing import Any

from engine.vectorised.fragment import (Binding, FastProgram, Sig, Unsupported, Value, next_literal,
                                        parse_value, term_bound)


def to_value(x: Any) -> Value:
    if isinstance(x, bool):
        return int(x)
    if isinstance(x, int):
        return x
    if isinstance(x, str):
        return parse_value(x)
    if isinstance(x, tuple):
        return x
    return str(x)


def _rank(v: Value) -> tuple:
    if isinstance(v, (int, Fraction)):
        return (0, v)
    if isinstance(v, str):
        return (2, v) if v.startswith('"') else (1, v)
    return (3, len(v) - 1, v[0], tuple(_rank(a) for a in v[1:]))


# ---------------------------------------------------------------------- evaluation
class _Eval:
    """Bottom-up evaluation of bodies over a set of relations."""

    def __init__(self, ast: Any, params: Mapping[str, Fraction]) -> None:
        self.ast = ast
        self.params = {k: (int(v) if v.denominator == 1 else v) for k, v in params.items()}
        self.rels: dict[Sig, set[tuple]] = defaultdict(set)
        self._index: dict[tuple[Sig, tuple[int, ...]], dict[tuple, list[tuple]]] = {}
        self.special: dict[Sig, Any] = {}  # sig -> callable(binding) -> iterable of tuples

    def reset(self, facts: Mapping[str, Iterable[Sequence[Any]]]) -> None:
        self.rels = defaultdict(set)
        self._index = {}
        for pred, rows in facts.items():
            for row in rows:
                tup = tuple(to_value(x) for x in row)
                self.rels[(pred, len(tup))].add(tup)

    def add_all(self, sig: Sig, tups: set[tuple]) -> bool:
        s = self.rels[sig]
        fresh = tups - s
        if not fresh:
            return False
        s |= fresh
        for key in [k for k in self._index if k[0] == sig]:
            del self._index[key]
        return True

    def index(self, sig: Sig, positions: tuple[int, ...]) -> dict[tuple, list[tuple]]:
        key = (sig, positions)
        idx = self._index.get(key)
        if idx is None:
            idx = defaultdict(list)
            for tup in self.rels.get(sig, ()):
                idx[tuple(tup[p] for p in positions)].append(tup)
            self._index[key] = idx
        return idx

    # -- terms
    def term(self, t: Any, b: Binding) -> Value:
        a = self.ast
        if type(t) is a.Var:
            return b[t.name]
        if isinstance(t, a.Const):
            return self.params.get(t.name, t.name)
        if isinstance(t, a.Num):
            v = t.value
            return int(v) if v.denominator == 1 else v
        if isinstance(t, a.Str):
            return t.value
        if isinstance(t, (a.Func, a.Atom)):
            if not t.args:
                return t.name
            return (t.name, *(self.term(x, b) for x in t.args))
        if isinstance(t, a.Neg):
            v = self.term(t.operand, b)
            if isinstance(v, str):
                return v[1:] if v.startswith("-") else "-" + v
            return -v
        if isinstance(t, a.BinOp):
            x, y = self.term(t.left, b), self.term(t.right, b)
            if not isinstance(x, (int, Fraction)) or not isinstance(y, (int, Fraction)):
                raise _NoValue
            if t.op == "+":
                r = x + y
            elif t.op == "-":
                r = x - y
            elif t.op == "*":
                r = x * y
            elif t.op == "/":
                if y == 0:
                    raise _NoValue
                r = Fraction(x) / y
                if isinstance(x, int) and isinstance(y, int):
                    r = int(r)  # truncation toward zero, like clingo
            else:  # "\" modulo
                if y == 0:
                    raise _NoValue
                r = int(Fraction(x) - int(Fraction(x) / y) * y)
            return int(r) if isinstance(r, Fraction) and r.denominator == 1 else r
        raise Unsupported(f"term {t!r}")

    def bound(self, t: Any, names: set[str]) -> bool:
        return term_bound(self.ast, t, names)

    def match(self, t: Any, v: Value, b: Binding) -> Binding | None:
        a = self.ast
        if isinstance(t, a.Var):
            if t.name in b:
                return b if b[t.name] == v else None
            nb = dict(b)
            nb[t.name] = v
            return nb
        if isinstance(t, a.Anon):
            return b
        if isinstance(t, (a.Func, a.Atom)) and not t.args:
            return b if v == t.name else None
        if isinstance(t, (a.Func, a.Atom)):
            if not isinstance(v, tuple) or v[0] != t.name or len(v) != len(t.args) + 1:
                return None
            for sub, val in zip(t.args, v[1:]):
                b = self.match(sub, val, b)
                if b is None:
                    return None
            return b
        try:
            return b if self.term(t, b) == v else None
        except (_NoValue, KeyError):
            return None

    def compare(self, op: str, x: Value, y: Value) -> bool:
        if op == "=":
            return x == y
        if op == "!=":
            return x != y
        if isinstance(x, (int, Fraction)) and isinstance(y, (int, Fraction)):
            rx, ry = x, y
        else:
            rx, ry = _rank(x), _rank(y)
        return {"<": rx < ry, "<=": rx <= ry, ">": rx > ry, ">=": rx >= ry}[op]

    # -- bodies
    def solve(self, literals: Sequence[Any], start: Iterable[Binding] = ({},),
              lookup: Any = None) -> list[Binding]:
        """All bindings satisfying ``literals`` (state literals, comparisons and, through
        ``lookup``, any literal kind the caller resolves), extending ``start``."""
        a = self.ast
        todo = list(literals)
        bindings = [dict(b) for b in start]
        if not bindings:
            return []
        names = set(bindings[0])
        while todo:
            pick = next_literal(a, todo, names, self.bound)
            lit = todo.pop(pick)
            bindings = self._apply(lit, bindings, names, lookup)
            if not bindings:
                return []
            names = set(bindings[0])
        return bindings

    def _apply(self, lit: Any, bindings: list[Binding], names: set[str], lookup: Any
               ) -> list[Binding]:
        a = self.ast
        out: list[Binding] = []
        if isinstance(lit, a.Comparison):
            lb, rb = self.bound(lit.left, names), self.bound(lit.right, names)
            for b in bindings:
                try:
                    if lb and rb:
                        if self.compare(lit.op, self.term(lit.left, b), self.term(lit.right, b)):
                            out.append(b)
                    elif rb:
                        nb = dict(b)
                        nb[lit.left.name] = self.term(lit.right, b)
                        out.append(nb)
                    else:
                        nb = dict(b)
                        nb[lit.right.name] = self.term(lit.left, b)
                        out.append(nb)
                except _NoValue:
                    pass
            return out
        if lookup is not None and lookup.handles(lit):
            return lookup.apply(self, lit, bindings)
        atom = lit.atom
        sig = (atom.name, len(atom.args))
        if lit.negated:
            for b in bindings:
                if not self._exists(sig, atom.args, b):
                    out.append(b)
            return out
        pos = tuple(k for k, x in enumerate(atom.args) if self.bound(x, names))
        idx = self.index(sig, pos)
        simple_key = all(isinstance(atom.args[k], a.Var) for k in pos)
        key_names = [atom.args[k].name for k in pos] if simple_key else []
        plan: list[tuple[int, int, Any]] = []  # (0 bind | 1 equal | 2 match, position, x)
        seen: set[str] = set()
        for k in range(len(atom.args)):
            if k in pos:
                continue
            x = atom.args[k]
            if isinstance(x, a.Anon):
                continue
            if isinstance(x, a.Var) and x.name not in names and x.name not in seen:
                plan.append((0, k, x.name))
                seen.add(x.name)
            elif isinstance(x, a.Var):
                plan.append((1, k, x.name))
            else:
                plan.append((2, k, x))
        get = idx.get
        for b in bindings:
            if simple_key:
                key = tuple([b[n] for n in key_names])
            else:
                try:
                    key = tuple(self.term(atom.args[k], b) for k in pos)
                except _NoValue:
                    continue
            for tup in get(key, ()):
                nb: Binding | None = dict(b)
                for kind, k, x in plan:
                    v = tup[k]
                    if kind == 0:
                        nb[x] = v
                    elif kind == 1:
                        if nb[x] != v:
                            nb = None
                            break
                    else:
                        nb = self.match(x, v, nb)
                        if nb is None:
                            break
                if nb is not None:
                    out.append(nb)
        return out

    def _exists(self, sig: Sig, args: Sequence[Any], b: Binding) -> bool:
        a = self.ast
        pos = tuple(k for k, x in enumerate(args) if not isinstance(x, a.Anon))
        try:
            key = tuple(self.term(args[k], b) for k in pos)
        except _NoValue:
            return False
        if len(pos) == len(args):
            return key in self.rels.get(sig, ())
        return bool(self.index(sig, pos).get(key))


class _NoValue(Exception):
    """Arithmetic on a non-number (the rule instance does not exist)."""


def evaluate(fp: FastProgram, facts: Mapping[str, Iterable[Sequence[Any]]]) -> "_State":
    """Domains, preconditions and the LSS of every agent in one state (strata bottom-up)."""
    ev = _Eval(fp.ast, fp.params)
    ev.reset(facts)
    for stratum in fp._strata:
        changed = True
        while changed:
            changed = False
            for d in stratum:
                sig = (d.head.name, len(d.head.args))
                new = set()
                for b in ev.solve(d.body):
                    try:
                        new.add(tuple(ev.term(x, b) for x in d.head.args))
                    except (_NoValue, KeyError):
                        continue
                changed |= ev.add_all(sig, new)
    st = _State(fp, ev)
    return st


class _State:
    """Domains, preconditions and LSS of every agent in one state."""

    def __init__(self, fp: FastProgram, ev: _Eval) -> None:
        self.fp, self.ev = fp, ev
        self.domain: set[tuple] = set()
        self.pre: set[tuple] = set()
        for item in fp.actions:
            head = item.head
            doms = ev.solve(item.domain) if item.domain else [{}]
            for b in doms:
                try:
                    b["__act"] = ev.term(head, b)
                except (_NoValue, KeyError):
                    raise Unsupported(f"action {head.name}: head variables not bound by 'for'")
                self.domain.add(b["__act"])
            if item.requires:
                ok = {b["__act"] for b in ev.solve(item.requires, doms)} if doms else set()
            else:
                ok = {b["__act"] for b in doms}
            self.pre |= ok
        self.by_agent: dict[Value, list[tuple]] = defaultdict(list)
        self.by_sig: dict[tuple, list[tuple]] = defaultdict(list)
        for act in sorted(self.domain, key=_rank):
            self.by_agent[act[1]].append(act)
            self.by_sig[(act[0], len(act) - 1)].append(act)
            self.by_sig[(act[0], len(act) - 1, act[1])].append(act)
        # norms -> status atoms per agent
        self.status: dict[str, set[tuple]] = {"F": set(), "P": set(), "O": set(), "Do": set()}
        self.bottom: set[Value] = set()
        names = {(a.head.name, len(a.head.args)) for a in fp.actions}
        for n in fp.norms:
            sig = (n.action.name, len(n.action.args))
            for b in ev.solve(n.body):
                acts: list[tuple] = []
                if all(ev.bound(x, set(b)) for x in n.action.args):
                    try:
                        acts = [ev.term(n.action, b)]
                    except _NoValue:
                        continue
                elif sig in names:
                    first = n.action.args[0] if n.action.args else None
                    pool = self.by_sig.get(sig, [])
                    if first is not None and ev.bound(first, set(b)):
                        try:
                            pool = self.by_sig.get((*sig, ev.term(first, b)), [])
                        except _NoValue:
                            pool = []
                    acts = [x for x in pool if ev.match(n.action, x, b) is not None]
                for act in acts:
                    if act in self.domain:
                        self.status[n.op].add(act)
                    elif n.op != "F":
                        agent = act[1] if isinstance(act, tuple) and len(act) > 1 else act
                        self.bottom.add(agent)
        s = self.status
        s["Do"] |= s["O"]
        s["P"] |= s["O"] | s["Do"]
        for act in s["P"]:
            if act in s["F"] or act not in self.pre:
                self.bottom.add(act[1])

    # -- action constraints over candidate CASs (all agents at once)
    def violated(self, candidates: Sequence[frozenset]) -> set[int]:
        """Indices of the candidate CASs that break an action constraint."""
        ev = self.ev
        look = _DoLookup(self, candidates)
        bad: set[int] = set()
        for c in self.fp.constraints:
            for b in ev.solve(c.body, [{}], lookup=look):
                xid = b["__xid"]
                if xid in bad:
                    continue
                if c.head is None:
                    bad.add(xid)
                else:
                    try:
                        h = ev.term(c.head, b)
                    except (_NoValue, KeyError):
                        raise Unsupported(f"constraint {c.name}: head not bound by the body")
                    if h not in candidates[xid]:
                        bad.add(xid)
        return bad


class _DoLookup:
    """Resolves ``do`` literals against the candidate CASs (binding ``__xid``, the candidate
    index); the constraint's state literals are read in the current state by :class:`_Eval`."""

    def __init__(self, st: _State, candidates: Sequence[frozenset]) -> None:
        self.ast = st.fp.ast
        self.by_name: dict[tuple[str, int], list[tuple[int, tuple]]] = defaultdict(list)
        self.by_xid: dict[tuple[int, str, int], list[tuple]] = defaultdict(list)
        for xid, x in enumerate(candidates):
            for act in x:
                self.by_name[(act[0], len(act) - 1)].append((xid, act))
                self.by_xid[(xid, act[0], len(act) - 1)].append(act)

    def handles(self, lit: Any) -> bool:
        return isinstance(lit, self.ast.StatusLiteral)

    def apply(self, ev: _Eval, lit: Any, bindings: list[Binding]) -> list[Binding]:
        atom = lit.atom
        key = (atom.name, len(atom.args))
        out: list[Binding] = []
        for b in bindings:
            if "__xid" in b:
                pairs = [(b["__xid"], act) for act in self.by_xid.get((b["__xid"], *key), ())]
            else:
                pairs = self.by_name.get(key, [])
            for xid, act in pairs:
                nb = ev.match(atom, act, b)
                if nb is not None:
                    if "__xid" not in nb:
                        nb = dict(nb)
                        nb["__xid"] = xid
                    out.append(nb)
        return out


# ------------------------------------------------------------------------- masks
def cas_entries(fp: FastProgram, facts: Mapping[str, Iterable[Sequence[Any]]],
                agents: Sequence[str], singles: Mapping[str, Sequence[str]],
                ignore: Sequence[str] = ()) -> dict[str, set[str] | None]:
    """For each agent, the CASs (``""`` = empty / no-op-free CAS, else one action
    term from ``singles[agent]``) that are Do-projections of a feasible status set, ignoring
    the actions named in ``ignore``; ``None`` when the agent has no feasible status set."""
    st = evaluate(fp, facts)
    s = st.status
    cands: list[frozenset] = []
    owner: list[tuple[str, str]] = []
    result: dict[str, set[str] | None] = {}
    for agent in agents:
        av = to_value(agent)
        own = st.by_agent.get(av, [])
        if av in st.bottom:
            result[agent] = None
            continue
        do0 = frozenset(a for a in s["Do"] if a[1] == av)
        # the LSS's own Do-set must satisfy the denial constraints
        extra = [a for a in own if a[0] in ignore and a in st.pre and a not in s["F"]
                 and a not in do0]
        base_options = [do0] + [do0 | {e} for e in extra]
        wanted = {"": None}
        for term in singles.get(agent, ()):
            wanted[term] = parse_value(term)
        for base in base_options:
            rest = {a for a in base if a[0] not in ignore}
            for term, act in wanted.items():
                if act is None:
                    if rest:
                        continue
                    x = base
                else:
                    if act not in st.pre or act in s["F"] or act[1] != av:
                        continue
                    if not rest <= {act}:
                        continue
                    x = base | {act}
                cands.append(frozenset(x))
                owner.append((agent, term))
        result[agent] = set()
    # the LSS itself must not violate a denial constraint: Do(LSS) is candidate's subset,
    # and denials are monotone in X, so a violated Do(LSS) makes every candidate fail
    bad = st.violated(cands) if cands else set()
    for k, (agent, term) in enumerate(owner):
        if k not in bad and result[agent] is not None:
            result[agent].add(term)
    return result
