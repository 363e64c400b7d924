"""Plain-Python reference algorithms over ground programs (no clingo solving).

These are the seed's algorithms written as directly as possible, used as an oracle in the
differential tests and as the baseline of the benchmarks.  Line numbers refer to
``shared/seed/dissertation.txt``:

- :func:`check`: Definition 4.1 (l. 1032-1041) as a checker.
- :func:`closure`: Algorithm 1 *Closure* (l. 1165-1210); :func:`least_status_set` is
  ``Closure(∅)`` of Proposition 4.2 (l. 1213); :func:`algorithm11` is the same procedure under its
  chapter-5 name (Algorithm 11, l. 2799-2843).
- :func:`algorithm12`: Algorithm 12, ethical status set computation (l. 2845-2888).
- :func:`brute_force_fss` and :func:`cas_enumerate`: every feasible status set, and every
  distinct Do-projection (CAS), by enumeration.

A *group* is an agent name (per-agent mode) or ``None`` (joint mode: every action).  The
conventions the seed leaves open are those of ``docs/semantics.md``: a rule belongs to the
group of its head's agent, an action constraint to every group whose agent one of its ``do``
atoms names; a status literal about one of the group's domain actions is read from the status
set, one about any other action (another agent's, or one outside the domain D) from the state's
``done/permitted/forbidden/obligatory`` facts (``GroundProgram.given``) -- and, for an own
action outside D, also from the prohibitions the group's rules derive, which are the only
atoms about such actions a status set holds.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from itertools import combinations, product

from engine.ground import (
    GroundActionConstraint,
    GroundProgram,
    GroundRule,
    StatusAtom,
    agent_of,
    format_status,
)

StatusSet = frozenset[StatusAtom]

__all__ = [
    "Violation",
    "GroupView",
    "check",
    "is_feasible",
    "closure",
    "least_status_set",
    "algorithm11",
    "brute_force_fss",
    "cas_enumerate",
    "algorithm12",
    "conc",
    "status_universe",
    "derived_outside",
]

_CONDITIONS = {
    1: "O a in SS but P a is not",
    2: "O a in SS but Do a is not",
    3: "Do a in SS but P a is not",
    4: "P a and F a both in SS",
    5: "P a in SS but Pre(a) is false",
    6: "a rule fires but its head is not in SS",
    7: "Do(SS) violates an action constraint",
    8: "conc(Do(SS), S) violates an invariant",
}


@dataclass(frozen=True)
class Violation:
    """One failed condition of Definition 4.1.

    ``atoms`` are status atoms (``"P a(x)"``) for conditions 1-7 (for 7: the constraint's
    ``do`` atoms) and state atoms of the violated instance for condition 8.  ``source`` names
    the norm, action constraint or invariant responsible (``None`` for conditions 1-5).
    """

    condition: int
    atoms: tuple[str, ...]
    source: str | None = None

    def __str__(self) -> str:
        where = f" [{self.source}]" if self.source else ""
        return f"condition {self.condition}: {_CONDITIONS[self.condition]}: {', '.join(self.atoms)}{where}"


@dataclass(frozen=True)
class GroupView:
    """The part of a ground program one group reasons about (docs/semantics.md, 'Groups')."""

    gp: GroundProgram
    name: str | None
    actions: frozenset[str]  # the group's domain actions
    rules: tuple[GroundRule, ...]
    constraints: tuple[GroundActionConstraint, ...]
    given: frozenset[StatusAtom]  # the state's status facts about actions not in ``actions``

    @classmethod
    def of(cls, gp: GroundProgram, group: str | None) -> GroupView:
        def owns(action: str) -> bool:
            return group is None or agent_of(action) == group

        def owns_constraint(c: GroundActionConstraint) -> bool:
            return any(owns(a) for a in c.body | ({c.head} if c.head else set()))

        return cls(
            gp=gp,
            name=group,
            actions=frozenset(a for a in gp.actions if owns(a)),
            rules=tuple(r for r in gp.rules if owns(r.head[1])),
            constraints=tuple(c for c in gp.action_constraints if owns_constraint(c)),
            given=frozenset(s for s in gp.given if s[1] not in gp.actions or not owns(s[1])),
        )

    @classmethod
    def per_agent(cls, gp: GroundProgram) -> dict[str, GroupView]:
        """``{agent: GroupView.of(gp, agent)}`` for every agent with actions in D, in one pass
        over the program (pass the views to the functions below to skip re-partitioning)."""
        acts: dict[str, set[str]] = {a: set() for a in gp.agents()}
        rules: dict[str, list[GroundRule]] = {a: [] for a in acts}
        constraints: dict[str, list[GroundActionConstraint]] = {a: [] for a in acts}
        for action in gp.actions:
            acts[agent_of(action)].add(action)
        for rule in gp.rules:
            rules.get(agent_of(rule.head[1]), []).append(rule)
        for c in gp.action_constraints:
            for agent in {agent_of(a) for a in c.body | ({c.head} if c.head else set())}:
                constraints.get(agent, []).append(c)
        return {
            agent: cls(gp, agent, frozenset(acts[agent]), tuple(rules[agent]), tuple(constraints[agent]),
                       frozenset(s for s in gp.given if s[1] not in acts[agent]))
            for agent in acts
        }

    def owns(self, action: str) -> bool:
        """Is ``action`` the group's agent's (every action in joint mode)?"""
        return self.name is None or agent_of(action) == self.name

    @property
    def denials(self) -> tuple[GroundActionConstraint, ...]:
        return tuple(c for c in self.constraints if c.is_denial)

    def holds(self, atom: StatusAtom, ss: StatusSet | set[StatusAtom]) -> bool:
        """A body status literal: own atoms from ``ss``; about actions outside the group's
        domain actions, from the state (``given``) too."""
        return (atom in ss and self.owns(atom[1])) or atom in self.given

    def fires(self, rule: GroundRule, ss: StatusSet | set[StatusAtom]) -> bool:
        """The rule's status literals hold (its state condition held when grounding)."""
        return all(self.holds(b, ss) for b in rule.body)

    def done(self, ss: Iterable[StatusAtom]) -> frozenset[str]:
        """Do-actions an action constraint sees: own Do(ss) plus the ``done/1`` facts about
        actions outside the group's domain actions."""
        own = {a for op, a in ss if op == "Do" and self.owns(a)}
        return frozenset(own | {a for op, a in self.given if op == "Do"})

    def is_outside(self, atom: StatusAtom) -> bool:
        """A status atom about an own action outside the domain D."""
        return atom[1] not in self.gp.actions and self.owns(atom[1])


