"""The public face of the engine: ``load`` a norm file, ``solve`` it on states."""

from __future__ import annotations

import functools
import numbers
import re
import time
from dataclasses import asdict, dataclass, field, replace
from datetime import date, datetime
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping

import clingo

from engine import metadata, solver
from engine.compiler import (
    CONST_OP,
    JOINT,
    Compiled,
    RuleInfo,
    check_numbers,
    compile_file,
    meta_encoding,
    meta_parts,
)
from engine.diagnostics import (DEFAULT_MAX_FRONT, DEFAULT_MAX_STATUS_SETS, LimitExceeded, OutsideFragment,
                                RequestError, SolveLimitError, StatusSetError, UnknownAgentError)
from engine.exceptions import compile_exceptions
from engine.facts import State, _is_iterable, read_term, reserved_hint, state_to_text
from engine.limits import Budget, Limits, check_rule_text_size, file_bound
from engine.ground import (
    GroundActionConstraint,
    GroundInvariant,
    GroundProgram,
    GroundRule,
    format_status,
    parse_status,
)
from engine.language import ast
from engine.language.checks import SymbolTable, check
from engine.language.parser import parse_file, parse_source
from engine.vocabulary import is_reserved

MODES = ("lss", "cas", "full", "poss", "front")
PARETO_MODES = ("poss", "front")
BACKENDS = ("clingo", "vectorised", "auto")

CONDITIONS = {
    1: "O a => P a",
    2: "O a => Do a",
    3: "Do a => P a",
    4: "P a => not F a",
    5: "P a => Pre(a) holds",
    6: "closed under the rules",
    7: "Do-set satisfies the action constraints",
    8: "conc(Do-set, S) satisfies the invariants",
}


@dataclass
class AgentAnswer:
    """One agent's (or the joint group's) answer. Lists are sorted; ``lss`` is None for ⊥."""

    feasible: bool
    lss: list[str] | None
    cas: list[list[str]] = field(default_factory=list)
    status_sets: list[list[str]] = field(default_factory=list)
    reason: str | None = None
    complete: bool = True
    # With explain=True: for each status atom of the LSS, the norms (and bindings) behind it.
    sources: dict[str, list[str]] | None = None
    # With explain=True, the same as data: status atom -> [{"rule", "kind", "title", "file",
    # "line", "bindings", "via"}] (engine.explain reads it; `solve --format json` prints it).
    provenance: dict[str, list[dict[str, Any]]] | None = None
    # Pareto modes: {"status_set", "cas", "objectives", "optimal"} and the front's points.
    poss: dict[str, Any] | None = None
    front: list[dict[str, Any]] | None = None


@dataclass
class Answer:
    mode: str
    agents: dict[str, AgentAnswer]

    def __getitem__(self, agent: str) -> AgentAnswer:
        return self.agents[agent]

    def to_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "agents": {name: asdict(a) for name, a in self.agents.items()}}


@dataclass(frozen=True)
class Violation:
    condition: int
    atoms: tuple[str, ...]
    source: str | None
    message: str

    def __str__(self) -> str:
        return self.message


@dataclass
class PossCheck:
    """Is a status set a POSS? If feasible but not, ``dominating`` is a better FSS."""

    poss: bool
    feasible: bool
    agent: str
    objectives: dict[str, Any]
    violations: list[Violation]
    dominating: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"poss": self.poss, "feasible": self.feasible, "agent": self.agent,
                "objectives": self.objectives, "dominating": self.dominating,
                "violations": [asdict(v) | {"atoms": list(v.atoms)} for v in self.violations]}


@dataclass
class CheckResult:
    feasible: bool
    violations: list[Violation]
    agent: str

    def to_dict(self) -> dict[str, Any]:
        return {"feasible": self.feasible, "agent": self.agent,
                "violations": [asdict(v) | {"atoms": list(v.atoms)} for v in self.violations]}


@dataclass(frozen=True)
class NormInfo:
    """One norm of a program (``Program.norms``): its name, modality (``F``, ``P``, ``O``,
    ``Do``) and the predicate of the action it speaks about."""

    name: str
    op: str
    action: str


