"""Why an agent has no feasible status set, answered by clingo on one grounding each:

* :func:`minimal_clashes`: minimal sets of norms, action constraints and invariants that clash.
  The program is compiled *guarded* (every rule of an item reads its own external atom
  ``_on(name)``, :func:`engine.compiler.compile_file`), grounded once with the state, and solved
  under the assumptions "every item on". clasp's unsatisfiable core names items that cannot all
  be on; deletion over the core's members only (each a solve under assumptions on the same
  ground program, the rest switched off) shrinks it to a minimal one: with its members alone the
  agent is infeasible, and leaving out any one of them makes it feasible. Further clashes are
  searched with the earlier ones switched off, so the sets reported are disjoint.
* :func:`smallest_repairs`: the smallest changes to the state (facts removed and facts added)
  that make the agent feasible, by one optimisation: each state fact is a choice that costs 1
  when dropped, each candidate addition a choice that costs 1 when added, ``#minimize``, every
  optimal change enumerated (projected on the choices). Candidate additions are facts of the
  predicates the rule set reads and no definition derives (the declared ``fact`` vocabulary
  when there is one, with its argument types), over the constants of the state and the rule
  set, at most ``max_additions`` of them, whole predicates cheapest first.

Both keep the request's limits (a :class:`engine.limits.Budget`: time, ground rules; default the
program's limits). The engine knows nothing of the domain:
items are named by the rule set, facts are the state's.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Callable, Iterable

import clingo

from engine import limits, solver
from engine.compiler import GUARD, GUARDED_KINDS, JOINT, compile_file, guard_owners, meta_parts
from engine.facts import read_facts, state_to_text
from engine.language import ast
from engine.limits import Budget

MAX_CLASHES = 5  # minimal clashes reported at most
MAX_CLASH_SEARCHES = 50  # cores tried while looking for further clashes (each a few solves)
MAX_REPAIRS = 10  # optimal state changes listed at most
MAX_ADDITIONS = 2_000  # candidate facts the repair search may add (whole predicates, cheapest first)

# In `one` mode the solver reads a bottom least status set off the grounder (a fact there).
# With guards, or with state facts that are choices, the LSS is no longer decided by grounding,
# so a bottom LSS has to fail the search itself.
BOTTOM_FAILS = ":- _lss_bot(G,_), _active(G)."
BUILTIN_STATUS = {("done", 1), ("permitted", 1), ("forbidden", 1), ("obligatory", 1)}


def _parts(has_status_rules: bool) -> list[str]:
    """The CAS encoding, one group switched on by its external (see encodings/fss.lp)."""
    return ["lss", "cas"] + (["cas_closure"] if has_status_rules else []) + ["one"]


def _switch_on(control: clingo.Control, group: str) -> None:
    control.assign_external(clingo.Function("_active", [clingo.parse_term(group)]), True)


def _unsatisfiable(control: clingo.Control, assumptions: list, budget: Budget, doing: str) -> list[int] | None:
    """The unsatisfiable core (program literals of ``assumptions``) or None when satisfiable;
    waits within the budget's time."""
    with control.solve(assumptions=assumptions, async_=True) as handle:
        if not limits.wait_solved(handle, budget.deadline):
            handle.cancel()
            budget.check(doing)
        if handle.get().satisfiable:
            return None
        return list(handle.core())


# ---------------------------------------------------------------- clashes


@dataclass
class GuardedProgram:
    """A guarded program ground once with a state, one group switched on. ``clash(on)`` solves
    with exactly the items ``on`` switched on."""

    control: clingo.Control
    literals: dict[str, int]  # item name -> program literal of its guard, in file order
    budget: Budget

    def clash(self, on: Iterable[str]) -> list[str] | None:
        """None when the agent is feasible with exactly these items, else the items on in an
        unsatisfiable core (in file order)."""
        on = set(on)
        assumptions = [(literal if name in on else -literal) for name, literal in self.literals.items()]
        core = _unsatisfiable(self.control, assumptions, self.budget, "searching a clashing set")
        if core is None:
            return None
        used = set(core)
        return [name for name, literal in self.literals.items() if literal in used and name in on]


def guarded_program(program, state, group: str, joint: bool, budget: Budget) -> GuardedProgram:
    compiled = compile_file(program.normfile, program.table, joint, guarded=True)
    grounded = solver.ground(meta_parts(), compiled, state, _parts(compiled.has_status_rules),
                             [] if joint else [group], project=False, extra=BOTTOM_FAILS, budget=budget)
    control = grounded.control
    control.configuration.solve.models = 1  # one model answers "feasible"; the default enumerates all
    _switch_on(control, JOINT if joint else group)
    literals = {}
    for name in compiled.guards:
        atom = clingo.Function(GUARD, [clingo.Function(name)])
        control.assign_external(atom, None)  # free: the assumptions of each solve decide it
        literals[name] = control.symbolic_atoms[atom].literal
    return GuardedProgram(control, literals, budget)


