"""Abstract syntax of norm files: one frozen dataclass per construct, each with its span."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Iterator, Union

from engine.diagnostics import Span

# ---------------------------------------------------------------- terms


@dataclass(frozen=True)
class Var:
    name: str
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Anon:
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Const:
    """A lower-case symbol: a constant, or a param when one of that name is declared."""

    name: str
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Num:
    value: Fraction
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Str:
    value: str  # including the quotes, exactly as written
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Func:
    name: str
    args: tuple["Term", ...]
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class BinOp:
    op: str  # + - * / \
    left: "Term"
    right: "Term"
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Neg:
    operand: "Term"
    span: Span | None = field(default=None, compare=False)


Term = Union[Var, Anon, Const, Num, Str, Func, BinOp, Neg]


def term_vars(term: Term) -> Iterator[Var]:
    """Every variable occurrence in a term, left to right."""
    if isinstance(term, Var):
        yield term
    elif isinstance(term, Func):
        for arg in term.args:
            yield from term_vars(arg)
    elif isinstance(term, BinOp):
        yield from term_vars(term.left)
        yield from term_vars(term.right)
    elif isinstance(term, Neg):
        yield from term_vars(term.operand)


def binding_vars(term: Term) -> Iterator[Var]:
    """Variables a positive occurrence of the term binds (not those under arithmetic)."""
    if isinstance(term, Var):
        yield term
    elif isinstance(term, Func):
        for arg in term.args:
            yield from binding_vars(arg)


# ---------------------------------------------------------------- atoms and literals


@dataclass(frozen=True)
class Atom:
    name: str
    args: tuple[Term, ...]
    span: Span | None = field(default=None, compare=False)

    @property
    def signature(self) -> tuple[str, int]:
        return self.name, len(self.args)


@dataclass(frozen=True)
class StateLiteral:
    atom: Atom
    negated: bool = False
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class StatusLiteral:
    """``forbidden|permitted|obligatory|done ATOM`` (``do`` is read as ``done``)."""

    op: str  # F P O Do
    atom: Atom
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Comparison:
    op: str  # = != < <= > >=
    left: Term
    right: Term
    span: Span | None = field(default=None, compare=False)


Literal = Union[StateLiteral, StatusLiteral, Comparison]


def literal_vars(literal: Literal) -> Iterator[Var]:
    if isinstance(literal, Comparison):
        yield from term_vars(literal.left)
        yield from term_vars(literal.right)
    else:
        for arg in literal.atom.args:
            yield from term_vars(arg)


# ---------------------------------------------------------------- items


@dataclass(frozen=True)
class Include:
    path: str
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Param:
    name: str
    value: Fraction
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Define:
    head: Atom
    body: tuple[Literal, ...] = ()
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class EffectGroup:
    adds: tuple[Atom, ...] = ()
    deletes: tuple[Atom, ...] = ()
    when: tuple[Literal, ...] = ()


@dataclass(frozen=True)
class Action:
    head: Atom
    domain: tuple[Literal, ...] = ()
    requires: tuple[Literal, ...] = ()
    effects: tuple[EffectGroup, ...] = ()
    span: Span | None = field(default=None, compare=False)
    closed: bool = False  # `closed action ...`: forbidden wherever no norm permits or obliges it


@dataclass(frozen=True)
class Norm:
    name: str
    title: str | None
    op: str  # F P O Do
    action: Atom
    body: tuple[Literal, ...] = ()
    span: Span | None = field(default=None, compare=False)
    # `norm n2 overrides n1, n3: ...`: where n2's conditions hold for an action, n1 and n3 do not
    # fire on it (engine.exceptions compiles this away, docs/semantics.md "Exceptions")
    overrides: tuple[str, ...] = ()
    # `with article "...", jurisdiction "...", valid_from "YYYY-MM-DD", valid_to "..."`
    metadata: tuple[tuple[str, str], ...] = ()

    def meta(self, key: str) -> str | None:
        return dict(self.metadata).get(key)


@dataclass(frozen=True)
class Invariant:
    """Integrity constraint over states: a denial (``head is None``) or ``head when body``."""

    name: str
    title: str | None
    head: Atom | Comparison | None
    body: tuple[Literal, ...]
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Constraint:
    """Action constraint: a denial (``head is None``) or ``do head when body``."""

    name: str
    title: str | None
    head: Atom | None
    body: tuple[Literal, ...]
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class ObjectiveElement:
    weight: Term | None
    literal: StatusLiteral
    conditions: tuple[Literal, ...] = ()
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Objective:
    name: str
    title: str | None
    sense: str  # maximize | minimize
    aggregate: str  # sum | count
    elements: tuple[ObjectiveElement, ...]
    span: Span | None = field(default=None, compare=False)


FACT_TYPES = ("int", "symbol", "string", "any")
METADATA_KEYS = ("article", "source", "jurisdiction", "valid_from", "valid_to")
DATE_KEYS = ("valid_from", "valid_to")


@dataclass(frozen=True)
class FactArg:
    """One argument of a fact declaration: a name for readers, and an optional type."""

    name: str
    type: str | None = None  # one of FACT_TYPES; None: any term
    span: Span | None = field(default=None, compare=False)


@dataclass(frozen=True)
class FactDecl:
    """``fact position(D, I: int, J: int).``: a state predicate the rule set reads."""

    predicate: str
    args: tuple[FactArg, ...] = ()
    span: Span | None = field(default=None, compare=False)

    @property
    def signature(self) -> tuple[str, int]:
        return self.predicate, len(self.args)


Item = Union[FactDecl, Include, Param, Define, Action, Norm, Invariant, Constraint, Objective]


@dataclass(frozen=True)
class NormFile:
    """A parsed file with its includes expanded, in source order."""

    items: tuple[Item, ...]
    sources: dict[str, str] = field(default_factory=dict, compare=False)

    def of_type(self, kind: type) -> list:
        return [item for item in self.items if isinstance(item, kind)]