class Program:
    """A parsed, checked norm file; compiled lazily per mode and cached."""

    def __init__(self, normfile: ast.NormFile, table: SymbolTable, origin: str) -> None:
        self.normfile = normfile
        self.table = table
        self.origin = origin
        self._compiled: dict[bool, Compiled] = {}
        self._vectorised: Any = None
        self.limits = Limits()  # the bounds of every request unless one names its own

    # ------------------------------------------------------------ introspection
    @functools.cached_property
    def _declared_agents(self) -> frozenset[str]:
        """Agents named as constants (not params) in the first argument of an action declaration."""
        heads = (a.head for a in self.normfile.of_type(ast.Action))
        return frozenset(h.args[0].name for h in heads
                         if h.args and isinstance(h.args[0], ast.Const) and h.args[0].name not in self.table.params)

    @property
    def params(self) -> dict[str, Fraction]:
        return dict(self.table.params)

    def counts(self) -> dict[str, int]:
        kinds = {"actions": ast.Action, "norms": ast.Norm, "constraints": ast.Constraint,
                 "invariants": ast.Invariant, "definitions": ast.Define, "objectives": ast.Objective,
                 "params": ast.Param}
        return {name: len(self.normfile.of_type(kind)) for name, kind in kinds.items()}

    def norms(self) -> list[NormInfo]:
        """The program's norms in file order: name, modality and the head action's predicate."""
        return [NormInfo(n.name, n.op, n.action.name) for n in self.normfile.of_type(ast.Norm)]

    def vectorised(self) -> Any:
        """The vectorised backend of this program (:class:`engine.Vectorised`, built once and
        kept): the CAS test evaluated with numpy, for the fragment its docstring states. Raises
        :class:`engine.OutsideFragment` for a program outside it."""
        if self._vectorised is None:
            from engine.vectorised import Vectorised

            self._vectorised = Vectorised(self)
        return self._vectorised

    def objective_kinds(self) -> dict[str, str | None]:
        """Definition 4.2 property of each objective as optimised, when the weights' signs prove it."""
        from engine.pareto import monotonicity

        return {o.name: monotonicity(o, self.table.params) for o in self.normfile.of_type(ast.Objective)}

    def compiled(self, joint: bool = False) -> Compiled:
        if joint not in self._compiled:
            self._compiled[joint] = compile_file(self.normfile, self.table, joint)
        return self._compiled[joint]

    def asp(self, joint: bool = False, with_meta: bool = False) -> str:
        """The generated ASP program, as clingo runs it."""
        text = self.compiled(joint).text()
        return meta_encoding() + "\n" + text if with_meta else text

    @cached_property
    def _meta(self) -> dict[str, str]:
        return meta_parts()

    def rule_info(self, rid: str, joint: bool = False) -> RuleInfo | None:
        return self.compiled(joint).info.get(rid)

    # ------------------------------------------------------------ solving
    def solve(self, state: State | None = None, mode: str = "cas", agents: Iterable[str] | None = None,
              limit: int | None = None, joint: bool = False,
              max_status_sets: int = DEFAULT_MAX_STATUS_SETS, explain: bool = False,
              choose: str | None = None, time_limit: float | None = None, all_front: bool = False,
              max_front: int = DEFAULT_MAX_FRONT, limits: Limits | None = None) -> Answer:
        """Answer ``mode`` for each agent (default: every agent with actions).

        lss, cas, full: Definition 4.1; poss: one Pareto-optimal FSS (anytime within
        ``time_limit`` seconds per agent; with ``choose``, the front is computed and one point
        chosen); front: every non-dominated objective vector with a representative FSS
        (``all_front``: every FSS on the front).

        ``limits`` (default ``self.limits``; ``time_limit`` overrides its time) bound the
        request: past the time limit (outside the Pareto modes) or the ground-rule bound it
        raises :class:`engine.LimitExceeded`; mode cas lists at most ``max_answers`` CASs per
        agent, with ``complete`` False when more exist."""
        limits = self._limits(limits, time_limit)
        if mode not in MODES:
            raise RequestError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        _check_count("limit", limit)
        _check_count("max_status_sets", max_status_sets)
        if choose is not None:
            from engine.pareto import check_choice

            check_choice(choose)
        if mode in PARETO_MODES:
            return self._pareto(state, mode, agents, joint, explain, choose, limits, all_front,
                                max_front, max_status_sets)
        compiled = self.compiled(joint)
        wanted = [] if joint else [_agent_text(a) for a in _listed(agents, "agents")]
        one_at_a_time = mode == "full" or limit is not None
        parts = _parts(mode, one_at_a_time, compiled.has_status_rules)
        # One enumeration for all: the least status sets first, the rest by solve_focus (which
        # may solve many groups in batches, grounding "one" in place of "focus").
        grounded = solver.ground(self._meta, compiled, state, parts + ([] if one_at_a_time else ["one"]), wanted,
                                 project=mode != "cas",  # cas shows every choice atom (_do, _focus)
                                 budget=Budget(limits), now=None if one_at_a_time else ["lss"])
        _refuse_unknown_agents(grounded.control, wanted, self._declared_agents)
        solver.read_lss(grounded, sources=explain)
        if not one_at_a_time and not solver.solve_focus(grounded, limits.max_answers, rest=parts[1:]):
            # A group has more answers than the cap: answer one group at a time, each capped (lss
            # needs one model per group to know it is feasible).
            return self.solve(state, mode, agents, 1 if mode == "lss" else limits.max_answers, joint,
                              max_status_sets, explain, limits=limits)
        targets = [JOINT] if joint else (wanted or grounded.groups)
        checks = {} if one_at_a_time else self._check_infeasible(grounded, compiled, targets)
        answers = {g: self._answer(grounded, compiled, g, mode, limit, max_status_sets, state, one_at_a_time,
                                   checks.get(g))
                   for g in targets}
        if explain:
            for group, answer in answers.items():
                answer.sources = _sources(grounded.fired.get(group, []), compiled)
                answer.provenance = _provenance(grounded.fired.get(group, []), compiled)
        return Answer(mode, answers)

    def which_cas(self, state: State | None = None, agents: Iterable[str] | None = None,
                  candidates: Mapping[str, Iterable[Iterable[str]]] | None = None,
                  limits: Limits | None = None, backend: str = "clingo") -> dict[str, list[list[str]]]:
        """Which candidate action sets are concurrent action sets (Definition 4.1), per agent.

        ``candidates`` maps agents to action sets (action texts). Without it, each agent of
        ``agents`` (default: every agent with actions) gets the empty set and every single
        action of its domain: what an action mask over single actions needs. Returns, per agent,
        the candidates that are CASs, each sorted, in the order given (default: the empty set
        first, then the actions in sorted order).

        Without status literals in rule bodies this is decided by grounding alone, with no
        search (encodings/fss.lp, part cand); otherwise ``solve(mode="cas")``'s answer is
        filtered.

        ``backend``: ``"clingo"`` (default), ``"vectorised"`` (:meth:`vectorised`: no clingo call,
        states as a mapping, limits not applied; :class:`engine.OutsideFragment` outside its
        fragment) or ``"auto"`` (vectorised where it applies, clingo otherwise). All answer alike
        (tests/test_differential.py)."""
        if backend not in BACKENDS:
            raise RequestError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        explicit = _explicit_candidates(candidates)
        wanted = list(explicit) if explicit is not None else [_agent_text(a) for a in _listed(agents, "agents")]
        if backend != "clingo":
            try:
                return self.vectorised().which_cas(state, wanted or None, explicit)
            except OutsideFragment:
                if backend == "vectorised":
                    raise
        compiled = self.compiled(False)
        if compiled.has_status_rules:
            return self._which_cas_by_search(state, wanted, explicit, self._limits(limits))
        grounded = solver.ground(self._meta, compiled, state, ["lss", "cand"], wanted,
                                 extra=_candidate_facts(explicit, wanted), budget=Budget(self._limits(limits)))
        return _cas_answer(grounded.control, explicit, wanted)

    def session(self, limits: Limits | None = None) -> Any:
        """An :class:`engine.session.Session`: ``which_cas`` over a sequence of states (an RL
        episode), grounding less per state than :meth:`which_cas` and answering the same."""
        from engine.session import Session

        return Session(self, limits)

    def _which_cas_by_search(self, state: State | None, wanted: list[str],
                             explicit: dict[str, list[list[str]]] | None,
                             limits: Limits) -> dict[str, list[list[str]]]:
        try:
            answer = self.solve(state, mode="cas", agents=wanted or None, limits=limits)
            unknown: list[str] = []
        except UnknownAgentError as refused:
            # The grounding path (no status literals in bodies) answers an agent nothing names,
            # a drone gone from the state, as one with no action: the empty set alone. So here.
            unknown = refused.agents
            known = [g for g in wanted if g not in unknown]
            answer = self.solve(state, mode="cas", agents=known, limits=limits) if known else Answer("cas", {})
        out = {g: [[]] if explicit is None else [c for c in explicit[g] if not c] for g in unknown}
        for group, a in answer.agents.items():
            if not a.complete:  # a CAS beyond the cap could be one of the candidates
                raise LimitExceeded(f"agent {group} has more than {limits.max_answers:,} CASs; "
                                    "raise max_answers to decide the candidates",
                                    bound="max_answers", limit=limits.max_answers)
            if explicit is None:
                out[group] = [c for c in a.cas if len(c) <= 1]
            else:
                have = {tuple(c) for c in a.cas}
                out[group] = [c for c in explicit[group] if tuple(c) in have]
        return {g: out[g] for g in wanted} if unknown else out

    def _check_infeasible(self, grounded: solver.Grounded, compiled: Compiled,
                          targets: list[str]) -> dict[str, list[clingo.Symbol]]:
        """The check of every group without a model (and without a ⊥ LSS) against its LSS, in one
        more grounding step of the request's control (empty: checked one by one afresh)."""
        infeasible = {g: grounded.lss.get(g, set()) for g in targets
                      if not grounded.bottom.get(g) and not grounded.models.get(g)}
        return solver.check_in_place(grounded, self._meta, compiled, infeasible) or {}

    def _answer(self, grounded: solver.Grounded, compiled: Compiled, group: str, mode: str,
                limit: int | None, max_sets: int, state: State | None, one_at_a_time: bool,
                checked: list[clingo.Symbol] | None = None) -> AgentAnswer:
        if grounded.bottom.get(group):
            return AgentAnswer(False, None, reason=self._explain_bottom(grounded, compiled, group))
        lss = grounded.lss.get(group, set())
        lss_out = sorted(format_status(a) for a in lss)
        complete = True
        if not one_at_a_time:
            models = grounded.models.get(group, [])
        elif mode == "full":
            cap = max_sets if limit is None else min(limit, max_sets)
            models, complete = solver.enumerate_group(grounded, group, limit=cap)
            if not complete and (limit is None or limit > max_sets):
                raise SolveLimitError(
                    f"agent {group} has more than {max_sets} feasible status sets; "
                    "use --mode cas, give --limit, or raise --max-status-sets")
        else:
            models, complete = solver.enumerate_group(grounded, group, limit=limit)
        if not models:
            return self._infeasible(compiled, group, lss, state, grounded.budget, checked)
        answer = AgentAnswer(True, lss_out, complete=complete)
        if mode == "cas":
            answer.cas = sorted(sorted(action for op, action in m if op == "Do") for m in models)
        elif mode == "full":
            answer.status_sets = sorted(sorted(format_status(a) for a in m) for m in models)
        return answer

    # ------------------------------------------------------------ ground programs
    def ground(self, state: State | None = None, joint: bool = False,
               limits: Limits | None = None) -> GroundProgram:
        """The ground program of a state, for the plain-Python reference algorithms."""
        compiled = self.compiled(joint)
        if compiled.ground_unsupported:
            raise SolveLimitError("the reference ground program cannot represent this file: "
                                  + "; ".join(compiled.ground_unsupported))
        budget = Budget(self._limits(limits))
        grounded = solver.ground(self._meta, compiled, state, ["ground"], budget=budget)
        shown = solver.first_model(grounded.control, budget, "reading the ground program")
        return _ground_program(shown, compiled)

    def _limits(self, limits: Limits | None, time_limit: float | None = None) -> Limits:
        """The bounds of one request: its own, else the program's; ``time_limit`` overrides."""
        if limits is not None and not isinstance(limits, Limits):
            raise RequestError(f"limits must be an engine.Limits, not {type(limits).__name__}")
        return (limits or self.limits).with_time_limit(time_limit)

    # ------------------------------------------------------------ Pareto
    def _pareto(self, state, mode, agents, joint, explain, choose, limits, all_front, max_front,
                max_sets) -> Answer:
        from engine import pareto

        compiled = self.compiled(joint)
        if not compiled.objectives:
            raise SolveLimitError(f"mode {mode} needs objectives, and {self.origin} declares none")
        wanted = [] if joint else [_agent_text(a) for a in _listed(agents, "agents")]
        budget = Budget(limits)
        grounded = solver.ground(self._meta, compiled, state, ["lss", "fss", "one", "pareto"], wanted,
                                 budget=budget)
        _refuse_unknown_agents(grounded.control, wanted, self._declared_agents)
        time_limit = limits.time_limit
        solver.read_lss(grounded, sources=explain)
        terms = pareto.objective_terms(grounded.control)
        objectives = list(compiled.objectives.values())
        answers: dict[str, AgentAnswer] = {}
        for group in ([JOINT] if joint else (wanted or grounded.groups)):
            if grounded.bottom.get(group):
                answers[group] = AgentAnswer(False, None, reason=self._explain_bottom(grounded, compiled, group))
                continue
            lss = sorted(format_status(a) for a in grounded.lss.get(group, set()))
            deadline = None if time_limit is None else time.monotonic() + time_limit
            search = pareto.Search(grounded.control, group, objectives, terms.get(group, {}), deadline,
                                   budget=Budget(limits))
            with _active(grounded.control, group):
                answers[group] = self._pareto_group(search, mode, lss, choose, all_front, max_front, max_sets,
                                                    compiled, state, objectives)
                for block in search.blocks:
                    grounded.control.release_external(block)
            if explain:
                answers[group].sources = _sources(grounded.fired.get(group, []), compiled)
        return Answer(mode, answers)

    def _pareto_group(self, search, mode, lss, choose, all_front, max_front, max_sets, compiled, state,
                      objectives) -> AgentAnswer:
        from engine import pareto

        if mode == "poss" and not choose:
            result = search.poss()
            if result is None:
                return self._no_fss(search, lss, compiled, state)
            found, optimal = result
            return AgentAnswer(True, lss, poss=pareto.describe(search, found) | {"optimal": optimal},
                               complete=optimal)
        points, complete = search.front(max_front)
        if not points:
            return self._no_fss(search, lss, compiled, state)
        front = [pareto.describe(search, p) for p in points]
        if all_front:
            for point, entry in zip(points, front):
                entry["status_sets"] = sorted(sorted(format_status(a) for a in ss)
                                              for ss in search.all_with(point.utilities, max_sets))
        answer = AgentAnswer(True, lss, front=front, complete=complete)
        if mode == "poss" or choose:
            index = pareto.choose(front, choose, objectives) if choose else 0
            answer.poss = dict(front[index]) | {"optimal": complete}
        return answer

    def _no_fss(self, search, lss, compiled, state) -> AgentAnswer:
        if search.timed_out:
            return AgentAnswer(False, lss, reason="time limit reached before any feasible status set was found",
                               complete=False)
        return self._infeasible(compiled, search.group, {parse_status(a) for a in lss}, state, search.budget)

    def check_poss(self, state: State | None, status_set: Iterable[str], agent: str | None = None,
                   joint: bool = False, time_limit: float | None = None,
                   limits: Limits | None = None) -> PossCheck:
        """Is ``status_set`` a Pareto-optimal FSS (co-NP, Corollary 4.1)? If feasible but not,
        return a dominating FSS."""
        from engine import pareto

        status_set = _listed(status_set, "the status set", StatusSetError)
        limits = self._limits(limits, time_limit)
        time_limit = limits.time_limit
        feasibility = self.check(state, status_set, agent=agent, joint=joint, limits=limits)
        compiled = self.compiled(joint)
        if not compiled.objectives:
            raise SolveLimitError(f"check-poss needs objectives, and {self.origin} declares none")
        group = feasibility.agent
        grounded = solver.ground(self._meta, compiled, state,
                                 ["lss", "fss", "one", "pareto"], [] if joint else [group], budget=Budget(limits))
        terms = pareto.objective_terms(grounded.control).get(group, {})
        deadline = None if time_limit is None else time.monotonic() + time_limit
        search = pareto.Search(grounded.control, group, list(compiled.objectives.values()), terms, deadline,
                               budget=Budget(limits))
        atoms = frozenset(_parse_status_atom(a) for a in status_set)
        utilities = search.utilities(atoms)
        values = search.values(utilities)
        if not feasibility.feasible:
            return PossCheck(False, False, group, values, feasibility.violations)
        with _active(grounded.control, group):
            search.require_improvement(utilities)
            better = search.one_model()
        if better is None and search.timed_out:
            raise LimitExceeded(f"time limit of {time_limit:g} s reached before the status set could be "
                                "proven Pareto-optimal", bound="time_limit", limit=time_limit)
        if better is None:
            return PossCheck(True, True, group, values, [])
        dominating = pareto.describe(search, pareto.Found(better, search.utilities(better)))
        return PossCheck(False, True, group, values, [], dominating)

    # ------------------------------------------------------------ checking
    def check(self, state: State | None, status_set: Iterable[str], agent: str | None = None,
              joint: bool = False, limits: Limits | None = None) -> CheckResult:
        """Is ``status_set`` feasible (Definition 4.1)? If not, which conditions fail, and why."""
        atoms = [_parse_status_atom(text) for text in _listed(status_set, "the status set", StatusSetError)]
        group = JOINT if joint else (agent and _agent_text(agent)) or _single_agent(atoms)
        if not joint:
            foreign = [a for a in atoms if _agent_of(a[1]) != group]
            if foreign:
                raise StatusSetError(f"status atoms about another agent than {group}: "
                                     + ", ".join(format_status(a) for a in foreign))
        compiled = self.compiled(joint)
        shown = solver.check_model(self._meta, compiled, state_to_text(state), group, atoms,
                                   Budget(self._limits(limits)))
        violations = self._violations(compiled, shown)
        return CheckResult(not violations, violations, group)

    def _violations(self, compiled: Compiled, shown: list[clingo.Symbol]) -> list[Violation]:
        needs = [s for s in shown if s.name == "_chk_need"]
        out: list[Violation] = []
        for symbol in sorted(shown):
            if symbol.name == "_viol":
                number, _, action = symbol.arguments
                out.append(self._simple_violation(number.number, str(action), needs, compiled))
            elif symbol.name == "_viol6":
                rid, _, op, action, values = symbol.arguments
                info = compiled.info.get(str(rid))
                atom = f"{CONST_OP[op.name]} {action}"
                out.append(Violation(6, (atom,), str(rid),
                                     f"condition 6 ({CONDITIONS[6]}): {atom} is required by "
                                     f"{_cite(info, values)} but missing"))
            elif symbol.name in ("_viol7", "_viol8"):
                rid, _, values = symbol.arguments
                info = compiled.info.get(str(rid))
                number = 7 if symbol.name == "_viol7" else 8
                kind = "action constraint" if number == 7 else "invariant"
                out.append(Violation(number, (), str(rid),
                                     f"condition {number} ({CONDITIONS[number]}): {kind} {_cite(info, values)} "
                                     "is violated"))
        return out

    def _simple_violation(self, number: int, action: str, needs: list[clingo.Symbol],
                          compiled: Compiled) -> Violation:
        atoms = {1: ("O", "P"), 2: ("O", "Do"), 3: ("Do", "P"), 4: ("P", "F"), 5: ("P",)}[number]
        texts = tuple(f"{op} {action}" for op in atoms)
        message = f"condition {number} ({CONDITIONS[number]}) fails for {action}"
        prohibitions = [n for n in needs if str(n.arguments[3]) == action and n.arguments[2].name == "f"]
        origins = "; ".join(_cite(compiled.info.get(str(n.arguments[0])), n.arguments[4]) for n in prohibitions)
        source = str(prohibitions[0].arguments[0]) if prohibitions else None
        if number == 4 and origins:
            message += f": F {action} comes from {origins}"
        elif number in (1, 3) and origins:
            # Adding the missing P would not help: no feasible status set can permit the action.
            message += f"; P {action} cannot be added: F {action} is required by {origins}"
        if number == 5:
            message += ": its precondition is false in this state (or it is not an action here)"
        return Violation(number, texts, source, message)

    # ------------------------------------------------------------ explanations
    def _explain_bottom(self, grounded: solver.Grounded, compiled: Compiled, group: str) -> str:
        fired = _fired_by_action(grounded.fired.get(group, []))
        parts = []
        for reason in grounded.bottom[group]:
            if reason.name == "clash":
                action = str(reason.arguments[0])
                f_from = _origins(fired, compiled, action, {"f"})
                p_from = _origins(fired, compiled, action, {"p", "o", "do"})
                parts.append(f"norms clash on {action}: forbidden by {f_from}; permitted/obliged/done by {p_from}")
            else:  # nopre
                action = str(reason.arguments[0])
                p_from = _origins(fired, compiled, action, {"p", "o", "do"})
                parts.append(f"{action} is required by {p_from} but its precondition is false "
                             "(or it is not an action in this state)")
        return "least status set is ⊥: " + "; ".join(parts)

    def _infeasible(self, compiled: Compiled, group: str, lss: set, state: State | None,
                    budget: Budget | None = None, checked: list[clingo.Symbol] | None = None) -> AgentAnswer:
        """The answer of a group with no feasible status set. If the LSS's Do-set violates a denial
        action constraint, the LSS itself is ⊥ (Algorithm 1); otherwise say what fails.
        ``checked``: the check of the LSS when already done (:func:`solver.check_in_place`)."""
        shown = checked if checked is not None else \
            solver.check_model(self._meta, compiled, state_to_text(state), group, lss, budget)
        denials = [s.arguments for s in sorted(shown)
                   if s.name == "_viol7" and str(s.arguments[0]) in compiled.denial_constraints]
        if denials:
            return AgentAnswer(False, None, reason="least status set is ⊥: " + "; ".join(
                f"the obligations violate action constraint {_cite(compiled.info.get(str(rid)), values)}"
                for rid, _, values in denials))
        lss_out = sorted(format_status(a) for a in lss)
        violations = self._violations(compiled, shown)
        if not violations:
            return AgentAnswer(False, lss_out, reason="no feasible status set: every extension of the least "
                                                      "status set violates an action constraint or an invariant")
        return AgentAnswer(False, lss_out, reason="no feasible status set: the least status set already fails "
                                                  + "; ".join(v.message for v in violations))