def minimal_clashes(program, state, group: str, joint: bool = False, budget: Budget | None = None,
                    max_clashes: int = MAX_CLASHES,
                    progress: Callable[[int, int], None] = lambda done, total: None) -> list[list[str]]:
    """Minimal clashing sets of item names (each in file order; [] when the agent is feasible),
    at most ``max_clashes``: :func:`search_clashes` on the guarded program of this state."""
    guarded = guarded_program(program, state, group, joint, budget or Budget(program.limits))
    return search_clashes(guarded, max_clashes, progress)


def search_clashes(guarded: GuardedProgram, max_clashes: int = MAX_CLASHES,
                   progress: Callable[[int, int], None] = lambda done, total: None) -> list[list[str]]:
    """The first clash comes from the core with every item on; each further one from a core
    with members of those found switched off (breadth first: every clash is found when items
    are monotone, the search is not cut short and ``max_clashes`` is not reached); the search
    stops after ``MAX_CLASH_SEARCHES`` such tries."""
    everything = set(guarded.literals)
    found: list[list[str]] = []
    frontier: list[frozenset[str]] = [frozenset()]  # sets of items switched off, to try
    tried: set[frozenset[str]] = set()
    while frontier and len(found) < max_clashes and len(tried) < MAX_CLASH_SEARCHES:
        off = frontier.pop(0)
        if off in tried:
            continue
        tried.add(off)
        core = guarded.clash(everything - off)
        if core is None:
            continue
        clash = shrink(guarded, core, progress)
        if not clash:
            break  # infeasible with nothing on: no item to blame
        if clash not in found:
            found.append(clash)
        # each clash not yet found misses some member of this one: switch each off in turn
        frontier += [off | {member} for member in clash]
    return found


def shrink(guarded: GuardedProgram, core: list[str],
           progress: Callable[[int, int], None] = lambda done, total: None) -> list[str]:
    """Deletion over the core's members: each left out in turn stays out while the rest still
    clash (the rest's own core replaces it, which skips members it does not need). Repeated
    until no member can be left out: an invariant the state violates switches condition 8 off,
    so leaving out one member can make another one needed again (items are not monotone)."""
    kept = list(core)
    while True:
        before = list(kept)
        for done, member in enumerate(before, start=1):
            progress(done, len(before))
            if member not in kept:
                continue
            smaller = guarded.clash(m for m in kept if m != member)
            if smaller is not None:
                kept = [m for m in kept if m in smaller]
        if kept == before:
            return kept


def with_only(program, names: Iterable[str]):
    """The program with only these norms, constraints and invariants (and the definitions they
    own, :func:`engine.compiler.guard_owners`); everything else kept. What the guards mean."""
    from dataclasses import replace

    from engine.program import Program

    names, owners = set(names), guard_owners(program.normfile)
    items = tuple(i for i in program.normfile.items if id(i) not in owners or owners[id(i)] in names)
    trimmed = Program(replace(program.normfile, items=items), program.table, program.origin)
    trimmed.limits = program.limits
    return trimmed


def reference_clash(program, state, group: str, joint: bool = False, fixpoint: bool = True) -> list[str]:
    """The reference answer (tests, benchmarks/why_infeasible.py): one minimal clashing set by
    deletion on the rule set itself, each item left out in turn and kept out while the agent
    stays infeasible, a fresh program and solve per item: what ``--why-infeasible`` did before
    cores (one pass: ``fixpoint=False``), plus passes until none leaves anything out. Assumes
    the agent is infeasible with every item."""
    def feasible(names: list[str]) -> bool:
        answer = with_only(program, names).solve(state, mode="cas", agents=None if joint else [group],
                                                 joint=joint, limit=1)
        return answer.agents[JOINT if joint else group].feasible

    kept = [item.name for item in program.normfile.items if isinstance(item, GUARDED_KINDS)]
    while True:  # passes until none leaves anything out (items are not monotone: see shrink)
        before = list(kept)
        for name in before:
            trial = [n for n in kept if n != name]
            if name in kept and not feasible(trial):
                kept = trial
        if kept == before or not fixpoint:
            return kept


# ---------------------------------------------------------------- repairs


@dataclass(frozen=True)
class Change:
    remove: tuple[str, ...]
    add: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.remove) + len(self.add)

    def text(self) -> str:
        return ", ".join([f"- {f}" for f in self.remove] + [f"+ {f}" for f in self.add]) or "no change"


@dataclass
class Repairs:
    changes: list[Change] = field(default_factory=list)  # every optimal change (up to the cap)
    complete: bool = True  # False: more optimal changes exist than listed
    notes: list[str] = field(default_factory=list)  # how the additions were bounded