def _view(gp: GroundProgram | GroupView, group: str | None) -> GroupView:
    return gp if isinstance(gp, GroupView) else GroupView.of(gp, group)


def _fmt(*atoms: StatusAtom) -> tuple[str, ...]:
    return tuple(format_status(a) for a in atoms)


def conc(gp: GroundProgram, done: Iterable[str]) -> frozenset[str]:
    """``conc(X, S) = (S minus the union of Del(a)) plus the union of Add(a)`` (l. 1105)."""
    done = list(done)
    deleted = set().union(*(gp.deletes.get(a, frozenset()) for a in done))
    added = set().union(*(gp.adds.get(a, frozenset()) for a in done))
    return frozenset((gp.state - deleted) | added)


def status_universe(actions: Iterable[str]) -> frozenset[StatusAtom]:
    """``SA(A)``: every status atom over the actions ``A`` (l. 1283)."""
    return frozenset((op, a) for a in actions for op in ("F", "P", "O", "Do"))


# --------------------------------------------------------------------------- Definition 4.1


def _local_violations(gp: GroundProgram, ss: StatusSet) -> Iterator[Violation]:
    """Conditions 1-5 (l. 1034-1038): each is about one action."""
    for op, a in sorted(ss):
        if op == "O" and ("P", a) not in ss:
            yield Violation(1, _fmt(("O", a), ("P", a)))
        if op == "O" and ("Do", a) not in ss:
            yield Violation(2, _fmt(("O", a), ("Do", a)))
        if op == "Do" and ("P", a) not in ss:
            yield Violation(3, _fmt(("Do", a), ("P", a)))
        if op == "P" and ("F", a) in ss:
            yield Violation(4, _fmt(("P", a), ("F", a)))
        if op == "P" and a not in gp.pre:
            yield Violation(5, _fmt(("P", a)))