# ---------------------------------------------------------------- helpers


def _ground_program(shown: list[clingo.Symbol], compiled: Compiled) -> GroundProgram:
    by: dict[str, list[clingo.Symbol]] = {}
    for symbol in shown:
        by.setdefault(symbol.name, []).append(symbol)

    def items(term: clingo.Symbol) -> list[clingo.Symbol]:
        return list(term.arguments)

    def bindings(rid: clingo.Symbol, values: clingo.Symbol) -> tuple[tuple[str, str], ...]:
        info = compiled.info.get(str(rid))
        names = info.variables if info else ()
        return tuple((n, str(v)) for n, v in zip(names, items(values)))

    rules = []
    for s in by.get("_fire", []):
        rid, _, op, action, values = s.arguments
        rules.append(GroundRule(str(rid), (CONST_OP[op.name], str(action)), (), bindings(rid, values)))
    for s in by.get("_gi", []):
        rid, _, op, action, values, body = s.arguments
        statuses = tuple((CONST_OP[t.arguments[0].name], str(t.arguments[1])) for t in items(body))
        rules.append(GroundRule(str(rid), (CONST_OP[op.name], str(action)), statuses, bindings(rid, values)))
    constraints = []
    for s in by.get("_gac", []):
        rid, _, dos, head = s.arguments
        constraints.append(GroundActionConstraint(str(rid), frozenset(str(a) for a in items(dos)),
                                                  None if str(head) == "_none" else str(head)))
    invariants = []
    for s in by.get("_gic", []):
        rid, _, pos, neg, head = s.arguments
        invariants.append(GroundInvariant(str(rid), frozenset(map(str, items(pos))), frozenset(map(str, items(neg))),
                                          None if str(head) == "_none" else str(head)))
    adds: dict[str, set[str]] = {}
    deletes: dict[str, set[str]] = {}
    for name, target in (("_eff_add", adds), ("_eff_del", deletes)):
        for s in by.get(name, []):
            target.setdefault(str(s.arguments[0]), set()).add(str(s.arguments[1]))
    return GroundProgram(
        actions=frozenset(str(s.arguments[1]) for s in by.get("_act", [])),
        pre=frozenset(str(s.arguments[0]) for s in by.get("_pre", [])),
        rules=tuple(sorted(set(rules), key=repr)),
        action_constraints=tuple(sorted(set(constraints), key=repr)),
        invariants=tuple(sorted(set(invariants), key=repr)),
        state=frozenset(str(s.arguments[0]) for s in by.get("_sat", [])),
        adds={k: frozenset(v) for k, v in adds.items()},
        deletes={k: frozenset(v) for k, v in deletes.items()},
        given=frozenset((CONST_OP[s.arguments[0].name], str(s.arguments[1])) for s in by.get("_given", [])),
    )


