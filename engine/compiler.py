"""AST -> ASP over the meta-encoding ``encodings/fss.lp``.

The compiler emits, per norm file and mode (per-agent or joint), the program-specific rules
the meta-encoding reads: domains, preconditions, rule instances, action-constraint and
invariant violations, effects. Rules whose bodies carry status literals are emitted once per
part (least status set, feasible status sets, check), each reading status atoms through that
part's visibility predicate. Everything else is emitted once in ``base``.

Fractional params in comparisons are compiled exactly: both sides are expanded into
polynomials and multiplied by the least common denominator of their coefficients. clingo's
integers are 32-bit and wrap silently, so the scaled comparison is only evaluated by clingo
where its variables are small enough for every product and sum to fit; for larger values the
comparison is decided exactly in Python (``ExactArithmetic``, a clingo context function). Every
integer of the rule file itself is range-checked at load time (:func:`check_numbers`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from typing import Iterable, Iterator

import clingo

from engine.diagnostics import NormSemanticError
from engine.language import ast
from engine.language.checks import SymbolTable, bound_by
from engine.vocabulary import is_reserved

OP_CONST = {"F": "f", "P": "p", "O": "o", "Do": "do"}
CONST_OP = {v: k for k, v in OP_CONST.items()}
NEGATED = {"=": "!=", "!=": "=", "<": ">=", "<=": ">", ">": "<=", ">=": "<"}
JOINT = "joint"
# clingo's integers are 32-bit signed and its arithmetic wraps around silently. The engine lets
# through the symmetric range -INT_MAX..INT_MAX (so that -x of a valid x is valid too).
INT_MAX = 2**31 - 1
EXACT_FUNCTION = "guardian_exact"  # the clingo context function of ExactArithmetic


@dataclass(frozen=True)
class Part:
    """Names one part of the encoding uses for status atoms and derived violations."""

    st: str
    stv: str
    fire: str
    acv: str
    icv: str | None
    nx: str | None
    add: str | None
    delete: str | None
    guard: str | None
    key: str = ""  # extra arguments after the group in status atoms and violations (cand: ",_K")


PARTS = {
    "lss": Part("_lss", "_lssv", "_lss_fire", "_lss_acv", None, None, None, None, None),
    "fss": Part("_st", "_stv", "_fss_fire", "_acv", "_icv", "_nx_", "_add", "_del", "_active"),
    "cas": Part("_c", "_cv", "_cas_fire", "_cas_acv", "_cas_icv", "_cas_nx_", "_cas_add", "_cas_del", "_active"),
    "check": Part("_in", "_inv", "_chk_fire", "_chk_acv", "_chk_icv", "_chk_nx_", "_chk_add", "_chk_del", "_chk"),
    # Candidate Do-sets (Program.which_cas): status atoms and violations carry the candidate _K;
    # in conc the "group" is the pair (G,K). Only for programs without status rules.
    "cand": Part("_kc", "_kv", "_k_fire", "_k_acv", "_k_icv", "_k_nx_", "_k_add", "_k_del", "_kg", ",_K"),
}
# The parts conc (condition 8) is computed in.
CONC_PARTS = ("fss", "cas", "check", "cand")
# Every internal name starts with the reserved prefix: the state readers refuse such names, so a
# state cannot assert the compiler's atoms (engine.vocabulary; tests/test_hostile.py checks the
# compiled programs).
if not all(is_reserved(name) for part in PARTS.values() for name in vars(part).values() if name and name != ",_K"):
    raise ImportError("engine.compiler: an internal predicate without the reserved prefix")


@dataclass
class RuleInfo:
    """Where a compiled rule came from: for explanations and text output."""

    kind: str  # norm | constraint | invariant
    name: str
    title: str | None
    variables: tuple[str, ...]
    location: str
    head: str = ""


@dataclass(frozen=True)
class ObjectiveInfo:
    """An objective as compiled: its terms are ``_ot(Name, Group, Weight, Key, Op, Action)``;
    weights are multiplied by ``scale`` (exact fractional params), values divide it back."""

    name: str
    title: str | None
    sense: str
    scale: int
    location: str


@dataclass
class Compiled:
    parts: dict[str, list[str]] = field(default_factory=dict)
    info: dict[str, RuleInfo] = field(default_factory=dict)
    joint: bool = False
    has_status_rules: bool = False
    objectives: dict[str, "ObjectiveInfo"] = field(default_factory=dict)
    ground_unsupported: list[str] = field(default_factory=list)
    denial_constraints: set[str] = field(default_factory=set)
    # The comparisons ExactArithmetic decides: (op, monomials as (factor indices, coefficient)).
    exact: list[tuple[str, tuple[tuple[tuple[int, ...], Fraction], ...]]] = field(default_factory=list)
    # Guarded mode (engine.explain's unsatisfiable cores): the rule ids whose rules carry the
    # literal _on(Rid), each an external atom; empty in a normal compile.
    guards: list[str] = field(default_factory=list)

    def context(self) -> "ExactArithmetic":
        """The clingo grounding context the program's exact comparisons call."""
        return ExactArithmetic(self.exact)

    def program(self, names: Iterable[str]) -> str:
        return "\n".join(line for name in names for line in [f"#program {name}."] + self.parts.get(name, []))

    def text(self) -> str:
        """The generated program (without the meta-encoding), for people to read."""
        return self.program(self.parts)