def _constraint_atoms(c: GroundActionConstraint) -> tuple[str, ...]:
    heads = (("Do", c.head),) if c.head else ()
    return _fmt(*sorted(("Do", a) for a in c.body), *heads)


def _ic_violations(gp: GroundProgram, done: Iterable[str]) -> Iterator[Violation]:
    """Condition 8 (l. 1041): vacuous when the current state already violates an invariant."""
    if any(ic.violated_in(gp.state) for ic in gp.invariants):
        return
    new_state = conc(gp, done)
    for ic in gp.invariants:
        if ic.violated_in(new_state):
            atoms = sorted(ic.pos) + [f"not {n}" for n in sorted(ic.neg)]
            atoms += [f"-> {ic.head}"] if ic.head else []
            yield Violation(8, tuple(atoms), ic.name)


def violations(
    gp: GroundProgram | GroupView, ss: Iterable[StatusAtom], group: str | None = None
) -> Iterator[Violation]:
    """Every failed condition of Definition 4.1 (l. 1032-1041), lazily, in condition order."""
    v = _view(gp, group)
    ss = frozenset(ss)
    yield from _local_violations(v.gp, ss)
    for rule in v.rules:  # condition 6
        if rule.head not in ss and v.fires(rule, ss):
            yield Violation(6, _fmt(rule.head), rule.norm)
    done = v.done(ss)
    for c in v.constraints:  # condition 7
        if not c.satisfied_by(done):
            yield Violation(7, _constraint_atoms(c), c.name)
    yield from _ic_violations(v.gp, (a for op, a in ss if op == "Do" and v.owns(a)))


def check(
    gp: GroundProgram | GroupView, status_set: Iterable[StatusAtom], group: str | None = None
) -> list[Violation]:
    """Definition 4.1 as a checker: the failed conditions (empty list = feasible).

    Conditions 1-5 apply to every atom of ``status_set``; 6 to the group's rules (status
    literals of other groups read from ``gp.given``); 7 to the group's action constraints; 8 to
    every invariant, on ``conc`` of the group's own Do-actions.
    """
    return list(violations(gp, status_set, group))


def is_feasible(
    gp: GroundProgram | GroupView, status_set: Iterable[StatusAtom], group: str | None = None
) -> bool:
    """``check(...) == []``, stopping at the first violation."""
    return next(violations(gp, status_set, group), None) is None


# --------------------------------------------------------------------------- Algorithm 1 / 11


def _clashes(v: GroupView, ss: set[StatusAtom], action: str) -> bool:
    """Alg. 1 l. 11 / l. 29: ``{P a, F a} ⊆ SS`` or ``P a ∈ SS`` with Pre(a) false."""
    return ("P", action) in ss and (("F", action) in ss or action not in v.gp.pre)


def _violates_dc(v: GroupView, ss: set[StatusAtom], dc: Sequence[GroundActionConstraint]) -> bool:
    """Alg. 1 l. 14 / l. 32: Do(SS) (with other groups' ``done`` facts) violates DC."""
    done = v.done(ss)
    return any(not c.satisfied_by(done) for c in dc)


def _add_implied(ss: set[StatusAtom], atom: StatusAtom) -> list[StatusAtom]:
    """Alg. 1 l. 23-28: add SA, and P a, Do a for O a, and P a for Do a. Returns new atoms."""
    op, a = atom
    implied = {"O": [atom, ("P", a), ("Do", a)], "Do": [atom, ("P", a)]}.get(op, [atom])
    new = [s for s in implied if s not in ss]
    ss.update(new)
    return new


