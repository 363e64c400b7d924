"""Plain-Python reference algorithms for Pareto-optimal feasible status sets (POSS).

Seed chapter 4 (``shared/seed/dissertation.txt``), sections 4.5-4.6, over an
:class:`engine.ground.GroundProgram` and a list of :class:`engine.ground.GroundObjective`, for one
group (an agent name, or ``None`` for the joint group):

- :func:`poss_baseline` -- Algorithm 2 (l. 1265-1290), any objectives;
- :func:`poss_wam` -- Algorithm 3, weakly anti-monotonic, exact (but see below);
- :func:`poss_sam` -- Algorithm 4, strongly anti-monotonic, exact (but see below);
- :func:`poss_wma` -- Algorithm 5, weakly monotonic, approximate (sample size ``tau``, seeded);
- :func:`poss_sma` -- Algorithm 6, strongly monotonic, approximate;
- :func:`pareto_front_brute_force` -- every non-dominated objective vector with its FSSs;
- :func:`check_poss` -- is a status set a POSS (Definition 4.3), else a dominating FSS;
- :func:`dominates`, :func:`monotonicity` (Definition 4.2 from weight signs and operators);
- :func:`three_colouring` -- the Theorem 4.1 reduction (Appendix B) as a ground program, as
  norm-language text and as the status set SS of the proof.

Orientation: Definition 4.3 says "higher is better".  :meth:`GroundObjective.utility` turns a
``minimize`` objective into its negation, and every comparison here is on utility vectors
(tuples, one entry per objective, in the order given).  Reported values (``values``) are in the
user's orientation.

Status sets are those of ``docs/semantics.md``: status atoms over the group's own domain actions,
plus the prohibitions of own out-of-domain actions that the group's rules derive
(:func:`engine.reference.derived_outside`), which every candidate below carries.

**Theorems 4.3/4.4 need a hypothesis the seed does not state.**  Algorithms 3 and 4 return the
best feasible set of the *first* lattice level that has one.  Anti-monotonicity only compares a
set with its supersets, so a feasible set on a higher level that contains no feasible set of
that first level can dominate the answer (see ``tests/test_pareto_reference.py::
test_wam_sam_not_exact_in_general``).  What does hold (and is tested): the answer is not
dominated by any FSS containing a feasible set of the first feasible level; in particular it is
a POSS whenever the least status set (level 0) is itself feasible -- the highway case.
"""

from __future__ import annotations

import random
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import combinations, product

from engine.ground import (
    GroundInvariant,
    GroundObjective,
    GroundProgram,
    GroundRule,
    StatusAtom,
    format_status,
)
from engine.reference import (
    GroupView,
    closure,
    conc,
    derived_outside,
    is_feasible,
    least_status_set,
    status_universe,
)

StatusSet = frozenset[StatusAtom]
Vector = tuple[int, ...]

__all__ = [
    "ReferenceTimeout",
    "PossResult",
    "PossCheck",
    "Monotonicity",
    "dominates",
    "non_dominated",
    "utilities",
    "values",
    "monotonicity",
    "flip",
    "poss_baseline",
    "poss_wam",
    "poss_sam",
    "poss_wma",
    "poss_sma",
    "ALGORITHMS",
    "pareto_front_brute_force",
    "check_poss",
    "three_colouring",
    "ThreeColouring",
    "is_three_colourable",
]


class ReferenceTimeout(TimeoutError):
    """A reference algorithm ran past its ``time_limit`` (seconds)."""


@dataclass
class PossResult:
    """The answer of one algorithm: ``status_set is None`` is ⊥ (no feasible status set)."""

    algorithm: str
    status_set: StatusSet | None
    utilities: Vector | None = None
    values: dict[str, int] | None = None
    inspected: int = 0  # candidate status sets tested for feasibility
    seconds: float = 0.0

    @property
    def cas(self) -> list[str]:
        return sorted(a for op, a in self.status_set or () if op == "Do")

    def formatted(self) -> list[str]:
        return sorted(format_status(s) for s in self.status_set or ())


@dataclass
class PossCheck:
    poss: bool
    feasible: bool
    dominating: StatusSet | None = None


# --------------------------------------------------------------------------- vectors