def normfile_norms(normfile: ast.NormFile) -> list[ast.Norm]:
    return normfile.of_type(ast.Norm)


def meta_encoding() -> str:
    return resources.files("engine.encodings").joinpath("fss.lp").read_text(encoding="utf-8")


def meta_parts(text: str | None = None) -> dict[str, str]:
    """The meta-encoding split at its ``#program`` lines. Only the parts a request grounds are
    handed to clingo: signature directives (``#show p/n.``, ``#project p/n.``) are global."""
    parts: dict[str, list[str]] = {}
    current = "base"
    for line in (text or meta_encoding()).splitlines():
        stripped = line.strip()
        if stripped.startswith("#program ") and stripped.endswith("."):
            current = stripped[len("#program "):-1].strip()
            continue
        parts.setdefault(current, []).append(line)
    return {name: "\n".join(lines) for name, lines in parts.items()}


# The items a guarded compile switches on and off one by one (the ones whose rules can clash).
GUARDED_KINDS = (ast.Norm, ast.Constraint, ast.Invariant)
GUARD = "_on"
# Heads of rules an invariant emits for every invariant that reads a predicate (conc's next
# state, candidate groups): shared, so never guarded by the one that happened to emit them.
_SHARED_HEADS = tuple(p.nx for p in PARTS.values() if p.nx) + ("_kg(", "_k_add(", "_k_del(", "_sat(")


def guard_owners(normfile: ast.NormFile) -> dict[int, str]:
    """``id(item)`` -> the name of the guarded item it belongs to: a norm, constraint or
    invariant to itself; a definition compiled from a norm (an exception's ``_exc_`` or a
    closed action's ``_perm_`` grant, engine.exceptions, which gives it the norm's span) to
    that norm, so that leaving the norm out leaves out its override and its grant too."""
    from engine.exceptions import EXCEPTION_PREFIX, PERMITTED_PREFIX

    owners = {id(item): item.name for item in normfile.items if isinstance(item, GUARDED_KINDS)}
    norms_at = {norm.span: norm.name for norm in normfile.of_type(ast.Norm) if norm.span}
    for define in normfile.of_type(ast.Define):
        if define.head.name.startswith((EXCEPTION_PREFIX, PERMITTED_PREFIX)) and define.span in norms_at:
            owners[id(define)] = norms_at[define.span]
    return owners


def guarded_line(line: str, guard: str) -> str:
    """A rule (``head :- body.``, ``:- body.`` or a fact ``head.``) with ``guard`` added to its
    body; the conc rules shared between items unchanged."""
    if line.startswith(_SHARED_HEADS) or not line.endswith("."):
        return line
    if line.startswith(":-") or " :- " in line:
        return f"{line[:-1]}, {guard}."
    return f"{line[:-1]} :- {guard}."


