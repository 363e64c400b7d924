"""A session: one program asked ``which_cas`` on a sequence of states (an RL episode), with
less grounding per state than a fresh request.

``Program.session()`` hands one out; ``session.which_cas(state, agents, candidates)`` answers
exactly what ``Program.which_cas(state, agents, candidates)`` answers (tests/test_session.py checks it on random programs
and state sequences, and on GUARDIAN episodes). What the session keeps from one state to the next:

- the program (meta-encoding and compiled rules) parsed once into clingo's syntax tree, with what
  each statement reads and derives, handed to each state's control by a ``ProgramBuilder``: no
  text is parsed per state;
- which statements to ground, per set of predicates that have atoms (``_Pruning``: an episode
  meets few such sets). Only the rules that the answer reads (without a ground-rule bound), and
  of them none that cannot fire: a body atom of a predicate that neither the state nor a live
  rule gives, or ``not a`` for a 0-ary ``a`` that is a fact. clingo sets up every non-ground rule
  of every control (tens of microseconds per rule, even with nothing to match), so a rule it
  never sees is time saved: a GUARDIAN step grounds ~107 of 142 statements;
- the clingo symbol of every state row met before (``_StateAtoms``): an RL step hands most of
  the previous rows again, and making a symbol costs more than adding it. A row is reused only
  with equal arguments of the same types; new rows are validated as a fresh request validates;
- the atoms of derived predicates (the rule file's ``define``s, the compiler's plain rules) whose
  inputs are the same as in the previous state: those atoms become facts and their rules are not
  grounded again. Inputs are followed through chains of derived predicates; a predicate whose
  rules read any engine atom, or one the state itself gives, is always grounded afresh. (It
  does not fire on GUARDIAN episodes: the utility facts follow the drones.)
Nothing is shown (``#show.``): the answer is read off the grounder's atoms, and a shown atom
costs the grounder its text in clasp's output table. Nothing is solved either: an observer with
no callbacks replaces clasp as the receiver of the ground program, which clasp would otherwise
build for nothing.

What a session hands clingo is the program specialised to the request, each step exact for the
answer (``which_cas`` reads only the candidates and their violations) and each tried against
fresh requests in tests/test_session.py:

- a constraint rule that no single-action candidate can fire is not grounded
  (``_SingleCandidates``: two Do-atoms of one candidate, AC1's "one target", or the Do-atom of
  an action that no live domain rule makes, the follow-the-HQ constraints without an order);
- without a ground-rule bound (the bound counts what a fresh request grounds):
  - an exact comparison (the compiler's ``#count`` aggregate around clingo's 32-bit arithmetic)
    becomes the plain comparison when the state's integer columns decide its guards
    (``_Comparisons``);
  - the norms' rule instances are unfolded into the least status set's atoms, a prohibition's
    only for actions whose precondition holds (``_unfolded``: the answer reads no other);
  - atoms of state predicates that no statement reads are not added;
  - when the request names its agents and asks for single actions, an action's precondition
    is joined into its domain rules (``_PreconditionsInDomain``): the answer reads ``_act(G, A)``
    only beside ``_pre(A)``, so a drone's four fire cells that are not its own get no atom.

On a 64-BLUE GUARDIAN episode's first state the first four take a step from 5,957 atoms to 5,119
and from 57 rules to 46, and the three exact comparisons no longer cost an aggregate each:
grounding ~8 ms -> ~4; the join takes another ~0.4 ms of ~3.2 (docs/benchmarks.md, "The clingo
mask path").

Why each state still gets a control of its own, not one ground program for the sequence with
``#program step(k)`` parts: clingo sets up the rules of a part again at every ``ground`` call (a
part of 92 three-literal rules grounded again with nothing to match: 2.1-2.6 ms per call, as
much as a fresh control's 2.0 ms), so a step part would pay the same setup and the same joins,
and the ground program would grow. A part grounded once for the episode helps only rules whose
inputs never change, and on a GUARDIAN step almost every rule reads positions or move targets.
Plain externals over every possible fact were rejected too: clingo grounds a rule once over the
atoms known at that time, so every fact a later state may hold (every drone at every cell, its
ranges and move targets) would have to be an external up front, hundreds of thousands of them.

States must be mappings (the hot path); any other state form, a program with status literals in
rule bodies (answered by search) or a clingo without its cffi layer gets ``Program.which_cas``.
"""


from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from operator import itemgetter
from typing import TYPE_CHECKING, Any, Iterable, Iterator, Mapping

import clingo
import clingo.ast

from engine import limits as limits_module
from engine import solver
from engine.facts import is_constant
from engine.limits import Budget, Limits
from engine.vocabulary import is_reserved

if TYPE_CHECKING:  # pragma: no cover
    from engine.program import Program

Signature = tuple[str, int]
PARTS = ("lss", "cand")


UNKNOWN: Signature = ("?", -1)  # an atom whose predicate cannot be told (a pool, a negated term)


@dataclass(frozen=True)
class _Statement:
    node: Any  # a clingo.ast statement
    head: Signature | None  # the signature this plain rule derives (None: any other statement)
    derives: frozenset[Signature] = frozenset()  # what it may derive (a rule's head atoms; a
    # non-rule's atoms, e.g. an #external's): UNKNOWN among them turns the pruning off
    needs: frozenset[Signature] = frozenset()  # its plain positive body atoms: dead while one has none
    blocked_by: frozenset[Signature] = frozenset()  # its `not a` 0-ary atoms: dead while one is a fact
    fact_if: frozenset[Signature] | None = None  # a 0-ary head made a fact once each of these
    # has an atom (a body of `p(_, ..., _)` literals only: `_some_want :- _want(_).`)
    reads: frozenset[Signature] = frozenset()  # every atom its body (and head conditions) reads


class _BodyAtoms(clingo.ast.Transformer):
    """The signatures of the atoms a statement reads (aggregates and conditions included);
    ``("?", -1)`` for an atom whose predicate cannot be told (a pool, a negated term)."""

    def __init__(self) -> None:
        self.found: set[Signature] = set()

    def visit_SymbolicAtom(self, node: Any) -> Any:  # noqa: N802 - clingo's visitor naming
        symbol = node.symbol
        # p(a;b) reads as a pool of p(a) and p(b)
        for term in symbol.arguments if symbol.ast_type == clingo.ast.ASTType.Pool else [symbol]:
            if term.ast_type == clingo.ast.ASTType.Function and not term.external:
                self.found.add((term.name, len(term.arguments)))
            else:
                self.found.add(UNKNOWN)
        return node


def _atoms_read(nodes: Iterable[Any]) -> set[Signature]:
    visitor = _BodyAtoms()
    for node in nodes:
        visitor.visit(node)
    return visitor.found


def _plain_head(node: Any) -> Signature | None:
    """The signature of a rule's head when it is one positive atom (a derived predicate)."""
    if node.ast_type != clingo.ast.ASTType.Rule:
        return None
    head = node.head
    if head.ast_type != clingo.ast.ASTType.Literal or head.sign != clingo.ast.Sign.NoSign \
            or head.atom.ast_type != clingo.ast.ASTType.SymbolicAtom:
        return None
    symbol = head.atom.symbol
    if symbol.ast_type != clingo.ast.ASTType.Function or symbol.external:
        return None
    return symbol.name, len(symbol.arguments)


def _plain_atom(literal: Any) -> tuple[Any, Signature] | None:
    """(sign, signature) of a body literal that is one plain atom ``p(...)`` or ``not p(...)``."""
    if literal.ast_type != clingo.ast.ASTType.Literal or literal.atom.ast_type != clingo.ast.ASTType.SymbolicAtom:
        return None
    symbol = literal.atom.symbol
    if symbol.ast_type != clingo.ast.ASTType.Function or symbol.external:
        return None
    return literal.sign, (symbol.name, len(symbol.arguments))