def utilities(objectives: Sequence[GroundObjective], ss: Iterable[StatusAtom]) -> Vector:
    """The utility vector (higher is better) of a status set."""
    s = ss if isinstance(ss, (set, frozenset)) else frozenset(ss)
    return tuple(o.utility(s) for o in objectives)


def values(objectives: Sequence[GroundObjective], ss: Iterable[StatusAtom]) -> dict[str, int]:
    """Objective values in the user's orientation (what maximize/minimize named)."""
    s = frozenset(ss)
    return {o.name: o.value(s) for o in objectives}


def dominates(u: Sequence[float], v: Sequence[float]) -> bool:
    """Definition 4.3: ``u`` is at least as good everywhere and strictly better somewhere."""
    return all(a >= b for a, b in zip(u, v, strict=True)) and any(a > b for a, b in zip(u, v))


def non_dominated(vectors: Iterable[Vector]) -> list[Vector]:
    """The distinct non-dominated vectors, sorted."""
    vs = sorted(set(vectors))
    return [v for v in vs if not any(dominates(w, v) for w in vs)]


def _pick(objectives: Sequence[GroundObjective], feasible: Iterable[StatusSet]) -> tuple[StatusSet, Vector] | None:
    """A Pareto-optimal element of ``feasible``: the lexicographically greatest utility vector
    (lexicographic maxima are non-dominated), ties broken by the sorted atom list."""
    best: tuple[StatusSet, Vector] | None = None
    for ss in feasible:
        u = utilities(objectives, ss)
        if best is None or u > best[1] or (u == best[1] and sorted(ss) < sorted(best[0])):
            best = (ss, u)
    return best


def flip(objective: GroundObjective) -> GroundObjective:
    """The same sum with the opposite orientation (the seed's monotonic variants of LSP, EMP,
    CSP are "the same ones but with a flipped sign", section 4.7)."""
    sense = "minimize" if objective.sense == "maximize" else "maximize"
    return GroundObjective(objective.name, sense, objective.terms)


# --------------------------------------------------------------------------- Definition 4.2


@dataclass(frozen=True)
class Monotonicity:
    """What Definition 4.2 guarantees for an objective from its weights' signs and operators.

    In utility orientation: all weights >= 0 makes it weakly monotonic (adding atoms never
    lowers the sum); if moreover every nonzero term is a ``Do`` atom it is strongly monotonic
    (the value is a non-decreasing function of the Do-set).  Symmetrically for <= 0 and
    anti-monotonic.  A term over F, P or O can differ between two status sets with the same
    Do-set, so it rules out the strong forms.  ``False`` means "does not follow from the signs",
    not "is not".
    """

    weakly_monotonic: bool
    strongly_monotonic: bool
    weakly_anti_monotonic: bool
    strongly_anti_monotonic: bool

    def labels(self) -> list[str]:
        names = ("weakly monotonic", "strongly monotonic", "weakly anti-monotonic", "strongly anti-monotonic")
        flags = (self.weakly_monotonic, self.strongly_monotonic, self.weakly_anti_monotonic,
                 self.strongly_anti_monotonic)
        return [n for n, f in zip(names, flags) if f]


def monotonicity(objective: GroundObjective) -> Monotonicity:
    sign = 1 if objective.sense == "maximize" else -1
    terms = [(sign * w, atom) for w, atom in objective.terms if w != 0]
    nonneg = all(w >= 0 for w, _ in terms)
    nonpos = all(w <= 0 for w, _ in terms)
    do_only = all(atom[0] == "Do" for _, atom in terms)
    return Monotonicity(nonneg, nonneg and do_only, nonpos, nonpos and do_only)


# --------------------------------------------------------------------------- common prefix


@dataclass
class _Prep:
    """Lines 1-7 shared by Algorithms 2-6 (LSS, Ā, the pruned SA)."""

    v: GroupView
    lss: StatusSet
    bar_a: frozenset[str]  # Ā: Pre false or F in LSS
    sa: frozenset[StatusAtom]  # SA(A) minus the Do/O/P atoms of Ā (LSS not removed)
    deadline: float | None
    inspected: int = 0
    tau: int = 10

    def tick(self) -> None:
        self.inspected += 1
        if (self.inspected & 63) == 0:
            self.check_deadline()

    def check_deadline(self) -> None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise ReferenceTimeout(f"gave up after {self.inspected} candidates")

    def feasible(self, t: Iterable[StatusAtom]) -> StatusSet | None:
        """``t`` plus its derived outside prohibitions, if that is feasible."""
        self.tick()
        t = frozenset(t)
        ss = t | derived_outside(self.v, t)
        return ss if is_feasible(self.v, ss) else None


