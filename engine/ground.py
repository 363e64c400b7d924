"""Ground agent programs: the plain data the reference algorithms work on.

A ground program is what remains of a norm file once a state is fixed: the ground actions
that exist (the domain), which of them have their precondition true, the ground rule
instances whose state condition holds, and ground action and integrity constraints with the
add/delete lists that ``conc`` needs.  Actions and state atoms are clingo's text form of the
ground term (``fire_at_drone(b1,r1)``); the agent of an action is its first argument.

Status atoms are ``(op, action)`` pairs with ``op`` one of ``"F"``, ``"P"``, ``"O"``, ``"Do"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import clingo

OPS: tuple[str, ...] = ("F", "P", "O", "Do")

StatusAtom = tuple[str, str]


@lru_cache(maxsize=65536)
def agent_of(action: str) -> str:
    """The acting agent of a ground action: the text of its first argument."""
    term = clingo.parse_term(action)
    if term.type != clingo.SymbolType.Function or not term.arguments:
        raise ValueError(f"action {action!r} has no agent argument")
    return str(term.arguments[0])


def format_status(atom: StatusAtom) -> str:
    """``("Do", "a(x)")`` -> ``"Do a(x)"``: the JSON/CLI form of a status atom."""
    return f"{atom[0]} {atom[1]}"


@lru_cache(maxsize=65536)
def parse_status(text: str) -> StatusAtom:
    """Inverse of :func:`format_status`."""
    from engine.facts import read_term  # facts imports nothing from here; lazily all the same

    op, _, action = text.strip().partition(" ")
    symbol = read_term(action.strip(), "status atom") if op in OPS else None
    if symbol is None or symbol.type != clingo.SymbolType.Function or not symbol.name or not symbol.arguments:
        raise ValueError(f"not a status atom: {text!r} (expected '<F|P|O|Do> <action>', "
                         "an action with its agent as first argument)")
    return op, str(symbol)


@dataclass(frozen=True)
class GroundRule:
    """``head <- chi & body`` with ``chi`` already true in the state."""

    norm: str
    head: StatusAtom
    body: tuple[StatusAtom, ...] = ()
    bindings: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class GroundActionConstraint:
    """``<- Do b1 & ... & Do bn`` (``head is None``) or ``Do h <- Do b1 & ... & Do bn``."""

    name: str
    body: frozenset[str]
    head: str | None = None

    @property
    def is_denial(self) -> bool:
        return self.head is None

    def satisfied_by(self, done: frozenset[str] | set[str]) -> bool:
        if not self.body <= done:
            return True
        return self.head is not None and self.head in done


@dataclass(frozen=True)
class GroundInvariant:
    """A ground integrity constraint instance over states.

    Violated in a state X iff ``pos <= X``, ``neg`` is disjoint from X, and (for a definite
    constraint) ``head`` is not in X.  Comparisons were evaluated when grounding.
    """

    name: str
    pos: frozenset[str] = frozenset()
    neg: frozenset[str] = frozenset()
    head: str | None = None

    def violated_in(self, state: frozenset[str] | set[str]) -> bool:
        if not self.pos <= state or self.neg & state:
            return False
        return self.head is None or self.head not in state


@dataclass(frozen=True)
class GroundProgram:
    """Everything Definition 4.1 needs, for all agents at once."""

    actions: frozenset[str]
    pre: frozenset[str]
    rules: tuple[GroundRule, ...] = ()
    action_constraints: tuple[GroundActionConstraint, ...] = ()
    invariants: tuple[GroundInvariant, ...] = ()
    state: frozenset[str] = frozenset()
    adds: dict[str, frozenset[str]] = field(default_factory=dict)
    deletes: dict[str, frozenset[str]] = field(default_factory=dict)
    # Status atoms of actions *outside* the group being solved, fixed by the state
    # (state facts done(a), permitted(a), forbidden(a), obligatory(a)).
    given: frozenset[StatusAtom] = frozenset()

    def agents(self) -> list[str]:
        return sorted({agent_of(a) for a in self.actions})


@dataclass(frozen=True)
class GroundObjective:
    """An objective over status sets: the sum of the weights of its ground instances whose
    status atom is in the set. ``terms`` holds one entry per distinct ground instance (the same
    status atom named by two instances counts twice). ``sense`` is the user's orientation."""

    name: str
    sense: str  # "maximize" | "minimize"
    terms: tuple[tuple[int, StatusAtom], ...] = ()

    def value(self, status_set: frozenset[StatusAtom] | set[StatusAtom]) -> int:
        return sum(weight for weight, atom in self.terms if atom in status_set)

    def utility(self, status_set: frozenset[StatusAtom] | set[StatusAtom]) -> int:
        """Higher is better (Definition 4.3's orientation): minimised objectives are negated."""
        value = self.value(status_set)
        return value if self.sense == "maximize" else -value