class _active:
    """Switch one group's ``_active`` external on for the duration of a block."""

    def __init__(self, control: clingo.Control, group: str) -> None:
        self.control = control
        self.external = clingo.Function("_active", [clingo.parse_term(group)])

    def __enter__(self):
        self.control.assign_external(self.external, True)
        return self

    def __exit__(self, *exc):
        self.control.assign_external(self.external, False)
        return False


def _parts(mode: str, one_at_a_time: bool, status_rules: bool) -> list[str]:
    """The encoding parts a request grounds (see encodings/fss.lp)."""
    if mode == "full":
        parts = ["lss", "fss", "full"]
    else:
        parts = ["lss", "cas"] + (["cas_closure"] if status_rules else [])
        if mode == "cas":
            parts.append("cas_project")
    return parts + ["one" if one_at_a_time else "focus"]


def _sources(fired: list[clingo.Symbol], compiled: Compiled) -> dict[str, list[str]]:
    """Status atom -> the rule instances that derive it directly (O also yields P and Do)."""
    out: dict[str, list[str]] = {}
    for symbol in fired:
        rid, _, op, action, values = symbol.arguments
        cite = _cite(compiled.info.get(str(rid)), values)
        op_text = CONST_OP[op.name]
        implied = {"O": ["O", "P", "Do"], "Do": ["Do", "P"]}.get(op_text, [op_text])
        for derived in implied:
            label = cite if derived == op_text else f"{cite} (via {op_text})"
            out.setdefault(f"{derived} {action}", []).append(label)
    return out