def _statement(node: Any, head: Signature | None) -> _Statement:
    """A statement with what the pruning needs to know of it (see ``_Pruning``)."""
    if node.ast_type != clingo.ast.ASTType.Rule:
        return _Statement(node, head, frozenset(_atoms_read([node])))
    needs, blocked, all_anonymous = set(), set(), True
    for literal in node.body:
        plain = _plain_atom(literal)
        if plain is None:
            all_anonymous = False
            continue
        sign, signature = plain
        if sign == clingo.ast.Sign.NoSign:
            needs.add(signature)
            arguments = literal.atom.symbol.arguments
            all_anonymous &= all(a.ast_type == clingo.ast.ASTType.Variable and a.name == "_" for a in arguments)
        else:
            all_anonymous = False
            if sign == clingo.ast.Sign.Negation and signature[1] == 0:
                blocked.add(signature)
    fact_if = frozenset(needs) if all_anonymous and head is not None and head[1] == 0 else None
    derives = frozenset({head} if head else _atoms_read([node.head]))
    return _Statement(node, head, derives, frozenset(needs), frozenset(blocked), fact_if,
                      frozenset(_atoms_read(node.body) | (_atoms_read([node.head]) - derives)))


# What a which_cas answer reads off the grounder (engine.program._cas_answer: solver.cas_candidates
# and solver.groups_of), and what the request's own text reads (`_single(G) :- _solving(G).`,
# engine.program._candidate_facts); a rule that none of them depends on (the explanations'
# _why, the effects' helpers, integrity constraints) is never grounded by a session.
ANSWER: frozenset[Signature] = frozenset({("_cand", 2), ("_cbad", 2), ("_grp", 1), ("_solving", 1)})


def _relevant(statements: list[_Statement]) -> list[bool]:
    """Per statement: not a rule, or a rule that the answer depends on (through any body atom:
    positive, negative, in an aggregate or a condition)."""
    keep = [s.node.ast_type != clingo.ast.ASTType.Rule for s in statements]
    needed = set(ANSWER)
    grew = True
    while grew:
        grew = False
        for i, s in enumerate(statements):
            if not keep[i] and s.derives & needed:
                keep[i] = grew = True
                needed |= s.reads
    if UNKNOWN in needed:  # an atom whose predicate cannot be told: keep every rule
        return [True] * len(statements)
    return keep


class _Pruning:
    """The statements worth grounding for a state. Without a bound on ground rules, only those
    the answer depends on (``_relevant``). And of them none that cannot fire: a rule with a
    plain positive body atom of a predicate that can have no atom (the state gives none and
    every rule deriving it is itself dead), or with ``not a`` for a 0-ary ``a`` that is a fact
    (given, or derived from atoms that are); each rule costs clingo tens of microseconds to set
    up even then. On a GUARDIAN step that is about a quarter of the rules: no
    ``done``/``permitted``/... facts, no explicit candidates, often no HQ order, and
    ``not _some_want`` once agents are named.
    Decided per set of non-empty signatures and kept (an episode meets few)."""

    def __init__(self, statements: list[_Statement], answer_only: bool) -> None:
        # answer_only: with a bound on ground rules, the rules the answer does not read are
        # grounded (and counted) as a fresh request grounds them
        relevant = _relevant(statements) if answer_only else [True] * len(statements)
        self._statements = [s for s, keep in zip(statements, relevant) if keep]
        self._pruned: dict[tuple[frozenset[Signature], ...], list[Any]] = {}
        self._off = any(UNKNOWN in s.derives for s in statements)

    def live(self, facts: frozenset[Signature], possible: frozenset[Signature],
             taken: frozenset[Signature]) -> list[Any]:
        """The statements to ground, in order: ``facts`` have an atom for sure, ``possible`` may
        have one (derived by the request's own text), ``taken`` are given as facts instead of
        their rules."""
        key = (facts, possible, taken)
        got = self._pruned.get(key)
        if got is None:
            got = self._pruned[key] = self._compute(facts, possible, taken)
            if len(self._pruned) > 256:  # a state with a changing vocabulary: do not grow
                self._pruned.clear()
        return got

    def _compute(self, facts: frozenset[Signature], possible: frozenset[Signature],
                 taken: frozenset[Signature]) -> list[Any]:
        candidates = [s for s in self._statements if s.head is None or s.head not in taken]
        if self._off:
            return [s.node for s in candidates]
        true = set(facts)
        grew = True
        while grew:  # 0-ary atoms derived from atoms that exist for sure are facts too
            grew = False
            for s in candidates:
                if s.fact_if is not None and s.head not in true and s.fact_if <= true:
                    true.add(s.head)
                    grew = True
        reachable = set(facts) | possible | taken
        live = [False] * len(candidates)
        grew = True
        while grew:  # the least set closed under "every needed predicate can have an atom"
            grew = False
            for i, s in enumerate(candidates):
                if not live[i] and s.needs <= reachable and not (s.blocked_by & true):
                    live[i] = grew = True
                    reachable |= s.derives
        return [s.node for s, keep in zip(candidates, live) if keep]


# ----------------------------------------------------------------- comparisons decided on the state

Interval = tuple[int, int]
_OPS = clingo.ast.ComparisonOperator


@dataclass(frozen=True)
class _Test:
    """A comparison ``left op right`` in an element of a body ``#count{...} >= 1``, each side a
    variable or an integer: decided for a whole state when the variable's values are known."""
    where: tuple[int, int, int]  # (body literal, element, condition literal) in the rule
    op: Any
    left: str | int  # a variable's name or an integer
    right: str | int


def _integer(term: Any) -> int | None:
    """The value of an integer constant term (``5``, ``-5``), else None."""
    if term.ast_type == clingo.ast.ASTType.SymbolicTerm and term.symbol.type == clingo.SymbolType.Number:
        return term.symbol.number
    if term.ast_type == clingo.ast.ASTType.UnaryOperation \
            and term.operator_type == clingo.ast.UnaryOperator.Minus:
        inner = _integer(term.argument)
        return None if inner is None else -inner
    return None


def _side(term: Any) -> str | int | None:
    if term.ast_type == clingo.ast.ASTType.Variable and term.name != "_":
        return term.name
    return _integer(term)


def _at_least_one(literal: Any) -> bool:
    """Whether a body literal is ``#count{...} >= 1`` (true iff some element's condition holds)."""
    if literal.ast_type != clingo.ast.ASTType.Literal or literal.sign != clingo.ast.Sign.NoSign:
        return False
    agg = literal.atom
    if agg.ast_type != clingo.ast.ASTType.BodyAggregate or agg.function != clingo.ast.AggregateFunction.Count \
            or agg.right_guard is not None or agg.left_guard is None:
        return False
    guard = agg.left_guard  # clingo writes `#count{...} >= 1` as `1 <= #count{...}`
    return guard.comparison == _OPS.LessEqual and _integer(guard.term) == 1


def _tests(node: Any) -> list[_Test]:
    """The comparisons of a rule that a state's integer ranges may decide."""
    found = []
    for i, literal in enumerate(node.body):
        if not _at_least_one(literal):
            continue
        for j, element in enumerate(literal.atom.elements):
            for k, condition in enumerate(element.condition):
                if condition.ast_type != clingo.ast.ASTType.Literal or condition.sign != clingo.ast.Sign.NoSign \
                        or condition.atom.ast_type != clingo.ast.ASTType.Comparison \
                        or len(condition.atom.guards) != 1:
                    continue
                left, right = _side(condition.atom.term), _side(condition.atom.guards[0].term)
                if left is not None and right is not None and (isinstance(left, str) or isinstance(right, str)):
                    found.append(_Test((i, j, k), condition.atom.guards[0].comparison, left, right))
    return found