def closure(
    gp: GroundProgram | GroupView,
    ss: Iterable[StatusAtom],
    group: str | None = None,
    denial_constraints: Sequence[GroundActionConstraint] | None = None,
) -> StatusSet | None:
    """Algorithm 1 *Closure* (l. 1165-1210); ``None`` is ⊥.

    ``denial_constraints`` defaults to the group's denial action constraints (DC).  Lines 2-10
    close the input under conditions 1-3, lines 11-16 check conditions 4, 5 and DC, and the
    ``repeat`` loop (l. 18-37) fires the group's rules to a fixpoint, re-checking after every
    firing.  The re-checks only look at the actions whose atoms the firing added (and DC only
    when a Do atom was added): every older atom was checked before, so this is the seed's
    "there exists a" test with the same outcome.
    """
    v = _view(gp, group)
    dc = v.denials if denial_constraints is None else tuple(denial_constraints)
    cur = set(ss)
    for op, a in list(cur):  # l. 2-10: O a => P a, Do a; Do a => P a
        if op in ("O", "Do"):
            _add_implied(cur, (op, a))
    if any(_clashes(v, cur, a) for _, a in cur) or _violates_dc(v, cur, dc):  # l. 11-16
        return None
    while True:  # l. 18-37
        size = len(cur)  # SS'' := SS'
        for rule in v.rules:
            if not v.fires(rule, cur):  # l. 22
                continue
            new = _add_implied(cur, rule.head)  # l. 23-28
            if any(_clashes(v, cur, a) for _, a in new):  # l. 29-31
                return None
            if any(op == "Do" for op, _ in new) and _violates_dc(v, cur, dc):  # l. 32-34
                return None
        if len(cur) == size:  # until SS' = SS''
            return frozenset(cur)


def least_status_set(gp: GroundProgram | GroupView, group: str | None = None) -> StatusSet | None:
    """``LSS = Closure(∅)`` (Proposition 4.2, l. 1213): ⊥ (``None``) means no FSS exists,
    otherwise every FSS of the group contains it."""
    return closure(gp, frozenset(), group)


def algorithm11(
    gp: GroundProgram | GroupView,
    ss: Iterable[StatusAtom],
    group: str | None = None,
    denial_constraints: Sequence[GroundActionConstraint] | None = None,
) -> StatusSet | None:
    """Algorithm 11 *LSS* (l. 2799-2843): chapter 5's name for Algorithm 1, line for line."""
    return closure(gp, ss, group, denial_constraints)


# --------------------------------------------------------------------------- enumeration


def derived_outside(v: GroupView, ss: Iterable[StatusAtom]) -> frozenset[StatusAtom]:
    """The prohibitions of own actions outside D that the group's rules derive from ``ss``.

    docs/semantics.md lists status sets over SA(D) plus exactly these ``F a`` (a not in D);
    they are a least fixpoint because bodies may read ``forbidden a`` of such actions.
    """
    cur = set(ss)
    out: set[StatusAtom] = set()
    heads = [r for r in v.rules if r.head[0] == "F" and r.head[1] not in v.gp.actions]
    changed = True
    while changed:
        changed = False
        for rule in heads:
            if rule.head not in out and v.fires(rule, cur):
                out.add(rule.head)
                cur.add(rule.head)
                changed = True
    return frozenset(out)


def _local_options(pre: bool) -> list[tuple[str, ...]]:
    """Subsets of {F, P, O, Do} for one action that meet conditions 1-5 on their own."""
    if not pre:
        return [(), ("F",)]
    return [(), ("F",), ("P",), ("P", "Do"), ("P", "Do", "O")]