def _provenance(fired: list[clingo.Symbol], compiled: Compiled) -> dict[str, list[dict[str, Any]]]:
    """:func:`_sources` as data: the rule, where it is written and the binding it fired with."""
    out: dict[str, list[dict[str, Any]]] = {}
    for symbol in fired:
        rid, _, op, action, values = symbol.arguments
        info = compiled.info.get(str(rid))
        args = values.arguments if values.type == clingo.SymbolType.Function and not values.name else [values]
        file, _, line = (info.location if info else "").rpartition(":")
        cited = {"rule": str(rid), "kind": info.kind if info else None, "title": info.title if info else None,
                 "file": file or None, "line": int(line) if line.isdigit() else None,
                 "bindings": dict(zip(info.variables, map(str, args))) if info else {}}
        op_text = CONST_OP[op.name]
        for derived in {"O": ["O", "P", "Do"], "Do": ["Do", "P"]}.get(op_text, [op_text]):
            entry = dict(cited, via=None if derived == op_text else op_text)
            out.setdefault(f"{derived} {action}", []).append(entry)
    return out


def _fired_by_action(fired: list[clingo.Symbol]) -> dict[str, list[clingo.Symbol]]:
    """The fired-rule atoms grouped by the action they concern, in their order: an agent with
    hundreds of bottom reasons looked each one up by scanning them all (5 s at 600 reasons)."""
    by: dict[str, list[clingo.Symbol]] = {}
    for s in fired:
        by.setdefault(str(s.arguments[3]), []).append(s)
    return by