def _columns(node: Any, state_only: frozenset[Signature]) -> dict[str, list[tuple[Signature, int]]]:
    """Per variable, the columns of state-only predicates that a positive body atom binds it to
    (a variable's values lie in each of those columns)."""
    out: dict[str, list[tuple[Signature, int]]] = {}
    for literal in node.body:
        plain = _plain_atom(literal)
        if plain is None or plain[0] != clingo.ast.Sign.NoSign or plain[1] not in state_only:
            continue
        for column, argument in enumerate(literal.atom.symbol.arguments):
            if argument.ast_type == clingo.ast.ASTType.Variable and argument.name != "_":
                out.setdefault(argument.name, []).append((plain[1], column))
    return out


def _decide(op: Any, left: Interval, right: Interval) -> bool | None:
    """``l op r`` for every l in ``left`` and r in ``right``: True, False, or None (it depends)."""
    (a, b), (c, d) = left, right
    if op == _OPS.GreaterThan:
        op, (a, b), (c, d) = _OPS.LessThan, (c, d), (a, b)
    elif op == _OPS.GreaterEqual:
        op, (a, b), (c, d) = _OPS.LessEqual, (c, d), (a, b)
    if op == _OPS.LessThan:
        return True if b < c else False if a >= d else None
    if op == _OPS.LessEqual:
        return True if b <= c else False if a > d else None
    equal = True if a == b == c == d else False if b < c or d < a else None
    if op == _OPS.Equal or equal is None:
        return equal
    return not equal  # NotEqual


def _specialised(node: Any, tests: list[_Test], decisions: tuple[bool | None, ...]) -> Any | None:
    """The rule with its decided comparisons applied: a false one drops its element, a true one
    leaves its condition; an aggregate with no element left drops the rule (None), one with an
    element of no condition left is true (dropped from the body), one whose only element is
    comparisons becomes them."""
    decided = {t.where: d for t, d in zip(tests, decisions) if d is not None}
    body = []
    for i, literal in enumerate(node.body):
        if not any(w[0] == i for w in decided):
            body.append(literal)
            continue
        elements = []
        for j, element in enumerate(literal.atom.elements):
            kept = [c for k, c in enumerate(element.condition) if decided.get((i, j, k)) is not True]
            if all(decided.get((i, j, k)) is not False for k in range(len(element.condition))):
                elements.append(element.update(condition=kept))
        if not elements:
            return None
        if any(not e.condition for e in elements):
            continue
        if len(elements) == 1 and all(c.atom.ast_type == clingo.ast.ASTType.Comparison for c in elements[0].condition):
            body.extend(elements[0].condition)
        else:
            body.append(literal.update(atom=literal.atom.update(elements=elements)))
    return node.update(body=body)


class _Comparisons:
    """Exact comparisons decided on the state: the compiler writes a comparison that clingo's
    32-bit arithmetic could get wrong (``W >= lambda * V``) as a body aggregate, ``#count{1:
    V, W within a bound, 10*W >= 11*V; 1: V beyond it, @exact(V, W) = 1; ...} >= 1``, which costs
    clingo several times the plain comparison to set up and to ground (a third of a GUARDIAN
    step's grounding). When every value of a column of a state-only predicate is a Python int,
    the range of the column decides the guards (``-B <= V`` true, ``V > B`` false) and the
    aggregate becomes ``10*W >= 11*V``. Any other column (a str, a float, a bool, a
    predicate some rule derives) decides nothing and the aggregate stays as written."""

    def __init__(self, statements: list[_Statement]) -> None:
        derived = {s for st in statements for s in st.derives}
        self._off = UNKNOWN in derived
        state_only = frozenset(s for st in statements for s in st.reads
                               if s not in derived and s != UNKNOWN and not is_reserved(s[0]))
        self._rules: dict[int, tuple[Any, list[_Test], dict[str, list[tuple[Signature, int]]]]] = {}
        for st in statements:
            if st.node.ast_type != clingo.ast.ASTType.Rule:
                continue
            tests = _tests(st.node)
            if tests:
                variables = {side for t in tests for side in (t.left, t.right) if isinstance(side, str)}
                columns = {v: c for v, c in _columns(st.node, state_only).items() if v in variables}
                self._rules[id(st.node)] = (st.node, tests, columns)
        self._needed = sorted({c for _, _, columns in self._rules.values() for cs in columns.values() for c in cs})
        self._cache: dict[tuple[int, tuple], tuple[list[Any], list[Any]]] = {}
        self._decided: dict[tuple, tuple[bool | None, ...]] = {}  # per tuple of column ranges

    def apply(self, statements: list[Any], state: Mapping) -> list[Any]:
        """``statements`` with the comparisons this state decides applied."""
        if self._off or not self._rules:
            return statements
        ranges = tuple(_range(state.get(column[0][0]), column) for column in self._needed)
        decisions = self._decided.get(ranges)
        if decisions is None:
            if len(self._decided) > 4096:
                self._decided.clear()
            decisions = self._decided[ranges] = tuple(self._decisions(dict(zip(self._needed, ranges))))
        key = (id(statements), decisions)
        got = self._cache.get(key)
        if got is None or got[0] is not statements:
            if len(self._cache) > 256:
                self._cache.clear()
            got = self._cache[key] = (statements, self._rewrite(statements, decisions))
        return got[1]

    def _decisions(self, ranges: dict[tuple[Signature, int], Interval | None]) -> Iterable[bool | None]:
        for _, tests, columns in self._rules.values():
            for test in tests:
                sides = [_interval(side, columns, ranges) for side in (test.left, test.right)]
                yield None if None in sides else _decide(test.op, sides[0], sides[1])

    def _rewrite(self, statements: list[Any], decisions: tuple[bool | None, ...]) -> list[Any]:
        by_rule, start = {}, 0
        for key, (_, tests, _) in self._rules.items():
            by_rule[key] = decisions[start:start + len(tests)]
            start += len(tests)
        out = []
        for node in statements:
            entry = self._rules.get(id(node))
            if entry is None:
                out.append(node)
                continue
            rewritten = _specialised(node, entry[1], by_rule[id(node)])
            if rewritten is not None:
                out.append(rewritten)
        return out


def _interval(side: str | int, columns: dict[str, list[tuple[Signature, int]]],
              ranges: dict[tuple[Signature, int], Interval | None]) -> Interval | None:
    if isinstance(side, int):
        return side, side
    bounds = [ranges[c] for c in columns.get(side, ()) if ranges[c] is not None]
    if not bounds:
        return None
    return max(lo for lo, _ in bounds), min(hi for _, hi in bounds)


def _range(rows: Any, column: tuple[Signature, int]) -> Interval | None:
    """(min, max) of a state column when every row is a tuple or list of the column's arity
    and every value of the column a Python int; else None."""
    (_, arity), k = column
    if type(rows) is not list or not rows or not set(map(type, rows)) <= _ROWS \
            or set(map(len, rows)) != {arity}:
        return None
    values = list(map(itemgetter(k), rows))
    if set(map(type, values)) != _INT:  # bool, float, str, numpy ints: decided by clingo
        return None
    return min(values), max(values)


_ROWS, _INT = {tuple, list}, {int}


# ----------------------------------------------------------------- one action per candidate