def brute_force_fss(
    gp: GroundProgram | GroupView, group: str | None = None, max_universe: int = 28
) -> list[StatusSet]:
    """Every feasible status set of the group, by enumerating subsets of SA(own D-actions).

    Each subset T (plus :func:`derived_outside` of T) is tested with :func:`check`.  Subsets that
    break one of conditions 1-5 on some action are skipped by enumerating, per action, only the
    combinations of {F, P, O, Do} meeting those conditions (they would fail ``check`` anyway).
    Raises ``ValueError`` when ``|SA(A)| > max_universe``.  Sorted by the sorted atom lists.
    """
    v = _view(gp, group)
    acts = sorted(v.actions)
    if 4 * len(acts) > max_universe:
        raise ValueError(f"|SA(A)| = {4 * len(acts)} exceeds max_universe = {max_universe}")
    found = []
    for choice in product(*(_local_options(a in v.gp.pre) for a in acts)):
        t = frozenset((op, a) for a, ops in zip(acts, choice) for op in ops)
        ss = t | derived_outside(v, t)
        if is_feasible(v, ss):
            found.append(ss)
    return sorted(found, key=sorted)


def _cas_ok(v: GroupView, lss: StatusSet, x: frozenset[str]) -> StatusSet | None:
    """The CAS test of docs/semantics.md: the least FSS with Do-set ``x``, or ``None``.

    ``C = Closure(LSS ∪ Do x)`` must not be ⊥, ``Do(C) = x``, ``x`` must satisfy every action
    constraint of the group and ``conc(x, S)`` the invariants (when S does).
    """
    c = closure(v, lss | {("Do", a) for a in x})
    if c is None or frozenset(a for op, a in c if op == "Do") != x:
        return None
    done = v.done(c)
    if any(not k.satisfied_by(done) for k in v.constraints) or next(_ic_violations(v.gp, x), None):
        return None
    return c


def cas_enumerate(gp: GroundProgram | GroupView, group: str | None = None) -> list[frozenset[str]]:
    """Every distinct Do-projection (CAS) of the group's feasible status sets, sorted.

    Candidates are the sets ``X ⊇ Do(LSS)`` of own actions with Pre true and ``F a ∉ LSS``,
    tested with :func:`_cas_ok`.  The search adds actions one at a time and prunes a branch as
    soon as ``Closure(LSS ∪ Do X)`` is ⊥: ⊥ is monotone (Alg. 1 checks only conditions every
    superset also violates), so no superset can pass.
    """
    v = _view(gp, group)
    lss = least_status_set(v)
    if lss is None:
        return []
    base = frozenset(a for op, a in lss if op == "Do")
    free = sorted(a for a in v.actions if a in v.gp.pre and ("F", a) not in lss and a not in base)
    found: list[frozenset[str]] = []

    def search(i: int, x: frozenset[str]) -> None:
        if i == len(free):
            if _cas_ok(v, lss, x) is not None:
                found.append(x)
            return
        with_a = x | {free[i]}
        if closure(v, lss | {("Do", a) for a in with_a}) is not None:
            search(i + 1, with_a)
        search(i + 1, x)

    search(0, base)
    return sorted(found, key=sorted)


# --------------------------------------------------------------------------- Algorithm 12


def _extensions(v: GroupView, c: StatusSet, fpo: frozenset[StatusAtom]) -> Iterator[StatusSet]:
    """Feasible ``C ∪ Z`` for ``Z ⊆ fpo`` (plus derived outside prohibitions), ``C`` first.

    ``Z`` is chosen action by action among the subsets (at most 8: F, P, O) that keep conditions
    1-5 for that action; any other ``Z`` fails them.
    """
    by_action: dict[str, list[StatusAtom]] = {}
    for s in sorted(fpo):
        by_action.setdefault(s[1], []).append(s)
    options = []
    for a, atoms in by_action.items():
        mine = frozenset(s for s in c if s[1] == a)
        subsets = (z for r in range(len(atoms) + 1) for z in combinations(atoms, r))
        options.append([z for z in subsets if next(_local_violations(v.gp, mine | set(z)), None) is None])
    for choice in product(*options):
        base = c | {s for group_ in choice for s in group_}
        ss = base | derived_outside(v, base)
        if is_feasible(v, ss):
            yield ss