def smallest_repairs(program, state, group: str, joint: bool = False, budget: Budget | None = None,
                     max_repairs: int = MAX_REPAIRS, max_additions: int = MAX_ADDITIONS) -> Repairs:
    """The smallest changes to the state (facts removed, candidate facts added) after which the
    group is feasible and still has an action."""
    facts = list(dict.fromkeys(read_facts(state_to_text(state))))
    additions, notes = candidate_additions(program, facts, max_additions)
    compiled = program.compiled(joint)
    text = _repair_program(facts, additions, JOINT if joint else group)
    budget = budget or Budget(program.limits)
    grounded = solver.ground(meta_parts(), compiled, None, _parts(compiled.has_status_rules),
                             [] if joint else [group], project=True, extra=text, budget=budget)
    control = grounded.control
    _switch_on(control, JOINT if joint else group)
    control.configuration.solve.opt_mode = "optN"
    control.configuration.solve.models = 0
    repairs = Repairs(notes=notes)
    for model in limits.models(control, budget, "searching the smallest state change"):
        if not model.optimality_proven:
            continue
        if len(repairs.changes) == max_repairs:
            repairs.complete = False
            break
        repairs.changes.append(_change_of(model, facts, additions))
    repairs.changes.sort(key=lambda c: (c.remove, c.add))  # clasp's order is no order for people
    return repairs


def _repair_program(facts: list[clingo.Symbol], additions: list[clingo.Symbol], group: str) -> str:
    lines = [f"{{ _repair_keep({i}) }}. {fact} :- _repair_keep({i})." for i, fact in enumerate(facts)]
    lines += [f"{{ _repair_add({j}) }}. {fact} :- _repair_add({j})." for j, fact in enumerate(additions)]
    lines += [
        f"_repair_fact(0..{len(facts) - 1})." if facts else "",
        "#defined _repair_fact/1. #defined _repair_keep/1. #defined _repair_add/1.",
        "#minimize { 1,keep,I : _repair_fact(I), not _repair_keep(I) ; 1,add,J : _repair_add(J) }.",
        # a change that leaves the group without any action repairs nothing
        f"_repair_acts :- _act({group},_).",
        ":- not _repair_acts.",
        BOTTOM_FAILS,
        "#project _repair_keep/1. #project _repair_add/1.",
        "#show _repair_keep/1. #show _repair_add/1.",
    ]
    return "\n".join(lines)


def _change_of(model: clingo.Model, facts: list[clingo.Symbol], additions: list[clingo.Symbol]) -> Change:
    kept, added = set(), []
    for symbol in model.symbols(shown=True):
        index = symbol.arguments[0].number
        if symbol.name == "_repair_keep":
            kept.add(index)
        else:
            added.append(index)
    return Change(tuple(str(f) for i, f in enumerate(facts) if i not in kept),
                  tuple(sorted(str(additions[j]) for j in added)))


# ---------------------------------------------------------------- candidate additions


def candidate_additions(program, facts: list[clingo.Symbol], cap: int) -> tuple[list[clingo.Symbol], list[str]]:
    """Facts that could be added, and a line on how they were bounded."""
    domains = _domains(program, facts)
    per_predicate = []
    for signature, types in sorted(_read_predicates(program).items()):
        values = [domains.get(t or "any", []) for t in types]
        count = 1
        for v in values:
            count *= len(v)
        per_predicate.append((count, signature, values))
    present = set(facts)
    chosen: list[clingo.Symbol] = []
    searched, skipped = [], []
    for count, (name, arity), values in sorted(per_predicate):
        if len(chosen) + count > cap:
            skipped.append(f"{name}/{arity} ({count:,})")
            continue
        searched.append(f"{name}/{arity}")
        chosen += [atom for atom in (clingo.Function(name, list(args)) for args in itertools.product(*values))
                   if atom not in present]
    source = "the declared facts" if program.table.facts else "the predicates the rule set reads and none defines"
    note = (f"additions searched over {source}, with the constants of the state and the rule set: "
            f"{len(chosen):,} candidates" + (f" ({', '.join(searched)})" if searched else ""))
    if skipped:
        note += f"; not over {', '.join(skipped)}: past the cap of {cap:,} candidates"
    return chosen, [note]


def _read_predicates(program) -> dict[tuple[str, int], tuple[str | None, ...]]:
    """State predicates a repair may add, with the type of each argument (None: any)."""
    table = program.table
    if table.facts:
        return {sig: tuple(arg.type for arg in decl.args) for sig, decl in table.facts.items()}
    return {sig: (None,) * sig[1] for sig in table.predicates
            if sig not in table.defined and sig not in BUILTIN_STATUS}


def _domains(program, facts: list[clingo.Symbol]) -> dict[str, list[clingo.Symbol]]:
    """The constants of the state (fact arguments) and of the rule set, by declared type."""
    from engine.compiler import _all_terms

    values = {arg for fact in facts for arg in fact.arguments}
    params = program.table.params
    for item in program.normfile.items:
        for term in _all_terms(item):
            if isinstance(term, ast.Const) and term.name not in params:
                values.add(clingo.Function(term.name))
            elif isinstance(term, ast.Num) and term.value.denominator == 1:
                values.add(clingo.Number(int(term.value)))
    ordered = sorted(values)
    kinds = {"int": clingo.SymbolType.Number, "string": clingo.SymbolType.String,
             "symbol": clingo.SymbolType.Function}
    by_type = {name: [v for v in ordered if v.type == kind] for name, kind in kinds.items()}
    by_type["any"] = ordered
    return by_type