# The meta-encoding's rules that make a candidate's Do-atoms when the request asks for single
# actions (no explicit candidates, no done/1 atoms): candidate K of a group is the action K.
_KV_OF_CANDIDATE = "_kv(do,G,_K,A) :- _cand_do(G,_K,A)."
_SINGLE_CANDIDATE = "_cand_do(G,A,A) :- _cand(G,A); _act(G,A)."
_ANY = ("any",)
_INERT = (clingo.ast.ASTType.Program, clingo.ast.ASTType.Comment, clingo.ast.ASTType.Defined,
          clingo.ast.ASTType.ShowSignature)


def _shape(term: Any, fresh: Iterator[str]) -> tuple:
    """A term for unification: ("v", name), ("f", name, arguments) or ("c", text); anything
    else (arithmetic, a pool, an external function) a fresh variable, which unifies with all."""
    kind = term.ast_type
    if kind == clingo.ast.ASTType.Variable:
        return ("v", next(fresh) if term.name == "_" else term.name)
    if kind == clingo.ast.ASTType.SymbolicTerm:
        return _symbol_shape(term.symbol)
    if kind == clingo.ast.ASTType.Function and not term.external:
        return ("f", term.name, tuple(_shape(a, fresh) for a in term.arguments))
    return ("v", next(fresh))


def _symbol_shape(symbol: clingo.Symbol) -> tuple:
    if symbol.type == clingo.SymbolType.Function:
        name = ("-" if symbol.negative else "") + symbol.name
        return ("f", name, tuple(_symbol_shape(a) for a in symbol.arguments))
    return ("c", str(symbol))


def _walk(term: tuple, bound: dict[str, tuple]) -> tuple:
    while term[0] == "v" and term[1] in bound:
        term = bound[term[1]]
    return term


def _unify(a: tuple, b: tuple, bound: dict[str, tuple]) -> bool:
    """Unify two shapes, extending ``bound``; False only when they clash (a different function
    or constant): a binding of a variable to a term holding it is let through (as unifiable)."""
    a, b = _walk(a, bound), _walk(b, bound)
    if a == b:
        return True
    if a[0] == "v":
        bound[a[1]] = b
        return True
    if b[0] == "v":
        bound[b[1]] = a
        return True
    if a[0] != b[0] or a[0] == "c" or a[1] != b[1] or len(a[2]) != len(b[2]):
        return False
    return all(_unify(x, y, bound) for x, y in zip(a[2], b[2]))


def _resolved(term: tuple, bound: dict[str, tuple], depth: int = 0) -> tuple:
    term = _walk(term, bound)
    if term[0] != "f" or depth > 50:  # a cyclic binding (let through above) stops here
        return term
    return ("f", term[1], tuple(_resolved(a, bound, depth + 1) for a in term[2]))


def _functor(term: tuple) -> tuple:
    return _ANY if term[0] == "v" else ("f", term[1], len(term[2])) if term[0] == "f" else term


@dataclass(frozen=True)
class _CandidateUse:
    """What the single-candidate pruning needs to know of a statement, worked out once."""
    role: str  # "kv" / "cand_do": the single-action rule making _kv / _cand_do; "act": a rule
    # making _act; "other": any other maker of the three; "": none of them
    action: tuple | None = None  # "act": the functor of the action it makes
    clash: bool = False  # its Do-atoms _kv(do, G, K, A) cannot all have K = A
    needs: frozenset[tuple] = frozenset()  # the functors of the actions of those Do-atoms


def _candidate_use(statement: _Statement) -> _CandidateUse:
    node, fresh = statement.node, (f"_fresh{i}" for i in itertools.count())
    makers = {("_kv", 4), ("_cand_do", 3), ("_act", 2)}
    head = statement.head
    if head == ("_kv", 4) or head == ("_cand_do", 3):
        single = str(node) == (_KV_OF_CANDIDATE if head == ("_kv", 4) else _SINGLE_CANDIDATE)
        return _CandidateUse("kv" if head == ("_kv", 4) else "cand_do") if single else _CandidateUse("other")
    if head == ("_act", 2):
        arguments = node.head.atom.symbol.arguments
        return _CandidateUse("act", _functor(_shape(arguments[1], fresh)))
    if head is None and node.ast_type not in _INERT and (UNKNOWN in statement.derives or statement.derives & makers):
        return _CandidateUse("other")
    if node.ast_type != clingo.ast.ASTType.Rule:
        return _CandidateUse("")
    clash, needs = _do_atoms(node, fresh)
    return _CandidateUse("", None, clash, needs)


class _SingleCandidates:
    """Rules of action constraints that cannot fire when every candidate is one action. With
    single actions asked for (no explicit candidates) and no done/1 atoms, the only Do-atoms of
    candidate K are ``_kv(do, G, K, K)``: a rule reading two of them for one K, with
    ``E1 != E2`` between their actions (AC1's "at most one target"), or one of an action that
    no domain rule can make (a follow-the-HQ constraint with no assigned action), is dead. A
    GUARDIAN step: 5-11 of ~105 rules; clingo sets up each rule it is handed. Each statement
    is analysed once (clingo's syntax tree is slow to walk); a state's statements are looked up."""

    def __init__(self, statements: list[_Statement]) -> None:
        self._use = {id(s.node): _candidate_use(s) for s in statements}  # the nodes live as long
        self._cache: dict[int, tuple[list[Any], list[Any]]] = {}

    def apply(self, statements: list[Any]) -> list[Any]:
        """``statements`` (the session's own nodes) less the rules no single action can fire."""
        got = self._cache.get(id(statements))
        if got is None or got[0] is not statements:
            if len(self._cache) > 256:
                self._cache.clear()
            got = self._cache[id(statements)] = (statements, self._live(statements))
        return got[1]

    def _live(self, statements: list[Any]) -> list[Any]:
        uses = [self._use[id(n)] for n in statements]
        roles = [u.role for u in uses]
        if "other" in roles or roles.count("kv") != 1 or roles.count("cand_do") != 1:
            return statements
        actions = {u.action for u in uses if u.role == "act"}
        if _ANY in actions:
            return [n for n, u in zip(statements, uses) if not u.clash]
        return [n for n, u in zip(statements, uses) if not (u.clash or u.needs - actions)]


def _do_atoms(node: Any, fresh: Iterator[str]) -> tuple[bool, frozenset[tuple]]:
    """Of a rule's positive Do-atoms ``_kv(do, G, K, A)`` read as ``K = A``: whether they clash
    (a different function, or a ``X != Y`` made ``X = Y``), and the functors of their actions
    (a variable's: none needed)."""
    bound: dict[str, tuple] = {}
    actions = []
    for literal in node.body:
        plain = _plain_atom(literal)
        if plain is None or plain[0] != clingo.ast.Sign.NoSign or plain[1] != ("_kv", 4):
            continue
        _, _, candidate, action = (_shape(a, fresh) for a in literal.atom.symbol.arguments)
        if not _unify(candidate, action, bound):
            return True, frozenset()
        actions.append(action)
    if not actions:
        return False, frozenset()
    for literal in node.body:
        if literal.ast_type == clingo.ast.ASTType.Literal and literal.sign == clingo.ast.Sign.NoSign \
                and literal.atom.ast_type == clingo.ast.ASTType.Comparison and len(literal.atom.guards) == 1 \
                and literal.atom.guards[0].comparison == _OPS.NotEqual:
            left = _resolved(_shape(literal.atom.term, fresh), bound)
            right = _resolved(_shape(literal.atom.guards[0].term, fresh), bound)
            if left == right:
                return True, frozenset()
    functors = {_functor(_resolved(a, bound)) for a in actions}
    return False, frozenset(functors - {_ANY})


# ----------------------------------------------------------------- rule instances, unfolded