def _prepare(gp: GroundProgram | GroupView, group: str | None, time_limit: float | None) -> _Prep | None:
    v = gp if isinstance(gp, GroupView) else GroupView.of(gp, group)
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    lss = least_status_set(v)  # l. 1-2
    if lss is None:
        return None  # l. 3-4
    bar_a = frozenset(a for a in v.actions if a not in v.gp.pre or ("F", a) in lss)  # l. 5
    bar_sa = {(op, a) for a in bar_a for op in ("Do", "O", "P")}  # l. 6
    sa = status_universe(v.actions) - bar_sa  # l. 7
    return _Prep(v, lss, bar_a, frozenset(sa), deadline)


def _result(name: str, objectives: Sequence[GroundObjective], found: tuple[StatusSet, Vector] | None,
            prep: _Prep | None, start: float) -> PossResult:
    seconds = time.perf_counter() - start
    if found is None:
        return PossResult(name, None, inspected=prep.inspected if prep else 0, seconds=seconds)
    ss, u = found
    return PossResult(name, ss, u, values(objectives, ss), prep.inspected, seconds)


def _view(gp: GroundProgram | GroupView, group: str | None) -> GroupView:
    return gp if isinstance(gp, GroupView) else GroupView.of(gp, group)


# --------------------------------------------------------------------------- Algorithm 2


def poss_baseline(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None = None,
                  *, time_limit: float | None = None) -> PossResult:
    """Algorithm 2 *POSS baseline*: every ``SS`` with ``LSS ⊆ SS ⊆ SA`` is tested (l. 8-11),
    literally -- ``2^|SA \\ LSS|`` candidates -- and a Pareto-optimal feasible one returned."""
    start = time.perf_counter()
    prep = _prepare(gp, group, time_limit)
    if prep is None:
        return _result("baseline", objectives, None, None, start)
    free = sorted(prep.sa - prep.lss)
    best = None
    archive: list[StatusSet] = []
    for bits in product((False, True), repeat=len(free)):
        ss = prep.feasible(prep.lss | {s for s, b in zip(free, bits) if b})
        if ss is not None:
            archive.append(ss)
            if len(archive) > 4096:  # keep memory flat: only the current best matters
                best = _pick(objectives, archive + ([best[0]] if best else []))
                archive = []
    if archive or best:
        best = _pick(objectives, archive + ([best[0]] if best else []))
    return _result("baseline", objectives, best, prep, start)


# --------------------------------------------------------------------------- Algorithms 3 and 4


def poss_wam(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None = None,
             *, time_limit: float | None = None) -> PossResult:
    """Algorithm 3 *POSS weakly-anti-monotonic*: breadth-first up the lattice from LSS, one atom
    of ``SA \\ LSS`` per level; the first level with a feasible set answers.

    Level k built by adding one atom to every set of level k-1 is exactly the k-subsets of
    ``SA \\ LSS`` on top of LSS, generated here with ``combinations`` (same sets, no duplicates)."""
    start = time.perf_counter()
    prep = _prepare(gp, group, time_limit)
    if prep is None:
        return _result("W-A-M", objectives, None, None, start)
    free = sorted(prep.sa - prep.lss)  # l. 7
    for k in range(len(free) + 1):  # l. 9-18
        level = [ss for add in combinations(free, k) if (ss := prep.feasible(prep.lss | set(add))) is not None]
        if level:
            return _result("W-A-M", objectives, _pick(objectives, level), prep, start)
    return _result("W-A-M", objectives, None, prep, start)