class Compiler:
    def __init__(self, normfile: ast.NormFile, table: SymbolTable, joint: bool = False,
                 guarded: bool = False) -> None:
        self.file = normfile
        self.table = table
        self.joint = joint
        self.guarded = guarded
        self._owners = guard_owners(normfile) if guarded else {}
        self._guard: str | None = None  # the guard literal of the item being compiled
        self.out = Compiled(parts={"base": [], "lss": [], "fss": [], "cas": [], "check": [], "cand": [],
                                   "ground": []},
                            joint=joint)
        self.visible: dict[str, set[str]] = {name: set() for name in PARTS}
        self.cand_conc = False
        self.needs_effects = any(self._affected_in(inv) for inv in normfile.of_type(ast.Invariant))

    def emit(self, part: str, line: str) -> None:
        self.out.parts[part].append(line if self._guard is None else guarded_line(line, self._guard))

    # ------------------------------------------------------------ entry point
    def run(self) -> Compiled:
        self.emit("base", "#defined _act/2.")
        if self.joint:
            self.emit("base", f"_grp({JOINT}).")  # one group, even with no action in the state
        self.has_status_rules = any(isinstance(lit, ast.StatusLiteral) for norm in normfile_norms(self.file)
                                    for lit in norm.body)
        for item in self.file.items:
            handler = getattr(self, f"_{type(item).__name__.lower()}", None)
            if handler is not None:
                self._guard = self._guard_of(item)
                handler(item)
                self._guard = None
        self._visibility()
        self.out.has_status_rules = self.has_status_rules
        return self.out

    def _guard_of(self, item: ast.Item) -> str | None:
        """Guarded mode: every rule of a norm, constraint or invariant reads ``_on(its id)``, an
        external atom (the rule id is the item's name, as in ``_register``), and so do the
        definitions compiled from a norm (:func:`guard_owners`)."""
        owner = self._owners.get(id(item))
        if owner is None:
            return None
        if isinstance(item, GUARDED_KINDS):
            self.out.guards.append(item.name)
            self.emit("base", f"#external {GUARD}({item.name}).")
        return f"{GUARD}({owner})"

    def _visibility(self) -> None:
        """``stv(Op,G,A)``: own status atoms, or the state's for actions outside the group.
        Emitted only for the operators the program's literals read (grounding is the hot path)."""
        guards = {"lss": "_grp(G)", "fss": "_active(G)", "cas": "_active(G)", "check": "_chk(G)",
                  "cand": "_cand(G,_K)"}
        for name, ops in self.visible.items():
            part = PARTS[name]
            for op in sorted(ops):
                # In the cas part _c(do,G,A) and _do(G,A) coincide in every model; _do is cheaper.
                source = {("cas", "do"): "_do(G,A)", ("cand", "do"): "_cand_do(G,_K,A)"}.get(
                    (name, op), f"{part.st}({op},G,A)")
                self.emit(name, f"{part.stv}({op},G{part.key},A) :- {source}.")
                self.emit(name, f"{part.stv}({op},G{part.key},A) :- _given({op},A), {guards[name]}, not _act(G,A).")

    # ------------------------------------------------------------ items
    def _define(self, item: ast.Define) -> None:
        head = self.atom(item.head)
        body = self.state_body(item.body)
        self.emit("base", f"{head} :- {body}." if body else f"{head}.")

    def _action(self, item: ast.Action) -> None:
        head = self.atom(item.head)
        group = JOINT if self.joint else self.term(item.head.args[0])
        domain = self.state_body(item.domain)
        if self.joint:
            self.emit("base", f"_act({group},{head}) :- {domain}." if domain else f"_act({group},{head}).")
        else:
            # Only the agents a request solves get their domain (all of them when none is named).
            for scope in (f"_want({group})", "not _some_want"):
                self.emit("base", f"_act({group},{head}) :- {', '.join(filter(None, [domain, scope]))}.")
        requires = self.state_body(item.requires)
        self.emit("base", f"_pre({head}) :- " + ", ".join(filter(None, [f"_act(_,{head})", requires])) + ".")
        if not self.needs_effects:
            return  # effects matter only for conc in condition 8: no invariant reads them
        head_vars = _names(ast.term_vars(a) for a in item.head.args)
        for group in item.effects:
            needs = _names(ast.term_vars(a) for atom in group.adds + group.deletes for a in atom.args)
            needs |= _names(ast.literal_vars(lit) for lit in group.when)
            context = [f"_act(_,{head})"]
            if not needs <= head_vars:
                context += [self.state_body(item.domain), requires]
            context.append(self.state_body(group.when))
            body = ", ".join(filter(None, context))
            for kind, atoms in (("_eff_add", group.adds), ("_eff_del", group.deletes)):
                for atom in atoms:
                    self.emit("base", f"{kind}({head},{self.atom(atom)}) :- {body}.")

    def _norm(self, item: ast.Norm) -> None:
        variables = _ordered_vars(list(item.action.args), item.body)
        rid = self._register("norm", item.name, item.title, variables, item.span,
                             f"{_op_word(item.op)} {_show_atom(item.action)}")
        head = self.atom(item.action)
        group = JOINT if self.joint else self.term(item.action.args[0])
        domain = self._domain_binding(item)
        signature = f"{rid},{group},{OP_CONST[item.op]},{head},{_tuple(variables)}"
        status = [lit for lit in item.body if isinstance(lit, ast.StatusLiteral)]
        if not status:
            body = ", ".join(filter(None, [domain, self.state_body(item.body)]))
            body = ", ".join(filter(None, [body, f"_solving({group})"]))
            self.emit("base", f"_fire({signature}) :- {body}.")
            return
        for name, part in PARTS.items():
            if name == "cand":
                continue  # candidates are checked by grounding only without status rules
            body = ", ".join(filter(None, [domain, self.body(item.body, part, group)]))
            self.emit(name, f"{part.fire}({signature}) :- {body}.")
        # Ground instances for the reference algorithms: status literals range over the universe.
        with self._named_anonymous():
            atoms = [self.atom(lit.atom) for lit in status]
        statuses = [f"({OP_CONST[lit.op]},{a})" for lit, a in zip(status, atoms)]
        universe = [f"_univ({a})" for a in atoms]
        state = [self.literal(lit, None, None) for lit in item.body if not isinstance(lit, ast.StatusLiteral)]
        body = ", ".join(filter(None, [domain, *universe, *state]))
        self.emit("ground", f"_gi({signature},{_tuple(tuple(statuses))}) :- {body}.")

    def _constraint(self, item: ast.Constraint) -> None:
        variables = _ordered_vars([], item.body + ((ast.StateLiteral(item.head),) if item.head else ()))
        rid = self._register("constraint", item.name, item.title, variables, item.span)
        if item.head is None:
            self.out.denial_constraints.add(rid)
        do_atoms = [lit.atom for lit in item.body if isinstance(lit, ast.StatusLiteral)]
        # do literals naming different actions: a single action can never violate the constraint
        several_actions = len({(a.name, len(a.args)) for a in do_atoms}) > 1
        if item.head is not None:
            do_atoms.append(item.head)
        groups = [JOINT] if self.joint else list(dict.fromkeys(self.term(a.args[0]) for a in do_atoms))
        for name, part in PARTS.items():
            if name == "lss":
                # Closure (Algorithm 1) checks the denial constraints on the LSS's Do-set. That is
                # left to the solver: denial constraints are monotone in the Do-set, so the LSS
                # violates one only if the group has no FSS, and only then is it checked
                # (Program._infeasible); two rules less per constraint and group to ground.
                continue
            for group in groups:
                body = [self.body(item.body, part, group)]
                if name == "cand" and several_actions:
                    # Only explicit candidates can break it: grounding from _xcand first skips
                    # the single-action candidates.
                    body.insert(0, f"_xcand({group},_K)")
                if item.head is not None:
                    self.visible[name].add("do")
                    body.append(f"not {part.stv}(do,{group}{part.key},{self.atom(item.head)})")
                body_text = ", ".join(filter(None, body))
                if name in ("fss", "cas"):
                    self.emit(name, f":- {body_text}.")  # no atom needed: nothing explains from here
                else:
                    self.emit(name, f"{part.acv}({rid},{group}{part.key},{_tuple(variables)}) :- {body_text}.")
        with self._named_anonymous():  # `_` in a do literal must survive into the instance's head
            dos = [self.atom(lit.atom) for lit in item.body if isinstance(lit, ast.StatusLiteral)]
        state = [self.literal(lit, None, None) for lit in item.body if not isinstance(lit, ast.StatusLiteral)]
        head = self.atom(item.head) if item.head is not None else "_none"
        # The head needs no universe: a required action that cannot be done still counts.
        body = ", ".join([f"_univ({a})" for a in dos] + state) or "#true"
        self.emit("ground", f"_gac({rid},{_tuple(variables)},{_tuple(tuple(dos))},{head}) :- {body}.")

    def _invariant(self, item: ast.Invariant) -> None:
        head_literals = () if item.head is None else (
            (item.head,) if isinstance(item.head, ast.Comparison) else (ast.StateLiteral(item.head),))
        variables = _ordered_vars([], item.body + head_literals)
        rid = self._register("invariant", item.name, item.title, variables, item.span)
        now = [self.state_body(item.body)]
        if item.head is not None:
            now.append(self._violated_head(item.head, None, None))
        self.emit("base", f"_ic_now_viol({rid},{_tuple(variables)}) :- {', '.join(filter(None, now))}.")
        self._ground_invariant(item, rid, variables)
        if not self._affected_in(item):
            return  # actions cannot change it: it holds after conc iff it holds now
        for name in CONC_PARTS:
            part = PARTS[name]
            group = "_G"
            body = [f"{part.guard}({group})", self.state_body(item.body, part, group)]
            if item.head is not None:
                body.append(self._violated_head(item.head, part, group))
            self.emit(name, f"{part.icv}({rid},{group},{_tuple(variables)}) :- {', '.join(filter(None, body))}.")
        if not self.cand_conc:  # conc per candidate Do-set (Program.which_cas): once per program
            self.cand_conc = True
            self.emit("cand", "_kg((G,K)) :- _cand(G,K).")
            self.emit("cand", "_k_add((G,K),X) :- _cand_do(G,K,A), _eff_add(A,X).")
            self.emit("cand", "_k_del((G,K),X) :- _cand_do(G,K,A), _eff_del(A,X).")
        for signature in sorted(self._affected_in(item)):
            self._next_state(signature)

    def _ground_invariant(self, item: ast.Invariant, rid: str, variables: tuple[str, ...]) -> None:
        """Instances over the atoms a next state can hold; unaffected literals are evaluated now."""
        if self._affected_in(item) - self.table.affected:
            self.out.ground_unsupported.append(
                f"invariant {item.name} reads defined predicates that actions change")
            return
        with self._named_anonymous():
            self._ground_invariant_rule(item, rid, variables)

    def _ground_invariant_rule(self, item: ast.Invariant, rid: str, variables: tuple[str, ...]) -> None:
        pos, neg, body = [], [], []
        for lit in item.body:
            affected = isinstance(lit, ast.StateLiteral) and lit.atom.signature in self.table.affected
            if affected and not lit.negated:
                text = self.atom(lit.atom)  # once: each `_` is a fresh variable
                pos.append(text)
                body.append(f"_patom({text})")
            elif affected:
                neg.append(self.atom(lit.atom))
            else:
                body.append(self.literal(lit, None, None))
        head = "_none"
        if isinstance(item.head, ast.Atom) and item.head.signature in self.table.affected:
            head = self.atom(item.head)
        elif item.head is not None:
            body.append(self._violated_head(item.head, None, None))
        for name, arity in sorted(self._affected_in(item)):
            args = ",".join(f"_X{i}" for i in range(arity))
            atom = f"{name}({args})" if arity else name
            self.emit("ground", f"_sat({atom}) :- {atom}.")
        self.emit("ground", f"_gic({rid},{_tuple(variables)},{_tuple(tuple(pos))},{_tuple(tuple(neg))},{head}) :- "
                  f"{', '.join(body) or '#true'}.")

    def _objective(self, item: ast.Objective) -> None:
        """One ``_ot`` rule per element: the ground instances whose status atom may be in a set."""
        self._register("objective", item.name, item.title, (), item.span)
        fractions = [self.table.params[w.name] for w in (e.weight for e in item.elements)
                     if isinstance(w, ast.Const) and w.name in self.table.params]
        scale = math.lcm(*(f.denominator for f in fractions)) if fractions else 1
        location = f"{item.span.filename}:{item.span.line}" if item.span else ""
        self.out.objectives[item.name] = ObjectiveInfo(item.name, item.title, item.sense, scale, location)
        for index, element in enumerate(item.elements):
            literal = element.literal
            variables = _ordered_vars([element.weight] if element.weight is not None else [],
                                      (literal,) + element.conditions)
            group = JOINT if self.joint else self.term(literal.atom.args[0])
            action = self.atom(literal.atom)
            weight = self._weight(element.weight, scale)
            key = f"({index}{''.join(',' + v for v in variables)})"
            body = ", ".join(filter(None, [f"_act({group},{action})", f"_solving({group})",
                                           self.state_body(element.conditions)]))
            self.emit("base", f"_ot({item.name},{group},{weight},{key},{OP_CONST[literal.op]},{action}) :- {body}.")

    def _weight(self, weight: ast.Term | None, scale: int) -> str:
        if weight is None:
            return str(scale)
        if isinstance(weight, ast.Const) and weight.name in self.table.params:
            return str(self.table.params[weight.name] * scale)
        text = self.term(weight)
        return text if scale == 1 else f"({text})*{scale}"

    # ------------------------------------------------------------ conc (condition 8)
    def _next_state(self, signature: tuple[str, int]) -> None:
        """The predicate in conc(Do, S): facts through add/delete lists, definitions recomputed."""
        name, arity = signature
        args = ",".join(f"_X{i}" for i in range(arity))
        atom = f"{name}({args})" if arity else name
        key = f"_next_{name}_{arity}"
        if key in self.out.info:
            return
        self.out.info[key] = RuleInfo("next", name, None, (), "")
        if signature not in self.table.affected:
            self._next_definitions(signature)
            return
        for part_name in CONC_PARTS:
            part = PARTS[part_name]
            nx = f"{part.nx}{name}_{arity}"
            inner = f"_G,{args}" if arity else "_G"
            self.emit(part_name, f"{nx}({inner}) :- {part.guard}(_G), {atom}, not {part.delete}(_G,{atom}).")
            self.emit(part_name, f"{nx}({inner}) :- {part.add}(_G,{atom}).")

    def _next_definitions(self, signature: tuple[str, int]) -> None:
        for define in self.file.of_type(ast.Define):
            if define.head.signature != signature:
                continue
            for part_name in CONC_PARTS:
                part = PARTS[part_name]
                head = self.state_atom(define.head, part, "_G", after=True)
                body = self.state_body(define.body, part, "_G")
                self.emit(part_name, f"{head} :- {', '.join(filter(None, [f'{part.guard}(_G)', body]))}.")
            for literal in define.body:
                if isinstance(literal, ast.StateLiteral) and literal.atom.signature in self.table.changed:
                    self._next_state(literal.atom.signature)

    def _affected_in(self, item: ast.Invariant) -> set[tuple[str, int]]:
        atoms = [lit.atom for lit in item.body if isinstance(lit, ast.StateLiteral)]
        if isinstance(item.head, ast.Atom):
            atoms.append(item.head)
        return {a.signature for a in atoms if a.signature in self.table.changed}

    def _violated_head(self, head: ast.Atom | ast.Comparison, part: Part | None, group: str | None) -> str:
        if isinstance(head, ast.Comparison):
            return self.comparison(ast.Comparison(NEGATED[head.op], head.left, head.right, head.span))
        return "not " + self.state_atom(head, part, group, after=part is not None)

    # ------------------------------------------------------------ bodies
    def body(self, literals: tuple[ast.Literal, ...], part: Part, group: str) -> str:
        """A rule body read in the current state, status literals through ``part``."""
        return ", ".join(self.literal(lit, part, group) for lit in literals)

    def state_body(self, literals: tuple[ast.Literal, ...], part: Part | None = None, group: str | None = None) -> str:
        """State conditions: in the current state, or (``part`` given) in ``conc`` of the group."""
        return ", ".join(self.literal(lit, part, group, after=part is not None) for lit in literals)

    def literal(self, lit: ast.Literal, part: Part | None, group: str | None, after: bool = False) -> str:
        if isinstance(lit, ast.Comparison):
            return self.comparison(lit)
        if isinstance(lit, ast.StatusLiteral):
            assert part is not None and group is not None
            name = next(k for k, v in PARTS.items() if v is part)
            self.visible[name].add(OP_CONST[lit.op])
            return f"{part.stv}({OP_CONST[lit.op]},{group}{part.key},{self.atom(lit.atom)})"
        text = self.state_atom(lit.atom, part, group, after)
        return f"not {text}" if lit.negated else text

    def state_atom(self, atom: ast.Atom, part: Part | None, group: str | None, after: bool = False) -> str:
        """A state atom; ``after``: in the next state, where an affected predicate reads ``conc``."""
        if after and part is not None and part.nx and atom.signature in self.table.changed:
            args = ",".join([group or "_G"] + [self.term(a) for a in atom.args])
            return f"{part.nx}{atom.name}_{len(atom.args)}({args})"
        return self.atom(atom)

    def _domain_binding(self, item: ast.Norm) -> str:
        """Head variables the body leaves free range over the declared domain of the action."""
        head_vars = _names(ast.term_vars(a) for a in item.action.args)
        if head_vars <= bound_by(item.body, set()):
            return ""
        return f"_act(_,{self.atom(item.action)})"

    # ------------------------------------------------------------ terms
    @contextmanager
    def _named_anonymous(self):
        """Render each `_` as a fresh named variable (for rules whose head must carry it)."""
        self._anonymous = itertools.count()
        try:
            yield
        finally:
            self._anonymous = None

    def atom(self, atom: ast.Atom) -> str:
        if not atom.args:
            return atom.name
        return f"{atom.name}({','.join(self.term(a) for a in atom.args)})"

    def term(self, term: ast.Term) -> str:
        if isinstance(term, ast.Var):
            return term.name
        if isinstance(term, ast.Anon):
            counter = getattr(self, "_anonymous", None)
            return f"_Anon{next(counter)}" if counter is not None else "_"
        if isinstance(term, ast.Const):
            if term.name in self.table.params:
                return self._int_param(term)
            return term.name
        if isinstance(term, ast.Num):
            return str(term.value.numerator)
        if isinstance(term, ast.Str):
            return term.value
        if isinstance(term, ast.Func):
            return f"{term.name}({','.join(self.term(a) for a in term.args)})"
        if isinstance(term, ast.BinOp):
            return f"({self.term(term.left)}{term.op}{self.term(term.right)})"
        if isinstance(term, ast.Neg):
            return f"-({self.term(term.operand)})"
        raise TypeError(term)

    def _int_param(self, term: ast.Const) -> str:
        value = self.table.params[term.name]
        if value.denominator != 1:
            raise NormSemanticError(
                f"param '{term.name}' = {float(value):g} is fractional and used outside a comparison",
                term.span, source=self._source(term),
                hint="fractional params can only be compared (`W < lambda * V`); use an integer here")
        return str(value.numerator)

    def comparison(self, lit: ast.Comparison) -> str:
        fractional = _has_fraction(lit.left, self.table) or _has_fraction(lit.right, self.table)
        # A product with a variable (`W >= lambda_high * V`, integer param or not) can wrap in
        # clingo's 32-bit arithmetic for large state values: it goes the exact way too.
        if not (fractional or _has_product(lit.left) or _has_product(lit.right)):
            return f"{self.term(lit.left)}{lit.op}{self.term(lit.right)}"
        try:
            poly = _sub(_poly(lit.left, self.table), _poly(lit.right, self.table))
        except _NotPolynomial as err:
            if not fractional:  # division or modulo around integers: clingo's own arithmetic
                return f"{self.term(lit.left)}{lit.op}{self.term(lit.right)}"
            raise NormSemanticError(
                "a fractional param is used with division or modulo", err.span or lit.span,
                source=self._source(lit),
                hint="exact comparison needs + - * only around fractional params") from None
        return self._exact_comparison(lit.op, poly)

    def _exact_comparison(self, op: str, poly: dict[Monomial, Fraction]) -> str:
        """``poly op 0`` with no wrong answer from clingo's wrapping 32-bit arithmetic: a body
        aggregate holding when clingo's scaled comparison holds with every factor within the
        bound where no product or sum can overflow, or a factor is beyond it and the exact
        Python test (ExactArithmetic) holds."""
        factors = sorted({f for monomial in poly for f in monomial})
        if not factors:  # a comparison of constants: decided here
            return "#true" if _holds(op, sum(poly.values(), Fraction(0))) else "#false"
        self.out.exact.append((op, tuple((tuple(factors.index(f) for f in m), c) for m, c in poly.items())))
        exact = f"@{EXACT_FUNCTION}({len(self.out.exact) - 1},{','.join(factors)})=1"
        scale = math.lcm(*(c.denominator for c in poly.values()))
        left = [(m, c * scale) for m, c in poly.items() if c > 0]
        right = [(m, -c * scale) for m, c in poly.items() if c < 0]
        bound = min(_safe_bound(left), _safe_bound(right))
        if bound < 1:  # a coefficient alone overflows: every instance is decided exactly
            return f"#count{{1: {exact}}}>=1"
        guard = ",".join(f"-{bound}<={f},{f}<={bound}" for f in factors)
        elements = [f"1: {guard},{_render_poly(left)}{op}{_render_poly(right)}"]
        elements += [f"1: {f}>{bound},{exact}; 1: {f}< -{bound},{exact}" for f in factors]
        return f"#count{{{'; '.join(elements)}}}>=1"

    # ------------------------------------------------------------ symbol table
    def _register(self, kind: str, name: str, title: str | None, variables: tuple[str, ...], span, head="") -> str:
        rid = name
        location = f"{span.filename}:{span.line}" if span else ""
        self.out.info[rid] = RuleInfo(kind, name, title, variables, location, head)
        return rid

    def _source(self, node) -> str | None:
        span = getattr(node, "span", None)
        return self.file.sources.get(span.filename) if span else None