_FIRE_TO_LSS = "_lss(O,G,A) :- _fire(_,G,O,A,_)."
# Every statement that reads _lss/3 or _fire/5 when the answer alone is read (the _why rules of
# explanations are not), as the meta-encoding writes them: each reads _lss(f, G, A) only beside
# _pre(A), or where _lss(p, G, A) without _pre(A) is a bottom anyway (nopre).
_LSS_READERS = frozenset({
    _FIRE_TO_LSS,
    "_lss(p,G,A) :- _lss(o,G,A).",
    "_lss(do,G,A) :- _lss(o,G,A).",
    "_lss(p,G,A) :- _lss(do,G,A).",
    "_lss_bot(G,clash(A)) :- _lss(p,G,A); _lss(f,G,A).",
    "_lss_bot(G,nopre(A)) :- _lss(p,G,A); not _pre(A).",
    "_cand(G,A) :- _single(G); _act(G,A); _pre(A); not _lss(f,G,A); not _cbot(G).",
    "_xbad(G,K) :- _xcand_do(G,K,A); _lss(f,G,A).",
    "_xbad(G,K) :- _xcand_do(G,K,A); not _pre(A).",
    "_cbad(G,K) :- _lss(do,G,A); _cand(G,K); not _cand_do(G,K,A).",
})


def _unfolded(statements: list[_Statement]) -> list[_Statement]:
    """The rule instances ``_fire(R, G, O, A, V) :- B.`` written as ``_lss(O, G, A) :- B.``
    (their only reader copies them so), and a prohibition's as ``_lss(f, G, A) :- _pre(A), B.``:
    the answer reads ``_lss(f, G, A)`` only for an action with a precondition that holds
    (``_LSS_READERS``; a permitted action without one is a bottom whether or not it is also
    forbidden). GUARDIAN's norm 1 forbids firing at any of the five cells around each drone,
    and a drone can fire only at its own: 4 of 5 of those instances are never grounded.
    Left as they are unless every statement the answer reads that reads _lss or _fire is one
    of ``_LSS_READERS``."""
    relevant = [s for s, keep in zip(statements, _relevant(statements)) if keep]
    readers = {str(s.node) for s in relevant if {("_lss", 3), ("_fire", 5), UNKNOWN} & s.reads}
    if not readers <= _LSS_READERS or _FIRE_TO_LSS not in readers:
        return statements
    out = []
    for s in statements:
        if s.head == ("_fire", 5):
            s = _statement(_lss_rule(s.node), ("_lss", 3))
        elif str(s.node) == _FIRE_TO_LSS:
            continue
        out.append(s)
    return out


def _lss_rule(node: Any) -> Any:
    """``_fire(R, G, O, A, V) :- B.`` as ``_lss(O, G, A) :- B.``, with ``_pre(A)`` for O = f."""
    symbol = node.head.atom.symbol
    _, group, operator, action, _ = symbol.arguments
    body = list(node.body)
    if operator.ast_type == clingo.ast.ASTType.SymbolicTerm and str(operator.symbol) == "f":
        pre = clingo.ast.Function(node.location, "_pre", [action], 0)
        # first: clingo joins in the order written, and the actions with a precondition are few
        body.insert(0, clingo.ast.Literal(node.location, clingo.ast.Sign.NoSign, clingo.ast.SymbolicAtom(pre)))
    head = symbol.update(name="_lss", arguments=[operator, group, action])
    return node.update(head=node.head.update(atom=node.head.atom.update(symbol=head)), body=body)


# ----------------------------------------------------------------- preconditions in the domain

# The meta-encoding's readers of _act/2 that read _act(G, A) only beside _pre(A) (directly, or
# through _cand(G, A), which requires it), and the group rule, which the answer reads only when
# no agent is named (``solver.groups_of``).
_GROUP_RULE = "_grp(G) :- _act(G,_)."
_ACT_BESIDE_PRE = frozenset({
    "_cand(G,A) :- _single(G); _act(G,A); _pre(A); not _lss(f,G,A); not _cbot(G).",
    "_cand_do(G,A,A) :- _cand(G,A); _act(G,A).",
})


class _PreconditionsInDomain:
    """An action's precondition joined into its domain rules, for a request that names its
    agents and asks for single actions: ``_act(D, fire_at_cell(D, I, J)) :- blue(D);
    fire_cell_option(D, I, J); _want(D).`` gets ``position(D, I, J); has_payload(D)`` (what
    ``_pre(fire_at_cell(D, I, J))`` requires), so that the four of a drone's five fire cells
    that are not its own get no _act atom (a seventh of a 64-BLUE step's grounding). Exact for
    the answer: ``_pre`` is the same set (its rule reads ``_act(_, A)`` and the precondition,
    and every _act atom dropped fails the precondition), and every other live reader of _act
    reads ``_act(G, A)`` only beside ``_pre(A)`` (``_ACT_BESIDE_PRE``, or a rule with the same
    term in a positive ``_pre`` literal), except ``_grp(G) :- _act(G,_).``, which the answer
    does not read when agents are named. Done per action for which the domain rules' and the
    one precondition rule's action terms are distinct variables, the precondition is plain
    literals and comparisons over predicates that no engine atom reaches (so that nothing
    becomes recursive), and nothing else derives _act; any other live reader of _act (an
    explicit candidate's ``not _act(G, A)``, a done/1 atom's) or a reader of _grp: left as is."""

    def __init__(self, statements: list[_Statement]) -> None:
        closed = _closed_signatures(statements)
        self._reader: dict[int, str] = {}  # node id -> "act" (a domain rule), "pre", "ok", "group", "other"
        self._domain: dict[int, tuple] = {}  # node id of a domain rule -> its action's functor
        self._pre: dict[tuple, list[tuple[Any, Any]]] = {}  # functor -> (its rule, the precondition literals)
        for st in statements:
            self._reader[id(st.node)] = self._role(st, closed)
        self._cache: dict[int, tuple[list[Any], list[Any]]] = {}
        # per domain rule, its rule joined with its action's one precondition rule (several: a
        # disjunction, left as is), made once (clingo's syntax tree is slow to walk), and that rule
        self._joined: dict[int, tuple[Any, Any]] = {}
        for st in statements:
            functor = self._domain.get(id(st.node))
            rules = self._pre.get(functor[:2], []) if functor is not None else []
            if len(rules) == 1 and rules[0][1]:
                rule, literals = rules[0]
                self._joined[id(st.node)] = (_joined(st.node, functor[2], rule, literals), rule)

    def _reading_role(self, st: _Statement, closed: frozenset[Signature]) -> str:
        node = st.node
        reads_act = ("_act", 2) in st.reads or UNKNOWN in st.reads
        if st.head == ("_act", 2):
            functor = _variables_term(node.head.atom.symbol.arguments[1])
            if functor is None or reads_act:
                return "other"
            self._domain[id(node)] = functor
            return "act"
        if ("_act", 2) in st.derives or UNKNOWN in st.derives:
            return "other"
        if str(node) == _GROUP_RULE:
            return "group"
        if ("_grp", 1) in st.reads:
            return "other"
        if not reads_act:
            return "ok"
        if str(node) in _ACT_BESIDE_PRE or _act_beside_pre(node):
            return "ok"
        if st.head == ("_pre", 1):  # reads the _act atoms of its own action only
            precondition = _precondition(node, closed)
            if precondition is not None:
                self._pre.setdefault(precondition[0][:2], []).append((node, precondition[1]))
                return "pre"
        return "other"

    def _role(self, st: _Statement, closed: frozenset[Signature]) -> str:
        role = self._reading_role(st, closed)
        # any other maker of _pre atoms would let _pre(A) hold where the precondition does not
        if role != "pre" and (("_pre", 1) in st.derives or UNKNOWN in st.derives):
            return "other"
        return role

    def apply(self, statements: list[Any]) -> list[Any]:
        """``statements`` (the session's own nodes) with the preconditions joined in."""
        got = self._cache.get(id(statements))
        if got is None or got[0] is not statements:
            if len(self._cache) > 256:
                self._cache.clear()
            got = self._cache[id(statements)] = (statements, self._join(statements))
        return got[1]

    def _join(self, statements: list[Any]) -> list[Any]:
        if any(self._reader.get(id(n), "other") == "other" for n in statements):
            return statements
        live = {id(n) for n in statements}
        out = []
        for node in statements:
            joined = self._joined.get(id(node))
            out.append(joined[0] if joined is not None and id(joined[1]) in live else node)
        return out