def poss_sam(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None = None,
             *, time_limit: float | None = None, literal: bool = False) -> PossResult:
    """Algorithm 4 *POSS strongly-anti-monotonic*: the lattice of Do-sets.

    Level k holds ``LSS ∪ X ∪ D`` for every ``X ⊆ SA-FPO`` and every k-set ``D ⊆ SA-Do``.
    ``literal=True`` lists all of them.  By default each ``D`` is decided without listing the
    ``2^|SA-FPO|`` sets X: some ``LSS ∪ X ∪ D`` is feasible iff ``C = Closure(LSS ∪ D)`` is not ⊥,
    adds no Do atom, stays inside ``SA`` and meets the action constraints and invariants (as in
    :func:`engine.reference.algorithm12`); C is then the representative.  With strongly
    anti-monotonic objectives all feasible sets with one Do-set have the same value
    (Definition 4.2 both ways), so the pick is Pareto-optimal among the level either way."""
    start = time.perf_counter()
    prep = _prepare(gp, group, time_limit)
    if prep is None:
        return _result("S-A-M", objectives, None, None, start)
    v, lss = prep.v, prep.lss
    sa = prep.sa - lss  # l. 7
    sa_do = sorted(s for s in sa if s[0] == "Do")  # l. 8
    sa_fpo = sorted(s for s in sa if s[0] != "Do")  # l. 9
    for k in range(len(sa_do) + 1):
        level: list[StatusSet] = []
        for d in combinations(sa_do, k):
            if literal:
                for bits in product((False, True), repeat=len(sa_fpo)):
                    x = {s for s, b in zip(sa_fpo, bits) if b}
                    if (ss := prep.feasible(lss | x | set(d))) is not None:
                        level.append(ss)
                continue
            prep.tick()
            c = closure(v, lss | set(d))
            if c is None or {s for s in c if s[0] == "Do"} != {s for s in lss if s[0] == "Do"} | set(d):
                continue
            if not {s for s in c - lss if not v.is_outside(s)} <= sa:
                continue
            if is_feasible(v, c):
                level.append(c)
        if level:
            return _result("S-A-M", objectives, _pick(objectives, level), prep, start)
    return _result("S-A-M", objectives, None, prep, start)


# --------------------------------------------------------------------------- Algorithms 5 and 6


class _ToInspect:
    """``ToInspect`` of Algorithms 5/6: an implicit product of per-action options (the initial,
    possibly ``2^|A|``-sized level, never materialised) plus explicitly added sets.

    ``sample(tau)`` draws ``tau`` distinct members uniformly from the union and removes them
    (``random(τ, ToInspect)`` and ``ToInspect := ToInspect \\ Candidates``)."""

    def __init__(self, fixed: frozenset[StatusAtom], options: list[list[frozenset[StatusAtom]]],
                 rng: random.Random) -> None:
        self.fixed = fixed
        self.options = [o for o in options if o]
        self.rng = rng
        self.implicit_size = 1
        for o in self.options:
            self.implicit_size *= len(o)
        self.taken: set[StatusSet] = set()  # implicit members already drawn
        self.items: list[StatusSet] = []
        self.index: dict[StatusSet, int] = {}

    def size(self) -> int:  # may exceed sys.maxsize (2^|A| initial sets): no __len__
        return self.implicit_size - len(self.taken) + len(self.items)

    def __contains__(self, ss: StatusSet) -> bool:
        # Sets built from a candidate by deleting atoms are never initial-level sets (each option
        # is a whole block: {F a} or {O a, Do a, P a}), so only the explicit part is looked up.
        return ss in self.index

    def add(self, ss: StatusSet) -> None:
        if ss not in self.index:
            self.index[ss] = len(self.items)
            self.items.append(ss)

    def _pop_explicit(self, i: int) -> StatusSet:
        ss = self.items[i]
        last = self.items.pop()
        del self.index[ss]
        if i < len(self.items):
            self.items[i] = last
            self.index[last] = i
        return ss

    def _draw_implicit(self) -> StatusSet:
        remaining = self.implicit_size - len(self.taken)
        if remaining * 4 >= self.implicit_size:  # rejection sampling while most are left
            while True:
                ss = self.fixed.union(*(self.rng.choice(o) for o in self.options))
                if ss not in self.taken:
                    break
        else:  # few left: list them (only reached when the implicit level is small)
            left = [ss for ss in (self.fixed.union(*c) for c in product(*self.options)) if ss not in self.taken]
            ss = self.rng.choice(left)
        self.taken.add(ss)
        return ss

    def sample(self, tau: int) -> list[StatusSet]:
        out = []
        while len(out) < tau and self.size():
            implicit_left = self.implicit_size - len(self.taken)
            r = self.rng.randrange(implicit_left + len(self.items))
            out.append(self._draw_implicit() if r < implicit_left else self._pop_explicit(r - implicit_left))
        return out