# ---------------------------------------------------------------- polynomials for exact comparisons


class _NotPolynomial(Exception):
    def __init__(self, span=None) -> None:
        super().__init__()
        self.span = span


Monomial = tuple[str, ...]


def _has_product(term: ast.Term) -> bool:
    """Whether the term multiplies something by a variable (where a state value can overflow)."""
    if isinstance(term, ast.BinOp):
        if term.op == "*" and next(ast.term_vars(term), None) is not None:
            return True
        return _has_product(term.left) or _has_product(term.right)
    if isinstance(term, ast.Neg):
        return _has_product(term.operand)
    return False


def _has_fraction(term: ast.Term, table: SymbolTable) -> bool:
    if isinstance(term, ast.Const):
        value = table.params.get(term.name)
        return value is not None and value.denominator != 1
    if isinstance(term, ast.BinOp):
        return _has_fraction(term.left, table) or _has_fraction(term.right, table)
    if isinstance(term, ast.Neg):
        return _has_fraction(term.operand, table)
    return False


def _poly(term: ast.Term, table: SymbolTable) -> dict[Monomial, Fraction]:
    if isinstance(term, ast.Var):
        return {(term.name,): Fraction(1)}
    if isinstance(term, ast.Num):
        return {(): term.value}
    if isinstance(term, ast.Const) and term.name in table.params:
        return {(): table.params[term.name]}
    if isinstance(term, ast.Neg):
        return {m: -c for m, c in _poly(term.operand, table).items()}
    if isinstance(term, ast.BinOp) and term.op in "+-":
        right = _poly(term.right, table)
        if term.op == "-":
            right = {m: -c for m, c in right.items()}
        return _add(_poly(term.left, table), right)
    if isinstance(term, ast.BinOp) and term.op == "*":
        left, right = _poly(term.left, table), _poly(term.right, table)
        product: dict[Monomial, Fraction] = {}
        for ml, cl in left.items():
            for mr, cr in right.items():
                key = tuple(sorted(ml + mr))
                product[key] = product.get(key, Fraction(0)) + cl * cr
        return {m: c for m, c in product.items() if c}
    if _has_fraction(term, table):
        raise _NotPolynomial(getattr(term, "span", None))
    # An opaque integer subterm (division, modulo, function): keep it whole.
    return {(_opaque(term, table),): Fraction(1)}