def _variables_term(term: Any) -> tuple[str, int, list[str]] | None:
    """(name, arity, variable names) of a term ``f(X1, ..., Xn)`` of distinct named variables."""
    if term.ast_type != clingo.ast.ASTType.Function or term.external or not term.arguments:
        return None
    names = [a.name if a.ast_type == clingo.ast.ASTType.Variable else "_" for a in term.arguments]
    if "_" in names or len(set(names)) != len(names):
        return None
    return term.name, len(names), names


def _act_beside_pre(node: Any) -> bool:
    """Whether every _act atom of a rule is a positive ``_act(_, T)`` (plain, not in an
    aggregate or condition) with a positive ``_pre(T)`` of the same term beside it."""
    pres, acts = set(), []
    for literal in node.body:
        plain = _plain_atom(literal)
        if plain is None:
            if ("_act", 2) in _atoms_read([literal]) or UNKNOWN in _atoms_read([literal]):
                return False
            continue
        sign, signature = plain
        arguments = literal.atom.symbol.arguments
        if signature == ("_pre", 1) and sign == clingo.ast.Sign.NoSign:
            pres.add(str(arguments[0]))
        elif signature == ("_act", 2):
            if sign != clingo.ast.Sign.NoSign:
                return False
            acts.append(str(arguments[1]))
    return bool(acts) and all(a in pres for a in acts) and ("_act", 2) not in _atoms_read([node.head])


def _precondition(node: Any, closed: frozenset[Signature]) -> tuple[tuple, list[Any]] | None:
    """Of ``_pre(f(X1..Xn)) :- _act(_, f(X1..Xn)); B.``: ((f, n, variables), B), when B is plain
    literals and comparisons over closed predicates (maybe none); else None."""
    term = _variables_term(node.head.atom.symbol.arguments[0])
    if term is None:
        return None
    act, rest = 0, []
    for literal in node.body:
        plain = _plain_atom(literal)
        if plain is not None and plain[1] == ("_act", 2):
            group, action = literal.atom.symbol.arguments
            if plain[0] != clingo.ast.Sign.NoSign or str(action) != str(node.head.atom.symbol.arguments[0]) \
                    or group.ast_type != clingo.ast.ASTType.Variable or group.name != "_":
                return None
            act += 1
        elif plain is not None and plain[1] in closed:
            rest.append(literal)
        elif literal.ast_type == clingo.ast.ASTType.Literal and literal.sign == clingo.ast.Sign.NoSign \
                and literal.atom.ast_type == clingo.ast.ASTType.Comparison:
            rest.append(literal)
        else:
            return None
    return (term, rest) if act == 1 else None


def _closed_signatures(statements: list[_Statement]) -> frozenset[Signature]:
    """The predicates that no engine atom reaches: not reserved, and derived (if at all) only
    by rules that read closed predicates."""
    derived: dict[Signature, list[_Statement]] = {}
    for st in statements:
        for signature in st.derives:
            derived.setdefault(signature, []).append(st)
    signatures = {s for st in statements for s in st.reads | st.derives}
    closed = {s for s in signatures if s != UNKNOWN and not is_reserved(s[0])}
    while True:
        drop = {s for s in closed if any(st.node.ast_type != clingo.ast.ASTType.Rule or not st.reads <= closed
                                         for st in derived.get(s, ()))}
        if not drop:
            return frozenset(closed)
        closed -= drop


class _Renamed(clingo.ast.Transformer):
    def __init__(self, names: dict[str, str]) -> None:
        self.names = names

    def visit_Variable(self, node: Any) -> Any:  # noqa: N802 - clingo's visitor naming
        return node.update(name=self.names[node.name]) if node.name in self.names else node


def _joined(domain: Any, variables: list[str], rule: Any, literals: list[Any]) -> Any:
    """The domain rule with the precondition's literals added, their variables renamed: the
    action's to the domain rule's, the others to names the domain rule does not use."""
    (_, _, own) = _variables_term(rule.head.atom.symbol.arguments[0])
    taken = _variable_names([domain])
    names = dict(zip(own, variables))
    for name in sorted(_variable_names(literals) - set(own) - {"_"}):
        fresh, k = f"_Pre{name}", 0
        while fresh in taken:
            k += 1
            fresh = f"_Pre{k}{name}"
        names[name] = fresh
        taken.add(fresh)
    renamed = _Renamed(names)
    return domain.update(body=list(domain.body) + [renamed.visit(literal) for literal in literals])


class _Variables(clingo.ast.Transformer):
    def __init__(self) -> None:
        self.found: set[str] = set()

    def visit_Variable(self, node: Any) -> Any:  # noqa: N802 - clingo's visitor naming
        self.found.add(node.name)
        return node


def _variable_names(nodes: Iterable[Any]) -> set[str]:
    visitor = _Variables()
    for node in nodes:
        visitor.visit(node)
    return visitor.found