def _approx(name: str, prep: _Prep, objectives: Sequence[GroundObjective], todo: _ToInspect, children,
            start: float) -> PossResult:
    done: set[StatusSet] = set()
    while todo.size():  # l. 26 / l. 17
        candidates = todo.sample(prep.tau)
        prep.check_deadline()
        feasible = [ss for c in candidates if (ss := prep.feasible(c)) is not None]
        if feasible:
            return _result(name, objectives, _pick(objectives, feasible), prep, start)
        for cand in candidates:
            prep.check_deadline()
            for child in children(cand):
                if child not in todo and child not in done:
                    todo.add(child)
        done.update(candidates)
    return _result(name, objectives, None, prep, start)


def poss_wma(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None = None,
             *, tau: int = 10, seed: int = 0, time_limit: float | None = None) -> PossResult:
    """Algorithm 5 *POSS weakly-monotonic-approximate*: from the biggest possibly feasible sets
    (per action α ∉ Ā either ``{F α}`` or ``{O α, Do α, P α}``; ``F α`` for α ∈ Ā) down, ``tau``
    random candidates per round, deleting one atom at a time (O/F freely, Do without O, P
    without O and Do).  Returns a feasible set (not necessarily Pareto-optimal) or ⊥."""
    start = time.perf_counter()
    prep = _prepare(gp, group, time_limit)
    if prep is None:
        return _result("W-M-approx", objectives, None, None, start)
    prep.tau = tau
    lss = prep.lss
    fixed = lss | {("F", a) for a in prep.bar_a}  # l. 7
    options = []
    for a in sorted(prep.v.actions - prep.bar_a):  # l. 8-14
        opts = []
        if ("P", a) not in lss:
            opts.append(frozenset({("F", a)}) - lss)
        opts.append(frozenset({("O", a), ("Do", a), ("P", a)}) - lss)  # F a ∉ LSS as a ∉ Ā
        options.append(opts)
    todo = _ToInspect(fixed, options, random.Random(seed))

    def children(cand: StatusSet):
        for op, a in cand:  # l. 23-30
            if (op, a) in lss:
                continue
            if op in ("O", "F") or (op == "Do" and ("O", a) not in cand) or (
                    op == "P" and ("O", a) not in cand and ("Do", a) not in cand):
                yield cand - {(op, a)}

    return _approx("W-M-approx", prep, objectives, todo, children, start)


def poss_sma(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None = None,
             *, tau: int = 10, seed: int = 0, time_limit: float | None = None) -> PossResult:
    """Algorithm 6 *POSS strongly-monotonic-approximate*: start from ``LSS ∪ SA-DPO ∪ X``
    (``X ⊆ {F α | α ∈ Ā}``), ``tau`` random candidates per round; a child drops one ``Do α``
    (with ``O α``, with or without ``P α``, or replacing all three by ``F α``)."""
    start = time.perf_counter()
    prep = _prepare(gp, group, time_limit)
    if prep is None:
        return _result("S-M-approx", objectives, None, None, start)
    prep.tau = tau
    lss = prep.lss
    a_prime = sorted(prep.v.actions - prep.bar_a)  # l. 7
    sa_dpo = frozenset((op, a) for a in a_prime for op in ("Do", "P", "O"))  # l. 8
    # l. 9-10: X ranges over subsets of SA-F = {F a | a in Ā}; F a already in LSS adds nothing.
    options = [[frozenset(), frozenset({("F", a)})] for a in sorted(prep.bar_a) if ("F", a) not in lss]
    todo = _ToInspect(lss | sa_dpo, options, random.Random(seed))

    def children(cand: StatusSet):
        for op, a in cand:  # l. 19-25
            if op != "Do" or (op, a) in lss:
                continue
            dpo = {("Do", a), ("P", a), ("O", a)}
            yield cand - dpo
            yield cand - {("Do", a), ("O", a)}
            yield (cand | {("F", a)}) - dpo

    return _approx("S-M-approx", prep, objectives, todo, children, start)