def _opaque(term: ast.Term, table: SymbolTable) -> str:
    compiler = Compiler(ast.NormFile(()), table)
    return compiler.term(term)


def _add(a: dict[Monomial, Fraction], b: dict[Monomial, Fraction]) -> dict[Monomial, Fraction]:
    out = dict(a)
    for m, c in b.items():
        out[m] = out.get(m, Fraction(0)) + c
    return {m: c for m, c in out.items() if c}


def _sub(a, b):
    return _add(a, {m: -c for m, c in b.items()})


def _render_poly(terms: list[tuple[Monomial, Fraction]]) -> str:
    if not terms:
        return "0"
    parts = []
    for monomial, coefficient in sorted(terms):
        factors = ([str(coefficient.numerator)] if coefficient != 1 or not monomial else []) + list(monomial)
        parts.append("*".join(factors))
    return "+".join(parts)


def _safe_bound(terms: list[tuple[Monomial, Fraction]]) -> int:
    """The largest B such that with every factor in -B..B each product and partial sum of this
    side of a scaled comparison stays within clingo's integers (0: not even at B = 0)."""
    def worst(b: int) -> int:
        return sum(int(c) * b ** len(m) for m, c in terms)

    if worst(0) > INT_MAX or any(c > INT_MAX for _, c in terms):
        return 0
    low, high = 0, INT_MAX  # worst() grows with b: bisect for the last b within range
    while low < high:
        middle = (low + high + 1) // 2
        if worst(middle) <= INT_MAX:
            low = middle
        else:
            high = middle - 1
    return low