def _origins(fired: dict[str, list[clingo.Symbol]], compiled: Compiled, action: str, ops: set[str]) -> str:
    found = [_cite(compiled.info.get(str(s.arguments[0])), s.arguments[4]) for s in fired.get(action, ())
             if s.arguments[2].name in ops]
    return ", ".join(dict.fromkeys(found)) or "the closure (O => P, Do)"


def _cite(info: RuleInfo | None, values: clingo.Symbol) -> str:
    if info is None:
        return "?"
    title = f' "{info.title}"' if info.title else ""
    binding = solver.describe_binding(info, values)
    where = f" at {info.location}" if info.location else ""
    return f"{info.name}{title}{where}" + (f" with {binding}" if binding else "")


def _check_count(name: str, value: Any) -> None:
    """A count argument of the API: None or a positive int (not a float such as 1e23, not a bool)."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise RequestError(f"{name} must be a positive integer, got {value!r}")


def _refuse_unknown_agents(control: clingo.Control, wanted: list[str], declared: frozenset[str]) -> None:
    """An agent asked for by name must be known: with an action in the state, named by a fact, or
    named as a constant agent in an action declaration (whose domain may be empty here).
    Otherwise a typo would read as "feasible, with the empty CAS only"."""
    if not wanted:  # reading every _act atom costs a third of a many-agent request's search
        return
    acting = {str(a.symbol.arguments[0]) for a in control.symbolic_atoms.by_signature("_act", 2)}
    missing = [g for g in wanted if g not in acting and g not in declared]
    if not missing:
        return
    named: set[str] = set()
    for atom in control.symbolic_atoms:
        if not is_reserved(atom.symbol.name):
            _collect_terms(atom.symbol, named)
    unknown = [g for g in missing if g not in named]
    if unknown:
        refused = UnknownAgentError(f"unknown agent {', '.join(unknown)}: no action of it and no fact names it "
                                    "in this state")
        refused.agents = unknown
        raise refused


def _collect_terms(symbol: clingo.Symbol, into: set[str]) -> None:
    stack = list(symbol.arguments)
    while stack:
        term = stack.pop()
        into.add(str(term))
        if term.type == clingo.SymbolType.Function:
            stack.extend(term.arguments)


def _explicit_candidates(candidates: Mapping[str, Iterable[Iterable[str]]] | None
                         ) -> dict[str, list[list[str]]] | None:
    """``which_cas``'s candidates normalised: agent -> sorted action texts per candidate."""
    if candidates is None:
        return None
    if not isinstance(candidates, Mapping):
        raise RequestError("candidates= maps agents to lists of action sets, "
                           f"not {type(candidates).__name__}")
    return {_agent_text(agent): [sorted({_action_text(a) for a in _listed(c, f"a candidate of {agent}")})
                                 for c in _listed(sets, f"the candidates of {agent}")]
            for agent, sets in candidates.items()}