ALGORITHMS = {
    "baseline": poss_baseline,
    "W-A-M": poss_wam,
    "S-A-M": poss_sam,
    "W-M-approx": poss_wma,
    "S-M-approx": poss_sma,
}


# --------------------------------------------------------------------------- fronts and checks


def _all_fss(v: GroupView, max_universe: int) -> list[StatusSet]:
    from engine.reference import brute_force_fss

    return brute_force_fss(v, max_universe=max_universe)


def pareto_front_brute_force(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective],
                             group: str | None = None, *, max_universe: int = 28
                             ) -> list[tuple[Vector, list[StatusSet]]]:
    """Every non-dominated utility vector with all its FSSs (brute force over every FSS),
    sorted by vector."""
    v = _view(gp, group)
    by_vector: dict[Vector, list[StatusSet]] = {}
    for ss in _all_fss(v, max_universe):
        by_vector.setdefault(utilities(objectives, ss), []).append(ss)
    return [(u, sorted(by_vector[u], key=sorted)) for u in non_dominated(by_vector)]


def check_poss(gp: GroundProgram | GroupView, objectives: Sequence[GroundObjective], group: str | None,
               status_set: Iterable[StatusAtom], *, max_universe: int = 28,
               time_limit: float | None = None) -> PossCheck:
    """Definition 4.3 for one status set.  An infeasible set is not a POSS (``dominating`` None).

    With objectives whose nonzero terms are all Do atoms, a dominating FSS is searched over
    Do-sets (:func:`dominating_cas_search`), which scales to the Theorem 4.1 instances; with
    others, over every FSS (small programs only)."""
    v = _view(gp, group)
    ss = frozenset(status_set)
    if not is_feasible(v, ss):
        return PossCheck(False, False, None)
    target = utilities(objectives, ss)
    if all(atom[0] == "Do" for o in objectives for w, atom in o.terms if w):
        better = dominating_cas_search(v, objectives, target, time_limit=time_limit)
    else:
        better = next((s for s in _all_fss(v, max_universe) if dominates(utilities(objectives, s), target)), None)
    return PossCheck(better is None, True, better)


def _arg_key(action: str) -> tuple[str, str]:
    """Sort actions by their arguments after the agent, then name: actions about one object
    (one vertex, one car) become neighbours in the search order."""
    inner = action[action.index("(") + 1:-1] if "(" in action else ""
    rest = inner.split(",", 1)[1] if "," in inner else ""
    return rest, action