def _holds(op: str, value: Fraction) -> bool:
    """``value op 0``."""
    return {"=": value == 0, "!=": value != 0, "<": value < 0, "<=": value <= 0,
            ">": value > 0, ">=": value >= 0}[op]


class ExactArithmetic:
    """clingo grounding context: ``@guardian_exact(K, X1, ..., Xn)`` is 1 when comparison K of
    the compiled program holds for these factor values in exact arithmetic, else 0. Like
    clingo's own arithmetic, a comparison over a non-number does not hold."""

    def __init__(self, comparisons: list[tuple[str, tuple[tuple[tuple[int, ...], Fraction], ...]]]) -> None:
        self.comparisons = comparisons

    def guardian_exact(self, index: clingo.Symbol, *factors: clingo.Symbol) -> clingo.Symbol:
        if any(f.type != clingo.SymbolType.Number for f in factors):
            return clingo.Number(0)
        op, monomials = self.comparisons[index.number]
        values = [f.number for f in factors]
        total = sum((c * math.prod(values[i] for i in m) for m, c in monomials), Fraction(0))
        return clingo.Number(1 if _holds(op, total) else 0)


# ---------------------------------------------------------------- numeric range of the rule file


def check_numbers(normfile: ast.NormFile, table: SymbolTable) -> None:
    """Every integer the rule file hands clingo fits clingo's 32-bit integers: integer params
    (overrides included), integer literals, and arithmetic over constants (evaluated exactly
    here, each intermediate value). Raises a NormSemanticError at the offending place."""
    for param in normfile.of_type(ast.Param):
        value = table.params.get(param.name, param.value)
        if value.denominator == 1 and abs(value) > INT_MAX:
            given = "" if value == param.value else " (as overridden)"
            raise _range_error(normfile, f"param '{param.name}' = {value}{given}", param.span)
    for term in _all_terms(normfile):
        if type(term) is ast.Var:  # a third of all nodes; never a constant
            continue
        value = _constant_value(term, table)
        if value is not None and abs(value) > INT_MAX:
            what = f"the integer {value}" if isinstance(term, ast.Num) else f"this arithmetic gives {value}, which"
            raise _range_error(normfile, what, getattr(term, "span", None))