class Session:
    """``which_cas`` over a sequence of states; see the module docstring."""

    def __init__(self, program: "Program", limits: Limits | None = None) -> None:
        self._program = program
        self._compiled = program.compiled(False)
        self._limits = program._limits(limits)
        self._fresh_only = self._compiled.has_status_rules or solver._ffi is None
        self._context = solver._context(self._compiled)
        self._statements: list[_Statement] = []
        self._defines: dict[Signature, set[Signature]] = {}  # derived predicate -> what its rules read
        self._heads: set[Signature] = set()  # every atom some statement derives
        self._previous: tuple[dict[str, Any], clingo.Control, frozenset[Signature]] | None = None
        self._atoms = _StateAtoms()
        if not self._fresh_only:
            self._read_program(solver.program_text(program._meta, self._compiled, list(PARTS), ""))
        answer_only = self._limits.max_ground_rules is None
        if answer_only:  # with a bound, the rules are grounded (and counted) as a fresh request grounds them
            self._statements = _unfolded(self._statements)
        self._pruning = _Pruning(self._statements, answer_only=answer_only)
        # with a bound, the rules are grounded (and counted) as a fresh request grounds them
        self._comparisons = _Comparisons(self._statements) if answer_only else None
        self._single = _SingleCandidates(self._statements)
        self._domains = _PreconditionsInDomain(self._statements) if answer_only else None
        # per statement (its node's id: the nodes live as long as the session), what it reads:
        # a non-rule statement (an #external's condition) counts as reading all its atoms
        self._reads = {id(s.node): s.reads if s.node.ast_type == clingo.ast.ASTType.Rule else s.reads | s.derives
                       for s in self._statements}
        self._names_read: dict[int, tuple[list[Any], set[str] | None]] = {}
        # The state predicates that derived predicates read: only they are compared across states.
        self._inputs = {name for body in self._defines.values() for name, _ in body}

    # ----------------------------------------------------------------- the program, once

    def _read_program(self, text: str) -> None:
        part = "base"
        not_derived: set[Signature] = set()
        statements: list[Any] = []
        clingo.ast.parse_string(text, statements.append)
        for node in statements:
            if node.ast_type == clingo.ast.ASTType.Program:
                part = node.name
            head = _plain_head(node)
            if node.ast_type == clingo.ast.ASTType.Rule:
                derives = {head} if head else _atoms_read([node.head])
                self._heads |= derives
                if head is None or part != "base" or is_reserved(head[0]):
                    not_derived |= derives
                else:
                    self._defines.setdefault(head, set()).update(_atoms_read(node.body))
            self._statements.append(_statement(node, head))
        for signature in not_derived:  # also derived elsewhere: never taken from a previous state
            self._defines.pop(signature, None)
        # Nothing shown: the answer is read off the grounder's atoms, never off a model, and a
        # shown atom costs the grounder its text in clasp's output table (~12% of a GUARDIAN
        # step's instructions).
        clingo.ast.parse_string("#show.", lambda node: self._statements.append(_statement(node, None)))

    # ----------------------------------------------------------------- one state

    def which_cas(self, state: Any = None, agents: Iterable[str] | None = None,
                  candidates: Mapping[str, Iterable[Iterable[str]]] | None = None) -> dict[str, list[list[str]]]:
        """What ``Program.which_cas(state, agents, candidates)`` answers (the clingo backend,
        with the session's limits)."""
        from engine.program import _agent_text, _candidate_facts, _cas_answer, _explicit_candidates, _listed

        if self._fresh_only or not isinstance(state, Mapping):
            self._previous = None
            return self._program.which_cas(state, agents=agents, candidates=candidates, limits=self._limits)
        explicit = _explicit_candidates(candidates)
        wanted = (list(explicit) if explicit is not None
                  else [_agent_name(a, _agent_text) for a in _listed(agents, "agents")])
        atoms, given, spans = self._atoms.read(state)  # validated first: a bad state changes nothing
        plain = self._atoms.plain_rows  # rows the read found immutable: no second look
        inputs = {name: tuple(plain[name]) if name in plain else _frozen(state.get(name)) for name in self._inputs}
        taken, kept = self._reusable(state, inputs)
        facts, possible = _request_signatures(explicit, wanted)
        statements = self._single.apply(self._pruning.live(given | facts, possible, taken))
        if self._comparisons is not None:  # without a bound: no atoms of predicates no rule reads
            atoms = self._read_only(statements, atoms, spans)
            if explicit is None and wanted:  # no groups read off _grp (solver.groups_of)
                statements = self._domains.apply(statements)
            statements = self._comparisons.apply(statements, state)
        control = self._control(statements)
        if explicit is None and wanted:  # _want(g) and _single(g): symbols, no text to parse
            add_symbol_facts(control, atoms + kept + [h for g in wanted for h in _request_atoms(g)])
        else:
            add_symbol_facts(control, atoms + kept)
            control.add("base", [], "".join(f"_want({g})." for g in wanted) + _candidate_facts(explicit, wanted))
        limits_module.ground(control, [("base", []), *((p, []) for p in PARTS)],
                             Budget(self._limits), self._context)
        self._previous = (inputs, control, taken)
        return _cas_answer(control, explicit, wanted)

    def _read_only(self, statements: list[Any], atoms: list[int], spans: list[tuple[str, int, int]]) -> list[int]:
        """The state atoms of predicates that some statement reads (a GUARDIAN step's
        occupied/2, and comm_consistent/1 while no HQ order is given, are read by no rule)."""
        got = self._names_read.get(id(statements))
        if got is None or got[0] is not statements:
            if len(self._names_read) > 256:
                self._names_read.clear()
            read = {sig for node in statements for sig in self._reads[id(node)]}
            got = self._names_read[id(statements)] = (statements, None if UNKNOWN in read else {n for n, _ in read})
        names = got[1]
        if names is None or all(name in names for name, _, _ in spans):
            return atoms
        out: list[int] = []
        for name, start, stop in spans:
            if name in names:
                out += atoms[start:stop]
        return out

    def _reusable(self, state: Mapping, inputs: dict[str, Any]) -> tuple[frozenset[Signature], list[int]]:
        """The derived predicates taken from the previous state, and their atoms (symbol
        handles); ``inputs``: this state's rows of the predicates derived predicates read."""
        if self._previous is None or not self._defines:
            return frozenset(), []
        before, control, _ = self._previous
        changed = {name for name in self._inputs if inputs[name] != before[name]}
        given = set(state)  # a predicate the state gives is not only derived
        taken = {s for s in self._defines if s[0] not in given}

        def unchanged(signature: Signature) -> bool:
            if signature in taken:
                return True
            name = signature[0]
            return signature not in self._heads and not is_reserved(name) and name != "?" \
                and name not in changed

        while True:  # the greatest set whose rules read only unchanged atoms
            drop = {s for s in taken if not all(unchanged(b) for b in self._defines[s])}
            if not drop:
                break
            taken -= drop
        kept: list[int] = []
        for name, arity in taken:
            for key, fact in solver._atoms_of(control, name, arity):
                if not fact:  # not decided by grounding: ground the rules afresh this time
                    return frozenset(), []
                kept.append(key)
        return frozenset(taken), kept

    @staticmethod
    def _control(statements: list[Any]) -> clingo.Control:
        control = solver.make_control("", project=False)
        # Nothing is solved: the answer is read off the grounder's atoms. An observer with no
        # callbacks that replaces clasp as the ground program's receiver spares clasp building a
        # program it never solves (a tenth of a GUARDIAN step's grounding, and cheaper facts).
        ffi, lib = solver._ffi, solver._lib
        solver._check(lib.clingo_control_register_observer(
            control._rep, ffi.new("clingo_ground_program_observer_t*"), True, ffi.NULL))
        with clingo.ast.ProgramBuilder(control) as builder:
            for node in statements:
                builder.add(node)
        return control


def _agent_name(agent: Any, agent_text: Any) -> str:
    """``agent_text(agent)`` (the program's check and normal form of an agent name), with a
    plain constant taken as it is: that is what the facts grammar reads it as, and reading a
    first name would otherwise build its parser (~60 ms on the first step of a process)."""
    if type(agent) is str and is_constant(agent):
        return agent
    return agent_text(agent)


def _request_signatures(explicit: dict[str, list[list[str]]] | None, wanted: list[str]
                        ) -> tuple[frozenset[Signature], frozenset[Signature]]:
    """What the request's own text (``_want`` and ``_candidate_facts``) gives: the signatures
    it surely gives atoms of, and those it may derive."""
    if explicit is None:
        if wanted:
            return frozenset({("_want", 1), ("_single", 1)}), frozenset()
        return frozenset(), frozenset({("_single", 1)})  # `_single(G) :- _solving(G).`
    facts = {("_want", 1)} if wanted else set()
    if any(explicit.values()):
        facts.add(("_xcand", 2))
    if any(c for sets in explicit.values() for c in sets):
        facts.add(("_xcand_do", 3))
    return frozenset(facts), frozenset()


@functools.lru_cache(maxsize=65536)
def _request_atoms(agent: str) -> tuple[int, int]:
    """The symbols of ``_want(agent)`` and ``_single(agent)`` (what ``_candidate_facts`` writes
    for single actions), for an agent's validated text; symbols are interned for good."""
    term = clingo.parse_term(agent)
    return clingo.Function("_want", [term])._rep, clingo.Function("_single", [term])._rep