def _listed(values: Any, what: str, error: type[Exception] = RequestError) -> list:
    """An iterable argument of the API as a list (None: empty); a string or a non-iterable is
    refused, since iterating a string would read "ab" as the names a and b."""
    if values is None:
        return []
    if isinstance(values, (str, bytes)) or not _is_iterable(values):
        raise error(f"{what} must be a list, not {type(values).__name__} {_short(values)}")
    return list(values)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _candidate_facts(explicit: dict[str, list[list[str]]] | None, wanted: list[str]) -> str:
    """The cand part's input (encodings/fss.lp): the explicit candidates, or single actions."""
    if explicit is None:
        return "".join(f"_single({g})." for g in wanted) if wanted else "_single(G) :- _solving(G)."
    return "".join(f"_xcand({g},{k}).{''.join(f'_xcand_do({g},{k},{a}).' for a in c)}"
                   for g, sets in explicit.items() for k, c in enumerate(sets))


def _cas_answer(control: clingo.Control, explicit: dict[str, list[list[str]]] | None,
                wanted: list[str]) -> dict[str, list[list[str]]]:
    """``which_cas``'s answer read off a control grounded with the cand part."""
    found: dict[str, set[str]] = {}
    for group, key in solver.cas_candidates(control):
        found.setdefault(group, set()).add(key)
    if explicit is not None:
        return {g: [c for k, c in enumerate(sets) if str(k) in found.get(g, ())]
                for g, sets in explicit.items()}
    groups = wanted or solver.groups_of(control)
    return {g: [[] if k == "_empty" else [k] for k in sorted(found.get(g, ()), key=_empty_first)]
            for g in groups}


def _agent_text(agent: Any) -> str:
    """An agent name (a string, an integer or a clingo symbol) in clingo's normal form;
    StatusSetError otherwise."""
    if isinstance(agent, clingo.Symbol):
        agent = str(agent)
    if isinstance(agent, bool) or not isinstance(agent, (str, numbers.Integral)):
        raise StatusSetError(f"not an agent name: {_short(agent)} (a {type(agent).__name__}; "
                             "an agent is a string or an integer)")
    return _agent_term_text(agent)


@functools.lru_cache(maxsize=65536)
def _agent_term_text(agent: str | int) -> str:  # cached: an RL step names the same agents every time
    symbol = read_term(str(agent), "agent")
    if symbol is None:
        raise StatusSetError(f"not an agent name: {agent!r}{reserved_hint(str(agent))} (a term: x, f(1), 3, "
                             "or a quoted string as the answers name it, \"a b\")")
    return str(symbol)


def _action_text(action: str) -> str:
    if not isinstance(action, str):
        raise StatusSetError(f"not an action term: {_short(action)} (a {type(action).__name__}; an action is a string)")
    symbol = read_term(str(action), "action")
    if symbol is None or symbol.type != clingo.SymbolType.Function or not symbol.name:
        raise StatusSetError(f"not an action term: {action!r}{reserved_hint(str(action))}")
    return str(symbol)


def _empty_first(key: str) -> tuple[bool, str]:
    return key != "_empty", key


def _agent_of(action: str) -> str:
    from engine.ground import agent_of

    return agent_of(action)


def _parse_status_atom(text: str) -> tuple[str, str]:
    if not isinstance(text, str):
        raise StatusSetError(f"not a status atom: {_short(text)} (a {type(text).__name__}; "
                             "a status atom is a string such as 'Do a(x)')")
    try:
        return parse_status(text)
    except (ValueError, RuntimeError) as err:
        raise StatusSetError(str(err) if isinstance(err, ValueError) else f"cannot read {text!r}") from None


def _single_agent(atoms: list[tuple[str, str]]) -> str:
    agents = {_agent_of(a) for _, a in atoms}
    if len(agents) != 1:
        raise StatusSetError("say which agent the status set is for (--agent / agent=...)"
                             if not agents else f"the status set mixes agents {sorted(agents)}; give one agent")
    return agents.pop()