def _range_error(normfile: ast.NormFile, what: str, span) -> NormSemanticError:
    return NormSemanticError(
        f"{what} is outside clingo's integer range -{INT_MAX}..{INT_MAX}", span,
        source=normfile.sources.get(span.filename) if span else None,
        hint="clingo integers are 32-bit and would wrap around silently; use smaller numbers "
             "(or a fractional param in a comparison, which is compared exactly)")


_TERM_TYPES = (ast.Num, ast.BinOp, ast.Neg, ast.Func, ast.Var, ast.Const)
_LEAVES = (str, int, Fraction, bool, type(None))  # field values with no terms inside
_CHILD_FIELDS: dict[type, tuple[str, ...]] = {}  # per AST class: its fields other than the span


def _all_terms(node: object) -> Iterator[ast.Term]:
    """Every term (and subterm) under an AST node, in pre-order (the first offending term is the
    one a reader meets first). Iterative, with each class's fields looked up once: a 1 MB rule
    file has ~10^6 nodes, and nested generators over ``dataclasses.fields`` cost ~0.6 s there."""
    stack = [node]
    while stack:
        node = stack.pop()
        kind = type(node)
        if kind is ast.Var:  # the commonest node, with nothing inside
            yield node
            continue
        if isinstance(node, _TERM_TYPES):
            yield node
        if isinstance(node, (tuple, list)):
            stack.extend(reversed(node))
            continue
        names = _CHILD_FIELDS.get(kind)
        if names is None:
            names = (tuple(f.name for f in dataclasses.fields(node) if f.name != "span")
                     if dataclasses.is_dataclass(node) else ())
            _CHILD_FIELDS[kind] = names
        for name in reversed(names):
            child = getattr(node, name)
            if not isinstance(child, _LEAVES):
                stack.append(child)


