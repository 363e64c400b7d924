"""A session: one program asked ``which_cas`` on a sequence of states (an RL episode), with
less grounding per state than a fresh request.

``Program.session()`` hands one out; ``session.which_cas(state, agents, candidates)`` answers
exactly what ``Program.which_cas(state, agents, candidates)`` answers (tests/test_session.py checks it on random programs
and state sequences, and on GUARDIAN episodes). What the session keeps from one state to the next:

- the program (meta-encoding and compiled rules) parsed once into clingo's syntax tree, handed to
  each state's control by a ``ProgramBuilder``: no text is parsed per state;
- the atoms of derived predicates (the rule file's ``define``s, the compiler's plain rules) whose
  inputs are the same as in the previous state: those atoms become facts and their rules are not
  grounded again. Inputs are followed through chains of derived predicates; a predicate whose
  rules read any engine atom, or one the state itself gives, is always grounded afresh. On a
  GUARDIAN step the cell-value neighbourhood rules (three exact comparisons per pair of cells,
  about a third of the grounding) depend only on the utility map, which a step rarely changes.

Why not one ground program for the whole sequence, with the state's facts as clingo externals:
clingo grounds a rule once over the atoms known at that time, so every fact a later state may
hold must be known (as an external) up front. A GUARDIAN step moves every drone: most of its
facts (positions, ranges, move targets) are new, so the universe of possible facts is every
drone at every cell, hundreds of thousands of externals and a ground program to match, which is
far slower to solve than one step is to ground from scratch.

States must be mappings (the hot path); any other state form, a program with status literals in
rule bodies (answered by search) or a clingo without its cffi layer gets ``Program.which_cas``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable, Mapping

import clingo
import clingo.ast

from engine import limits as limits_module
from engine import solver
from engine.limits import Budget, Limits
from engine.vocabulary import is_reserved

if TYPE_CHECKING:  # pragma: no cover
    from engine.program import Program

Signature = tuple[str, int]
PARTS = ("lss", "cand")


@dataclass(frozen=True)
class _Statement:
    node: Any  # a clingo.ast statement
    head: Signature | None  # the signature this plain rule derives (None: any other statement)


class _BodyAtoms(clingo.ast.Transformer):
    """The signatures of the atoms a statement reads (aggregates and conditions included);
    ``("?", -1)`` for an atom whose predicate cannot be told (a pool, a negated term)."""

    def __init__(self) -> None:
        self.found: set[Signature] = set()

    def visit_SymbolicAtom(self, node: Any) -> Any:  # noqa: N802 - clingo's visitor naming
        symbol = node.symbol
        if symbol.ast_type == clingo.ast.ASTType.Function and not symbol.external:
            self.found.add((symbol.name, len(symbol.arguments)))
        else:
            self.found.add(("?", -1))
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
        if not self._fresh_only:
            self._read_program(solver.program_text(program._meta, self._compiled, list(PARTS), ""))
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
            self._statements.append(_Statement(node, head))
        for signature in not_derived:  # also derived elsewhere: never taken from a previous state
            self._defines.pop(signature, None)

    # ----------------------------------------------------------------- one state

    def which_cas(self, state: Any = None, agents: Iterable[str] | None = None,
                  candidates: Mapping[str, Iterable[Iterable[str]]] | None = None) -> dict[str, list[list[str]]]:
        """What ``Program.which_cas(state, agents, candidates)`` answers (the clingo backend,
        with the session's limits)."""
        from engine.program import _agent_text, _candidate_facts, _cas_answer, _explicit_candidates

        if self._fresh_only or not isinstance(state, Mapping):
            self._previous = None
            return self._program.which_cas(state, agents=agents, candidates=candidates, limits=self._limits)
        explicit = _explicit_candidates(candidates)
        wanted = list(explicit) if explicit is not None else [_agent_text(a) for a in (agents or [])]
        taken, kept = self._reusable(state)
        control = self._control(taken)
        solver.add_facts(control, state)
        add_symbol_facts(control, kept)
        control.add("base", [], "".join(f"_want({g})." for g in wanted) + _candidate_facts(explicit, wanted))
        limits_module.ground(control, [("base", []), *((p, []) for p in PARTS)],
                             Budget(self._limits), self._context)
        self._previous = ({name: _frozen(state.get(name)) for name in self._inputs}, control, taken)
        return _cas_answer(control, explicit, wanted)

    def _reusable(self, state: Mapping) -> tuple[frozenset[Signature], list[int]]:
        """The derived predicates taken from the previous state, and their atoms (symbol handles)."""
        if self._previous is None or not self._defines:
            return frozenset(), []
        before, control, _ = self._previous
        changed = {name for name in self._inputs if _frozen(state.get(name)) != before[name]}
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

    def _control(self, taken: frozenset[Signature]) -> clingo.Control:
        control = solver.make_control("", project=False)
        with clingo.ast.ProgramBuilder(control) as builder:
            for statement in self._statements:
                if statement.head is None or statement.head not in taken:
                    builder.add(statement.node)
        return control


def _frozen(rows: Any) -> Any:
    """Rows in a form that a later change to the caller's lists cannot alter (None: absent).
    Anything but a list or tuple (an iterator would be used up here) compares unequal to all."""
    if rows is None:
        return None
    if not isinstance(rows, (list, tuple)):
        return object()
    return tuple(tuple(row) if isinstance(row, (list, tuple)) else row for row in rows)


def add_symbol_facts(control: clingo.Control, handles: list[int]) -> None:
    """Ground atoms (clingo symbol handles, e.g. read off another control) added as facts."""
    if not handles:
        return
    ffi, lib = solver._ffi, solver._lib
    symbol, atom = ffi.new("clingo_symbol_t*"), ffi.new("clingo_atom_t*")
    with control.backend() as backend:
        rep = backend._rep
        for handle in handles:
            symbol[0] = handle
            solver._check(lib.clingo_backend_add_atom(rep, symbol, atom)
                          and lib.clingo_backend_rule(rep, False, atom, 1, ffi.NULL, 0))
