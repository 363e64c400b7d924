"""The vectorised backend's fragment (:class:`FastProgram`: its checks and the strata of its
``define`` rules), term values, and the literal order shared by every evaluator of it.

For rule sets in the stratified fragment with no status atoms in rule bodies, the least status
set of every agent follows from one bottom-up evaluation of the rules over the state facts, and
a concurrent action set ``X`` is the Do-projection of a feasible status set iff
(docs/semantics.md, "A CAS test that needs no enumeration")::

    LSS is not bottom, Do(LSS) <= X, every a in X has Pre(a) and F a not in LSS,
    X satisfies every action constraint, and conc(X, S) satisfies the invariants.

The state literals of an action constraint are read in the current state S, also on predicates
that effects change (Definition 4.1, condition 7; the clingo backend does the same): only
invariants (condition 8) are read in ``conc(X, S)``, and rule sets with invariants are refused,
so effects are never evaluated.  Rule sets outside the fragment (status literals in bodies,
invariants, recursion through negation, constraints over several agents) raise
:class:`engine.OutsideFragment`, and callers keep the clingo backend.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable, Sequence
from functools import lru_cache
from typing import Any

import clingo

from engine.diagnostics import OutsideFragment
from engine.facts import NAME, RESERVED_NAMES, is_constant, string_symbol
from engine.language import ast

Value = Any  # int | Fraction | str | tuple (function term: (name, *args))
Binding = dict[str, Value]
Sig = tuple[str, int]

Unsupported = OutsideFragment  # the name the evaluator raises


# --------------------------------------------------------------------------- values
def _from_symbol(sym: clingo.Symbol) -> Value:
    if sym.type == clingo.SymbolType.Number:
        return sym.number
    if sym.type == clingo.SymbolType.String:
        return str(sym)  # clingo's quoting: a string's quotes and backslashes escaped
    if not sym.name:  # a tuple: its text is not the function form fmt writes
        raise Unsupported(f"the tuple {sym} is outside the vectorised fragment")
    if not sym.arguments:
        return sym.name if sym.positive else "-" + sym.name
    return (sym.name, *(_from_symbol(a) for a in sym.arguments))


# A flat term such as ``move(a1,4,7)``: constants and integers as arguments.  Callers
# produce such terms anew at every state, and the facts grammar costs ~20 us a term; anything
# else (nesting, strings, spaces, a name the grammar refuses) is read as the clingo backend
# reads it (engine.facts.string_symbol), so that both backends see one state.
_ATOM = rf"(?:{NAME}|0|-?[1-9][0-9]*)"
_INTEGER = re.compile(r"-?(?:0|[1-9][0-9]*)")
_FLAT_TERM = re.compile(rf"({NAME})\(({_ATOM}(?:,{_ATOM})*)\)")


@lru_cache(maxsize=1 << 16)
def parse_value(text: str) -> Value:
    if _INTEGER.fullmatch(text):  # "4" is the number, as in clingo
        return int(text)
    if is_constant(text):
        return text
    flat = _FLAT_TERM.fullmatch(text)
    if flat is not None:
        args = flat.group(2).split(",")
        if flat.group(1) not in RESERVED_NAMES and not RESERVED_NAMES.intersection(args):
            return (flat.group(1), *(int(a) if a[0] in "-0123456789" else a for a in args))
    return _from_symbol(string_symbol(text))


def fmt(v: Value) -> str:
    if isinstance(v, tuple):
        return f"{v[0]}({','.join(fmt(a) for a in v[1:])})"
    return str(v)


# --------------------------------------------------------------------- the compiler
def _status_free(ast: Any, literals: Iterable[Any]) -> bool:
    return not any(isinstance(x, ast.StatusLiteral) for x in literals)


class FastProgram:
    """The fast CAS test for one loaded :class:`engine.Program`."""

    def __init__(self, program: Any) -> None:
        self.ast = ast
        nf = program.normfile
        self.params = dict(program.params)
        self.defines = nf.of_type(ast.Define)
        self.actions = nf.of_type(ast.Action)
        self.norms = nf.of_type(ast.Norm)
        self.constraints = nf.of_type(ast.Constraint)
        if nf.of_type(ast.Invariant):
            raise Unsupported("invariants (conc checks) are not compiled")
        for item in self.defines:
            if not _status_free(ast, item.body):
                raise Unsupported(f"status literal in define {item.head.name}")
        for item in self.norms:
            if not _status_free(ast, item.body):
                raise Unsupported(f"status literal in the body of norm {item.name}")
        for item in self.actions:
            if not item.head.args:
                raise Unsupported("action without an agent")
            for lit in (*item.domain, *item.requires):
                if isinstance(lit, ast.StatusLiteral):
                    raise Unsupported("status literal in an action declaration")
        for c in self.constraints:
            dos = [x for x in c.body if isinstance(x, ast.StatusLiteral)]
            if any(x.op != "Do" for x in dos) or not dos:
                raise Unsupported(f"constraint {c.name}: only do literals are compiled")
            def key(atom: Any) -> Any:
                if not atom.args:
                    return None
                t = atom.args[0]
                return (type(t).__name__, getattr(t, "name", None), getattr(t, "value", None))

            agents = {key(x.atom) for x in dos}
            if c.head is not None:
                agents.add(key(c.head))
            if len(agents) != 1 or None in agents:
                raise Unsupported(f"constraint {c.name} speaks about several agents")
        self._strata = self._stratify()

    # -- defines, stratified
    def _stratify(self) -> list[list[Any]]:
        ast = self.ast
        heads: dict[Sig, list[Any]] = defaultdict(list)
        for d in self.defines:
            heads[(d.head.name, len(d.head.args))].append(d)
        deps: dict[Sig, set[tuple[Sig, bool]]] = {s: set() for s in heads}
        for s, items in heads.items():
            for d in items:
                for lit in d.body:
                    if isinstance(lit, ast.StateLiteral):
                        t = (lit.atom.name, len(lit.atom.args))
                        if t in heads:
                            deps[s].add((t, lit.negated))
        # Tarjan SCCs, emitted in dependency order
        index: dict[Sig, int] = {}
        low: dict[Sig, int] = {}
        stack: list[Sig] = []
        on: set[Sig] = set()
        order: list[list[Sig]] = []
        counter = [0]

        def visit(v: Sig) -> None:
            index[v] = low[v] = counter[0]
            counter[0] += 1
            stack.append(v)
            on.add(v)
            for w, _neg in deps[v]:
                if w not in index:
                    visit(w)
                    low[v] = min(low[v], low[w])
                elif w in on:
                    low[v] = min(low[v], index[w])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                order.append(comp)

        for v in sorted(heads):
            if v not in index:
                visit(v)
        strata = []
        for comp in order:
            cs = set(comp)
            for v in comp:
                if any(neg and w in cs for w, neg in deps[v]):
                    raise Unsupported("recursion through negation in define rules")
            strata.append([d for v in comp for d in heads[v]])
        return strata

    # -- one state
def next_literal(a: Any, todo: Sequence[Any], names: set[str], bound: Any) -> int:
    """Index of the body literal to evaluate next (shared by the plain and vectorised paths):
    a comparison or negation whose variables are bound, or an assignment ``X = expr``, first;
    else the positive literal with the most bound arguments."""
    for k, lit in enumerate(todo):
        if isinstance(lit, a.Comparison):
            lb, rb = bound(lit.left, names), bound(lit.right, names)
            if (lb and rb) or (lit.op == "=" and ((isinstance(lit.left, a.Var) and rb)
                                                  or (isinstance(lit.right, a.Var) and lb))):
                return k
        elif isinstance(lit, a.StateLiteral) and lit.negated:
            if all(bound(x, names) or isinstance(x, a.Anon) for x in lit.atom.args):
                return k
    best, best_score = None, -1
    for k, lit in enumerate(todo):
        if isinstance(lit, a.Comparison) or (isinstance(lit, a.StateLiteral) and lit.negated):
            continue
        score = sum(1 for x in lit.atom.args if bound(x, names))
        if score > best_score:
            best, best_score = k, score
    if best is None:
        raise Unsupported("a body literal can never be evaluated (unsafe variables)")
    return best


def term_bound(a: Any, t: Any, names: set[str]) -> bool:
    """Whether every variable of term ``t`` is among ``names`` (``_`` never is); shared by the
    plain and vectorised paths."""
    if isinstance(t, a.Var):
        return t.name in names
    if isinstance(t, a.Anon):
        return False
    if isinstance(t, (a.Func, a.Atom)):
        return all(term_bound(a, x, names) for x in t.args)
    if isinstance(t, a.BinOp):
        return term_bound(a, t.left, names) and term_bound(a, t.right, names)
    if isinstance(t, a.Neg):
        return term_bound(a, t.operand, names)
    return True