def algorithm12(
    gp: GroundProgram | GroupView,
    group: str | None,
    tau: int | None,
    hq: Iterable[StatusAtom] | None = None,
    exhaustive: bool = False,
    *,
    project: bool = False,
) -> list[StatusSet] | None:
    """Algorithm 12, ethical status set computation (l. 2845-2888); ``None`` is ⊥.

    Lines 1-11: ``LSS_d = LSS(SS_HQ)``; if that is ⊥, fall back to ``LSS(∅)`` (⊥ again: return
    ⊥) and take ``U = SS_HQ``, else ``U = SA(A_d)``.  Lines 12-16 build ``SA-Do`` and ``SA-FPO``;
    line 17 the candidates ``LSS_d ∪ X`` (``X ⊆ SA-FPO``); the ``while`` loop (l. 18-35) inspects
    them level by level, level k adding k atoms of ``SA-Do``, and stops at the first level with a
    feasible candidate (``exhaustive=True`` goes on through every level) or at ``tau`` results
    (``tau=None``: no bound).

    The test "some element of Candidates is feasible" (l. 20) is decided without listing the
    ``2^|SA-FPO|`` sets ``X``: a level-k candidate with Do-atoms ``D`` is feasible for some ``X``
    iff ``C = Closure(LSS_d ∪ D)`` is not ⊥, ``Do(C) = Do(LSS_d) ∪ D``, ``C`` adds to ``LSS_d`` only
    atoms of ``SA_d`` (so ``C`` is itself a candidate), and ``Do(C)`` meets every action
    constraint and the invariants.  (⇒: a feasible candidate S is closed and contains the input,
    so ``C ⊆ S``, C is not ⊥ since ⊥ is monotone, ``Do(C) = Do(S)``, and C shares S's Do-set;
    ⇐: such a C meets conditions 1-6 by construction and 7-8 by the test.)  The feasible
    candidates are then ``C ∪ Z`` for the ``Z ⊆ SA-FPO`` that keep Definition 4.1, listed C
    first; ``project=True`` lists C only (one status set per CAS).

    Following docs/semantics.md, prohibitions of own actions outside D are never chosen: each
    candidate carries exactly those its rules derive (:func:`derived_outside`).
    """
    v = _view(gp, group)
    hq_set = frozenset(hq or ())
    lss = closure(v, hq_set)  # l. 2
    if lss is None:
        lss = closure(v, frozenset())  # l. 4
        if lss is None:
            return None  # l. 5
        universe = hq_set  # l. 7
    else:
        universe = status_universe(v.actions)  # l. 10
    bar_a = {a for a in v.actions if a not in v.gp.pre or ("F", a) in lss}  # l. 12
    bar_sa = {(op, a) for a in bar_a for op in ("Do", "O", "P")}  # l. 13
    sa = frozenset(s for s in universe - bar_sa - lss if not v.is_outside(s))  # l. 14
    sa_do = sorted(a for op, a in sa if op == "Do")  # l. 15
    sa_fpo = frozenset(s for s in sa if s[0] != "Do")  # l. 16
    result: list[StatusSet] = []
    base = frozenset(a for op, a in lss if op == "Do")
    for k in range(len(sa_do) + 1):  # l. 18-35, level k = |D|
        found = False
        for d in combinations(sa_do, k):
            c = _cas_ok(v, lss, base | frozenset(d))
            if c is None or not {s for s in c - lss if not v.is_outside(s)} <= sa:
                continue
            for ss in [c] if project else _extensions(v, c, sa_fpo - c):  # l. 21-25
                found = True
                result.append(ss)
                if tau is not None and len(result) >= tau:  # l. 23
                    return result
        if found and not exhaustive:
            break
    return result
