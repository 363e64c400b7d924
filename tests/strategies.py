"""Hypothesis strategies: random small norm programs, as norm text + state AND as a GroundProgram.

A :class:`Case` is one random program over 1-2 agents (``a``, ``b``) with 1-3 actions each
(``act_a1(a)`` ...: the engine wants each action predicate declared once), 0-ary state atoms ``q1..q4``, and

- actions that exist unconditionally, or only when a ``for`` fact ``d_a1`` is in the state
  (absent: the action is outside the domain D), preconditions over state literals, effect groups
  ``adds ... deletes ... [when ...]``;
- norms ``forbid|permit|oblige|do act(X,i) [when ...]`` whose bodies mix state literals and
  positive status literals over own, other agents' and out-of-domain actions;
- denial and definite action constraints (with state literals), denial and definite invariants;
- ``done/permitted/forbidden/obligatory`` state facts (status atoms of other groups).

``Case.gp`` is built here independently of the engine, straight from the random structure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hypothesis import strategies as st

from engine.ground import (
    GroundActionConstraint,
    GroundInvariant,
    GroundProgram,
    GroundRule,
    StatusAtom,
)

ATOMS = ("q1", "q2", "q3", "q4")
HEAD_WORD = {"F": "forbid", "P": "permit", "O": "oblige", "Do": "do"}
BODY_WORD = {"F": "forbidden", "P": "permitted", "O": "obligatory", "Do": "done"}  # = state predicates

Literal = tuple[bool, str]  # (positive?, atom)
Effect = tuple[frozenset[str], frozenset[str], tuple[Literal, ...]]  # adds, deletes, when


@dataclass(frozen=True)
class Action:
    name: str  # act(a,1)
    domain: str | None  # None: unconditional; else the 0-ary `for` fact (d_a1)
    pre: tuple[Literal, ...]
    effects: tuple[Effect, ...]


@dataclass(frozen=True)
class Rule:
    name: str
    head: StatusAtom
    conds: tuple[Literal, ...]
    status: tuple[StatusAtom, ...]


@dataclass(frozen=True)
class Constraint:
    name: str
    body: tuple[str, ...]
    head: str | None
    conds: tuple[Literal, ...]


@dataclass(frozen=True)
class Invariant:
    name: str
    body: tuple[Literal, ...]
    head: str | None


@dataclass(frozen=True)
class Case:
    """One random program: its norm text, a state mapping, and the equivalent ground program."""

    actions: tuple[Action, ...]
    rules: tuple[Rule, ...]
    constraints: tuple[Constraint, ...]
    invariants: tuple[Invariant, ...]
    facts: frozenset[str]
    given: frozenset[StatusAtom]
    text: str = field(init=False, compare=False, repr=False)
    state: dict[str, list[tuple[str, ...]]] = field(init=False, compare=False, repr=False)
    gp: GroundProgram = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "text", render_text(self))
        object.__setattr__(self, "state", render_state(self))
        object.__setattr__(self, "gp", ground(self))


def _lits(lits: tuple[Literal, ...]) -> list[str]:
    return [a if pos else f"not {a}" for pos, a in lits]


def _holds(lits: tuple[Literal, ...], state: frozenset[str]) -> bool:
    return all((a in state) == pos for pos, a in lits)


def render_text(case: Case) -> str:
    """The norm-language text of a case (see /tmp/spec/language.md)."""
    lines = []
    for act in case.actions:
        parts = [f"action {act.name}"]
        if act.domain:
            parts.append(f"for {act.domain}")
        if act.pre:
            parts.append("requires " + ", ".join(_lits(act.pre)))
        # `adds A deletes B adds C when W` is ONE group conditioned on W: conditional groups go
        # first (each closed by its `when`), the unconditional ones last.
        for adds, dels, when in sorted(act.effects, key=lambda e: not e[2]):
            if adds:
                parts.append("adds " + ", ".join(sorted(adds)))
            if dels:
                parts.append("deletes " + ", ".join(sorted(dels)))
            if when:
                parts.append("when " + ", ".join(_lits(when)))
        lines.append(" ".join(parts) + ".")
    for r in case.rules:
        body = _lits(r.conds) + [f"{BODY_WORD[op]} {a}" for op, a in r.status]
        when = " when " + ", ".join(body) if body else ""
        lines.append(f"norm {r.name}: {HEAD_WORD[r.head[0]]} {r.head[1]}{when}.")
    for c in case.constraints:
        body = [f"do {a}" for a in c.body] + _lits(c.conds)
        if c.head is None:
            lines.append(f"constraint {c.name}: never {', '.join(body)}.")
        else:
            lines.append(f"constraint {c.name}: do {c.head} when {', '.join(body)}.")
    for i in case.invariants:
        if i.head is None:
            lines.append(f"invariant {i.name}: never {', '.join(_lits(i.body))}.")
        else:
            lines.append(f"invariant {i.name}: {i.head} when {', '.join(_lits(i.body))}.")
    return "\n".join(lines) + "\n"


def render_state(case: Case) -> dict[str, list[tuple[str, ...]]]:
    """The state as a Python mapping: 0-ary facts ``{"q1": [()]}``, ``{"done": [("act_b1(b)",)]}``."""
    state: dict[str, list[tuple[str, ...]]] = {f: [()] for f in sorted(case.facts)}
    for op, a in sorted(case.given):
        state.setdefault(BODY_WORD[op], []).append((a,))  # done(a) etc.
    return state


def ground(case: Case) -> GroundProgram:
    """The ground program of a case, built without the engine."""
    s = case.facts
    domain = frozenset(a.name for a in case.actions if a.domain is None or a.domain in s)
    adds: dict[str, frozenset[str]] = {}
    deletes: dict[str, frozenset[str]] = {}
    for act in case.actions:
        if act.name not in domain:
            continue
        live = [e for e in act.effects if _holds(e[2], s)]
        adds[act.name] = frozenset().union(*(e[0] for e in live))
        deletes[act.name] = frozenset().union(*(e[1] for e in live))
    return GroundProgram(
        actions=domain,
        pre=frozenset(a.name for a in case.actions if a.name in domain and _holds(a.pre, s)),
        rules=tuple(
            GroundRule(r.name, r.head, tuple(dict.fromkeys(r.status)))
            for r in case.rules
            if _holds(r.conds, s)
        ),
        action_constraints=tuple(
            GroundActionConstraint(c.name, frozenset(c.body), c.head)
            for c in case.constraints
            if _holds(c.conds, s)
        ),
        invariants=tuple(
            GroundInvariant(
                i.name,
                frozenset(a for p, a in i.body if p),
                frozenset(a for p, a in i.body if not p),
                i.head,
            )
            for i in case.invariants
        ),
        state=frozenset(s),
        adds=adds,
        deletes=deletes,
        given=case.given,
    )


def _literals(draw: st.DrawFn, lo: int, hi: int, pool: tuple[str, ...] = ATOMS) -> tuple[Literal, ...]:
    atoms = draw(st.lists(st.sampled_from(pool), min_size=lo, max_size=hi, unique=True))
    return tuple((draw(st.booleans()), a) for a in atoms)


def _effects(draw: st.DrawFn, pool: tuple[str, ...]) -> tuple[Effect, ...]:
    out = []
    for _ in range(draw(st.integers(0, 2))):
        adds = frozenset(draw(st.lists(st.sampled_from(pool), max_size=2)))
        dels = frozenset(draw(st.lists(st.sampled_from(pool), max_size=2)))
        if not adds and not dels:
            adds = frozenset([draw(st.sampled_from(pool))])
        out.append((adds, dels, _literals(draw, 0, 1)))
    return tuple(out)


@st.composite
def cases(
    draw: st.DrawFn,
    max_agents: int = 2,
    max_actions: int = 3,
    max_rules: int = 6,
    effect_atoms: tuple[str, ...] = ATOMS,
    cond_atoms: tuple[str, ...] = ATOMS,
) -> Case:
    """A random small program; see the module docstring.

    ``effect_atoms``: the state atoms effects may add or delete; ``cond_atoms``: those norm and
    action-constraint conditions read (defaults: all of ``q1..q4``, so that conditions read
    atoms that actions change).
    """
    agents = ["a", "b"][: draw(st.integers(1, max_agents))]
    actions = []
    for ag in agents:
        for i in range(1, draw(st.integers(1, max_actions)) + 1):
            name = f"act_{ag}{i}({ag})"
            domain = draw(st.sampled_from([None, None, None, f"d_{ag}{i}"]))
            actions.append(Action(name, domain, _literals(draw, 0, 2), _effects(draw, effect_atoms)))
    names = [a.name for a in actions]
    ops = st.sampled_from(("F", "P", "O", "Do"))
    status = st.tuples(ops, st.sampled_from(names))
    rules = []
    for k in range(1, draw(st.integers(0, max_rules)) + 1):
        conds = _literals(draw, 0, 2, cond_atoms)
        rules.append(Rule(f"r{k}", draw(status), conds, tuple(draw(st.lists(status, max_size=2)))))
    constraints = []
    for k in range(1, draw(st.integers(0, 2)) + 1):
        body = tuple(draw(st.lists(st.sampled_from(names), min_size=1, max_size=2, unique=True)))
        head = draw(st.one_of(st.none(), st.sampled_from(names)))
        constraints.append(Constraint(f"c{k}", body, head, _literals(draw, 0, 1, cond_atoms)))
    invariants = []
    for k in range(1, draw(st.integers(0, 2)) + 1):
        head = draw(st.one_of(st.none(), st.sampled_from(ATOMS)))
        invariants.append(Invariant(f"i{k}", _literals(draw, 1, 2), head))
    domain_facts = [a.domain for a in actions if a.domain and draw(st.booleans())]
    facts = frozenset(draw(st.lists(st.sampled_from(ATOMS), unique=True)) + domain_facts)
    given = frozenset(draw(st.lists(status, max_size=3)))
    return Case(tuple(actions), tuple(rules), tuple(constraints), tuple(invariants), facts, given)