def _constant_value(term: ast.Term, table: SymbolTable) -> int | None:
    """The exact integer value of an integer constant term (literals, integer params, + - *
    / \\ and negation over them), or None when it is not one (variables, symbols, fractions,
    division by zero). Division and modulo cannot grow a value, so they are only followed."""
    if isinstance(term, ast.Num):
        return term.value.numerator if term.value.denominator == 1 else None
    if isinstance(term, ast.Const):
        value = table.params.get(term.name)
        return int(value) if value is not None and value.denominator == 1 else None
    if isinstance(term, ast.Neg):
        inner = _constant_value(term.operand, table)
        return None if inner is None else -inner
    if not isinstance(term, ast.BinOp):
        return None
    left, right = _constant_value(term.left, table), _constant_value(term.right, table)
    if left is None or right is None:
        return None
    if term.op in "+-*":
        return {"+": left + right, "-": left - right, "*": left * right}[term.op]
    if right == 0:
        return None
    quotient = int(Fraction(left, right))  # truncation toward zero, like clingo
    return quotient if term.op == "/" else left - quotient * right


# ---------------------------------------------------------------- small helpers


def _names(groups) -> set[str]:
    return {v.name for group in groups for v in group}


def _ordered_vars(head_args: list[ast.Term], body: Iterable[ast.Literal]) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for arg in head_args:
        for var in ast.term_vars(arg):
            seen.setdefault(var.name)
    for literal in body:
        for var in ast.literal_vars(literal):
            seen.setdefault(var.name)
    return tuple(seen)


def _tuple(variables: tuple[str, ...]) -> str:
    if not variables:
        return "()"
    if len(variables) == 1:
        return f"({variables[0]},)"
    return f"({','.join(variables)})"


def _op_word(op: str) -> str:
    return {"F": "forbid", "P": "permit", "O": "oblige", "Do": "do"}[op]


def _show_atom(atom: ast.Atom) -> str:
    return Compiler(ast.NormFile(()), SymbolTable()).atom(atom)


def compile_file(normfile: ast.NormFile, table: SymbolTable, joint: bool = False,
                 guarded: bool = False) -> Compiled:
    """The compiled program; ``guarded``: each norm, constraint and invariant switched by its
    own external atom ``_on(name)`` (``Compiled.guards``), for unsatisfiable cores."""
    return Compiler(normfile, table, joint, guarded).run()