def dominating_cas_search(v: GroupView, objectives: Sequence[GroundObjective], target: Vector,
                          *, time_limit: float | None = None) -> StatusSet | None:
    """A feasible status set whose Do-only objective vector dominates ``target``, or None.

    Depth-first over the group's free actions (Pre true, ``F a ∉ LSS``), each in or out of the
    Do-set X, pruning a branch when (a) ``Closure(LSS ∪ Do X)`` is ⊥ or forces an action decided
    out, (b) an invariant instance is violated in ``conc(X, S)`` and no undecided action can
    change one of its atoms (delete a positive atom S holds and X does not add, add a negated
    atom or the head), or (c) an optimistic bound on the objectives cannot dominate ``target``.
    At a leaf the closure is the least FSS with Do-set X (docs/semantics.md, CAS test)."""
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    lss = least_status_set(v)
    if lss is None:
        return None
    base = frozenset(a for op, a in lss if op == "Do")
    free = sorted((a for a in v.actions if a in v.gp.pre and ("F", a) not in lss and a not in base), key=_arg_key)
    weight: dict[str, list[tuple[int, int]]] = {}
    for i, o in enumerate(objectives):
        sign = 1 if o.sense == "maximize" else -1
        for w, (op, a) in o.terms:
            if w and op == "Do":
                weight.setdefault(a, []).append((i, sign * w))
    n = len(free)
    # optimistic remaining gain per objective from free[i:]
    gain = [[0] * len(objectives) for _ in range(n + 1)]
    for i in range(n - 1, -1, -1):
        gain[i] = list(gain[i + 1])
        for j, w in weight.get(free[i], []):
            if w > 0:
                gain[i][j] += w
    adds_after: list[set[str]] = [set() for _ in range(n + 1)]
    dels_after: list[set[str]] = [set() for _ in range(n + 1)]
    for i in range(n - 1, -1, -1):
        adds_after[i] = adds_after[i + 1] | v.gp.adds.get(free[i], frozenset())
        dels_after[i] = dels_after[i + 1] | v.gp.deletes.get(free[i], frozenset())
    check_ics = not any(ic.violated_in(v.gp.state) for ic in v.gp.invariants)
    out: set[str] = set()
    counter = [0]

    def value(done: frozenset[str]) -> list[int]:
        u = [0] * len(objectives)
        for a in done:
            for j, w in weight.get(a, []):
                u[j] += w
        return u

    def hopeless(i: int, done: frozenset[str]) -> bool:
        if not check_ics:
            return False
        state = conc(v.gp, done)
        added = set().union(*(v.gp.adds.get(a, frozenset()) for a in done))
        for ic in v.gp.invariants:
            if ic.violated_in(state):
                removable = any(p not in added and p in dels_after[i] for p in ic.pos)
                if not removable and not (ic.neg & adds_after[i]) and not (ic.head and ic.head in adds_after[i]):
                    return True
        return False

    def search(i: int, done: frozenset[str]) -> StatusSet | None:
        counter[0] += 1
        if deadline is not None and (counter[0] & 255) == 0 and time.perf_counter() > deadline:
            raise ReferenceTimeout(f"gave up after {counter[0]} nodes")
        c = closure(v, lss | {("Do", a) for a in done})
        if c is None:
            return None
        c_done = frozenset(a for op, a in c if op == "Do")
        if c_done & out or any(a not in v.actions for a in c_done):
            return None
        u = value(c_done)
        if any(u[j] + gain[i][j] < target[j] for j in range(len(target))) or all(
                u[j] + gain[i][j] == target[j] for j in range(len(target))):
            return None
        if hopeless(i, c_done):
            return None
        if i == n:
            if dominates(tuple(u), target) and is_feasible(v, c):
                return c
            return None
        a = free[i]
        if a in c_done:
            return search(i + 1, c_done)
        found = search(i + 1, c_done | {a})
        if found is not None:
            return found
        out.add(a)
        try:
            return search(i + 1, c_done)
        finally:
            out.discard(a)

    return search(0, base)


# --------------------------------------------------------------------------- Theorem 4.1


@dataclass
class ThreeColouring:
    """The reduction of Theorem 4.1's proof (Appendix B) for one graph.

    ``gp``/``objectives``: the agent program built directly (agent ``ag``, joint or per-agent
    alike); ``text``/``state``: the same as norm-language text and a state mapping for
    ``engine.load(text).solve(state, ...)``; ``ss``: the status set SS of the proof, which is a
    POSS iff the graph is *not* 3-colourable."""

    vertices: list[str]
    edges: list[tuple[str, str]]
    gp: GroundProgram
    objectives: list[GroundObjective]
    ss: StatusSet
    text: str
    state: dict[str, list[tuple]]
    agent: str = "ag"

    def ss_text(self) -> list[str]:
        return sorted(format_status(s) for s in self.ss)


COLOURS = ("c1", "c2", "c3")

THREE_COLOURING_NORMS = """\
# Theorem 4.1 (seed chapter 4, proof in Appendix B): 3-colourability reduces to "SS is not a POSS".
# The single agent is `ag`, the first argument of every action.
action dummycol_a(ag, V, c1) for vertex(V) adds dummycol(V, c1), colored(V).
action coloring_a(ag, V, C) for vertex(V), color(C) adds coloring(V, C), colored(V).
action vertex_a(ag, V) for vertex(V) adds vertex_s(V).

norm do_vertex "Do vertex_a(X) <- vertex(X)": do vertex_a(ag, X) when vertex(X).

invariant ic1: never coloring(X, C1), dummycol(Y, C2).
invariant ic2: never edge(X, Y), coloring(X, C), coloring(Y, C).
invariant ic3: never coloring(X, c1), coloring(X, c2).
invariant ic4: never coloring(X, c1), coloring(X, c3).
invariant ic5: never coloring(X, c2), coloring(X, c3).
invariant ic6: colored(X) when vertex_s(X).

objective colours "Number of Do coloring_a atoms": maximize count { done coloring_a(ag, V, C), vertex(V), color(C) }.
"""