def load(source: str | Path, params: Mapping[str, Any] | None = None,
         include_roots: Iterable[str | Path] = (), limits: Limits | None = None,
         only: Iterable[str] | None = None, valid_on: date | None = None) -> Program:
    """Parse and check a norm file (a path, or the text itself); compile lazily on first use.

    A path is read only if it ends in ``.norms``; its includes resolve inside its folder tree
    or one of ``include_roots`` (a text's includes: inside the working directory's tree).
    ``limits`` (default :class:`engine.Limits`) bound the size of each rule file read here
    and become the program's bounds for every request (``Program.limits``). ``only`` keeps
    just the norms of these names (from the file and its includes; every other item stays);
    a name that is no norm of the program is a :class:`engine.RequestError` listing them.
    ``valid_on`` keeps just the norms in force on that date (their ``valid_from``/``valid_to``)."""
    limits = limits if limits is not None else Limits()
    if not isinstance(limits, Limits):
        raise RequestError(f"limits must be an engine.Limits, not {type(limits).__name__}")
    if params is not None and not isinstance(params, Mapping):
        raise RequestError(f"params= maps param names to numbers, not {type(params).__name__}")
    overrides = {k: _fraction(k, v) for k, v in (params or {}).items()}
    include_roots = _listed(include_roots, "include_roots=")
    if not all(isinstance(root, (str, Path)) for root in include_roots):
        raise RequestError(f"include_roots= lists folders (str or Path), got {_short(include_roots)}")
    if not isinstance(source, (str, Path)):
        raise RequestError(f"load() takes a path or a norm text, not {type(source).__name__}")
    with file_bound(limits.max_file_bytes):
        if isinstance(source, Path) or _names_a_file(source):
            normfile = parse_file(source, include_roots)
            origin = str(source)
        else:
            check_rule_text_size(source)
            normfile = parse_source(source, include_roots=include_roots)
            origin = "<string>"
    return program_of(normfile, origin, overrides, limits, only, valid_on)


def program_of(normfile: ast.NormFile, origin: str, overrides: Mapping[str, Fraction] | None = None,
               limits: Limits | None = None, only: Iterable[str] | None = None,
               valid_on: date | None = None) -> Program:
    """The checked program of a parsed file: :func:`load` after the parse (for callers that
    parse themselves, as the studio, whose editor texts resolve includes in its folder)."""
    if only is not None:
        normfile = _only_norms(normfile, only)
    normfile = compile_exceptions(metadata.valid_on(normfile, _day(valid_on)))  # then as plain items
    table = check(normfile, dict(overrides or {}))
    check_numbers(normfile, table)
    program = Program(normfile, table, origin)
    if limits is not None:
        program.limits = limits
    return program


def _day(valid_on: Any) -> date | None:
    """``valid_on=`` as a date: a date, a datetime's day or a text YYYY-MM-DD (compared with a
    norm's valid_from, anything else was a TypeError, and only when some norm had one)."""
    if valid_on is None or type(valid_on) is date:
        return valid_on
    if isinstance(valid_on, datetime):
        return valid_on.date()
    if isinstance(valid_on, str):
        try:
            return date.fromisoformat(valid_on.strip())
        except ValueError:
            pass
    raise RequestError(f"valid_on= takes a date (or a text YYYY-MM-DD), not {_short(valid_on)}")


def _only_norms(normfile: ast.NormFile, only: Iterable[str]) -> ast.NormFile:
    """The file without the norms whose names are not in ``only`` (selected on the tree, so a
    name on the line after ``norm`` or a norm from an include is found like any other)."""
    if isinstance(only, str):  # "dr12" would read as the names d, r, 1, 2
        raise RequestError(f"only= takes a list of norm names, not the string {only!r}")
    wanted = _listed(only, "only=")
    known = [n.name for n in normfile.of_type(ast.Norm)]
    unknown = [w for w in wanted if w not in known]
    if unknown:
        raise RequestError(f"only=: no norm named {', '.join(map(repr, unknown))}; "
                           f"the norms are {', '.join(known) or '(none)'}")
    keep = set(wanted)
    items = tuple(i for i in normfile.items if not isinstance(i, ast.Norm) or i.name in keep)
    return replace(normfile, items=items)


# A param override: a decimal or a fraction p/q, with at most MAX_PARAM_DIGITS digits and an
# exponent of at most that size (Fraction("1e999999999") would build a billion-digit integer).
MAX_PARAM_DIGITS = 1000
_PARAM_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?(/\d+)?")


def _names_a_file(text: str) -> bool:
    """A one-line text that ends in .norms or names an existing path is a path, never rule text."""
    if "\n" in text or not text.strip():
        return False
    if text.strip().endswith(".norms"):
        return True
    try:
        return Path(text.strip()).exists()
    except (OSError, ValueError):  # a NUL, a name too long: not a path that exists
        return False


def _fraction(name: str, value: Any) -> Fraction:
    from engine.diagnostics import NormSemanticError

    text = str(value).strip() if isinstance(value, (str, int, float, Fraction)) and \
        not isinstance(value, bool) else None
    if text is None or not _PARAM_NUMBER.fullmatch(text):
        raise NormSemanticError(f"param '{name}' needs a number, got {value!r}") from None
    exponent = re.search(r"[eE]([+-]?\d+)", text)
    if len(text) > MAX_PARAM_DIGITS or (exponent and abs(int(exponent.group(1))) > MAX_PARAM_DIGITS):
        raise NormSemanticError(f"param '{name}': {text[:40]}... has more than {MAX_PARAM_DIGITS} digits")
    try:
        return Fraction(text)
    except (ValueError, ZeroDivisionError):
        raise NormSemanticError(f"param '{name}' needs a number, got {value!r}") from None