class _StateAtoms:
    """The clingo symbols of a mapping state's atoms, kept across states: an RL step hands most
    of the previous step's rows again (team lists, payloads, the utility map's cells), and
    making the symbol of a row costs more than the rest of adding it. A row is reused only
    with the same predicate, equal arguments and the same argument types (1, True and 1.0 are
    equal in Python but not the same term, or no term at all); anything else is validated and
    converted by the solver's reader, which raises the StateError a fresh request raises.

    The common case goes without a Python step per row: a predicate whose rows are all tuples
    of exact ints and strs (checked in bulk) looks them up in a table that holds only such
    rows, where equal means the same types (an int never equals a str)."""

    LIMIT = 1_000_000  # rows kept; past it the cache starts afresh

    def __init__(self) -> None:
        self._rows: dict[tuple[str, tuple], tuple[tuple[type, ...], int, Signature]] = {}
        self._plain: dict[str, dict[tuple, int]] = {}  # rows of exact ints and strs only
        self._names: set[str] = set()  # predicates validated before (an empty list needs no check)
        self._plain_count = 0  # rows added to ``_plain`` since it was last cleared
        self.plain_rows: dict[Any, list[tuple]] = {}  # the last state's rows that are such rows only

    def read(self, state: Mapping) -> tuple[list[int], frozenset[Signature], list[tuple[str, int, int]]]:
        """The symbol handles of the state's atoms, the signatures that have one, and per
        predicate the span of its handles (predicate, start, stop)."""
        handles: list[int] = []
        present: set[Signature] = set()
        spans: list[tuple[str, int, int]] = []
        self.plain_rows = {}
        for predicate, rows in state.items():
            start = len(handles)
            if self._plain_rows(predicate, rows, handles, present):
                self.plain_rows[predicate] = rows
            else:
                self._rows_one_by_one(predicate, rows, handles, present)
            spans.append((predicate, start, len(handles)))
        return handles, frozenset(present), spans

    def _plain_rows(self, predicate: Any, rows: Any, handles: list[int], present: set[Signature]) -> bool:
        """Add the rows' handles if every row is a tuple of exact ints and strs (False: the
        rows go one by one)."""
        if type(rows) is not list or not set(map(type, rows)) <= _TUPLE \
                or not set(map(type, itertools.chain.from_iterable(rows))) <= _SCALARS:
            return False
        plain = self._plain.get(predicate)
        if plain is None:  # a predicate met for the first time: its table once its rows are valid
            plain = {}
            self._convert_plain(predicate, rows, plain, handles)
            self._plain[predicate] = plain
            present.update((predicate, n) for n in set(map(len, rows)))
            return True
        got = list(map(plain.get, rows))
        if None not in got:
            handles += got
            present.update((predicate, n) for n in set(map(len, rows)))
            return True
        # An RL step moves a few drones: the rows met before are looked up, only the new ones
        # validated and converted (each new row is a tuple of exact ints and strs too).
        missed = [row for row, handle in zip(rows, got) if handle is None]
        self._convert_plain(predicate, missed, plain, handles)  # validated first: raises before adding
        handles += [handle for handle in got if handle is not None]
        present.update((predicate, n) for n in set(map(len, rows)))
        return True

    def _convert_plain(self, predicate: str, rows: list[tuple], plain: dict[tuple, int], handles: list[int]) -> None:
        """New rows of a predicate in ``_plain`` (tuples of exact ints and strs, checked by the
        caller), validated as a fresh request validates and kept in ``plain`` only: ~200 of a
        64-BLUE step's rows are new (the drones move), and a Python step per row is most of it."""
        arguments = solver._known_rows(predicate, rows)
        if arguments is None:
            arguments = solver._validated_rows(predicate, rows)
        self._names.add(predicate)
        self._plain_count += len(rows)
        if self._plain_count > self.LIMIT:  # the cache starts afresh
            self._plain_count = len(rows)
            for table in self._plain.values():
                table.clear()
        ffi, lib = solver._ffi, solver._lib
        name, symbol = predicate.encode(), ffi.new("clingo_symbol_t*")
        flat = ffi.new("clingo_symbol_t[]", [h for args in arguments for h in args] or 1)
        create, offset, new = lib.clingo_symbol_create_function, 0, []
        for args in arguments:
            if not create(name, flat + offset, len(args), True, symbol):
                solver._check(False)  # raises with clingo's message
            offset += len(args)
            new.append(symbol[0])
        plain.update(zip(rows, new))
        handles += new

    def _rows_one_by_one(self, predicate: Any, rows: Any, handles: list[int], present: set[Signature]) -> None:
        if type(rows) is not list or predicate not in self._names:
            self._convert(predicate, rows, handles, present)
            return
        known = self._rows
        missed = []
        for row in rows:
            try:
                types, handle, signature = known[predicate, row]
            except (KeyError, TypeError):  # TypeError: a row that cannot be a key (a list)
                missed.append(row)
                continue
            if types != tuple(map(type, row)):
                missed.append(row)
                continue
            handles.append(handle)
            present.add(signature)
        if missed:  # validated as a fresh request would (the rows met before are valid)
            self._convert(predicate, missed, handles, present)

    def _convert(self, predicate: Any, rows: Any, handles: list[int], present: set[Signature]) -> None:
        arguments = solver._known_rows(predicate, rows)
        if arguments is None:
            arguments = solver._validated_rows(predicate, rows)
        self._names.add(predicate)
        if len(self._rows) > self.LIMIT:
            self._rows.clear()
            self._plain.clear()
        ffi, lib = solver._ffi, solver._lib
        name, symbol = predicate.encode(), ffi.new("clingo_symbol_t*")
        flat = ffi.new("clingo_symbol_t[]", [h for args in arguments for h in args] or 1)
        offset = 0
        plain = self._plain.setdefault(predicate, {})
        for row, args in zip(rows if type(rows) is list else [None] * len(arguments), arguments):
            solver._check(lib.clingo_symbol_create_function(name, flat + offset, len(args), True, symbol))
            offset += len(args)
            signature = (predicate, len(args))
            handles.append(symbol[0])
            present.add(signature)
            if type(row) is tuple:
                try:
                    self._rows[predicate, row] = (tuple(map(type, row)), symbol[0], signature)
                except TypeError:  # an argument that cannot be a key
                    continue
                if set(map(type, row)) <= _SCALARS:
                    plain[row] = symbol[0]


_TUPLE, _SCALARS = {tuple}, {int, str}


def _frozen(rows: Any) -> Any:
    """Rows in a form that a later change to the caller's lists cannot alter (None: absent).
    Anything but a list or tuple (an iterator would be used up here) compares unequal to all."""
    if rows is None:
        return None
    if not isinstance(rows, (list, tuple)):
        return object()
    if set(map(type, rows)) <= _TUPLE and set(map(type, itertools.chain.from_iterable(rows))) <= _SCALARS:
        return tuple(rows)  # tuples of ints and strs: nothing in them can change
    return tuple(tuple(row) if isinstance(row, (list, tuple)) else row for row in rows)


def add_symbol_facts(control: clingo.Control, handles: list[int]) -> None:
    """Ground atoms (clingo symbol handles, e.g. read off another control) added as facts."""
    if not handles:
        return
    ffi, lib = solver._ffi, solver._lib
    symbol, atom = ffi.new("clingo_symbol_t*"), ffi.new("clingo_atom_t*")
    # bound once and no check call per fact: ~1,500 facts a GUARDIAN step, 15% of this loop
    add_atom, add_rule, no_body = lib.clingo_backend_add_atom, lib.clingo_backend_rule, ffi.NULL
    with control.backend() as backend:
        rep = backend._rep
        for handle in handles:
            symbol[0] = handle
            if not (add_atom(rep, symbol, atom) and add_rule(rep, False, atom, 1, no_body, 0)):
                solver._check(False)  # raises with clingo's message