def three_colouring(vertices: Sequence[object], edges: Sequence[tuple[object, object]]) -> ThreeColouring:
    """Build the Theorem 4.1 instance for the graph ``(vertices, edges)`` (vertex names are made
    clingo constants ``v<name>``).  Needs at least one vertex (the proof assumes one)."""
    if not vertices:
        raise ValueError("the reduction needs at least one vertex")
    name = {x: f"v{x}" for x in vertices}
    vs = [name[x] for x in vertices]
    es = sorted({(name[a], name[b]) for a, b in edges if a != b})
    ag = "ag"
    dummy = {x: f"dummycol_a({ag},{x},c1)" for x in vs}
    colouring = {(x, c): f"coloring_a({ag},{x},{c})" for x in vs for c in COLOURS}
    vertex_a = {x: f"vertex_a({ag},{x})" for x in vs}
    actions = frozenset([*dummy.values(), *colouring.values(), *vertex_a.values()])
    adds = {dummy[x]: frozenset({f"dummycol({x},c1)", f"colored({x})"}) for x in vs}
    adds |= {colouring[x, c]: frozenset({f"coloring({x},{c})", f"colored({x})"}) for x in vs for c in COLOURS}
    adds |= {vertex_a[x]: frozenset({f"vertex_s({x})"}) for x in vs}
    state = frozenset([f"vertex({x})" for x in vs] + [f"edge({a},{b})" for a, b in es]
                      + [f"color({c})" for c in COLOURS])
    invariants: list[GroundInvariant] = []
    invariants += [GroundInvariant("ic1", frozenset({f"coloring({x},{c})", f"dummycol({y},c1)"}))
                   for x in vs for c in COLOURS for y in vs]
    invariants += [GroundInvariant("ic2", frozenset({f"edge({a},{b})", f"coloring({a},{c})", f"coloring({b},{c})"}))
                   for a, b in es for c in COLOURS]
    for n, (c, d) in zip(("ic3", "ic4", "ic5"), (("c1", "c2"), ("c1", "c3"), ("c2", "c3"))):
        invariants += [GroundInvariant(n, frozenset({f"coloring({x},{c})", f"coloring({x},{d})"})) for x in vs]
    invariants += [GroundInvariant("ic6", frozenset({f"vertex_s({x})"}), head=f"colored({x})") for x in vs]
    gp = GroundProgram(
        actions=actions,
        pre=actions,
        rules=tuple(GroundRule("do_vertex", ("Do", vertex_a[x]), (), (("X", x),)) for x in vs),
        invariants=tuple(invariants),
        state=state,
        adds=adds,
        deletes={},
    )
    objective = GroundObjective("colours", "maximize", tuple((1, ("Do", colouring[x, c])) for x in vs for c in COLOURS))
    ss = frozenset({("Do", vertex_a[x]) for x in vs} | {("P", vertex_a[x]) for x in vs}
                   | {("Do", dummy[x]) for x in vs} | {("P", dummy[x]) for x in vs})
    state_map: dict[str, list[tuple]] = {
        "vertex": [(x,) for x in vs],
        "edge": [(a, b) for a, b in es],
        "color": [(c,) for c in COLOURS],
    }
    return ThreeColouring(vs, es, gp, [objective], ss, THREE_COLOURING_NORMS, state_map, ag)


def is_three_colourable(vertices: Sequence[object], edges: Sequence[tuple[object, object]]) -> bool:
    """Brute-force backtracking colouring check (independent of the reduction)."""
    vs = list(vertices)
    adj: dict[object, set[object]] = {x: set() for x in vs}
    for a, b in edges:
        if a == b:
            return False
        adj[a].add(b)
        adj[b].add(a)
    colour: dict[object, int] = {}

    def go(i: int) -> bool:
        if i == len(vs):
            return True
        x = vs[i]
        for c in range(3):
            if all(colour.get(y) != c for y in adj[x]):
                colour[x] = c
                if go(i + 1):
                    return True
                del colour[x]
        return False

    return go(0)

