"""``guardian explain``: why a status atom holds, why an action is in no CAS, why an agent is
infeasible. Every answer cites the rule (name, title, file:line) and the binding it used.

* ``why``: the rules that derive a status atom of the least status set (Definition 4.1's
  closure adds P and Do to an O);
* ``why_not``: every reason an action is in no CAS: it is not an action of this state (a ``for``
  condition fails), its precondition fails (the first failing ``requires`` condition with the
  missing fact, or the fact that must be absent), a norm forbids it, or adding it breaks an
  action constraint or an invariant (the conditions of Definition 4.1 that fail);
* ``why_infeasible``: minimal sets of norms, constraints and invariants that clash, from
  clingo's unsatisfiable cores on one guarded grounding (with its members alone the agent is
  infeasible; leaving out any one of them makes it feasible), and the smallest changes to the
  state, facts removed and added, that make it feasible, by one optimisation
  (:mod:`engine.clash`).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any, Callable

from engine import clash
from engine.compiler import GUARDED_KINDS
from engine.diagnostics import LimitExceeded, RequestError
from engine.limits import Budget
from engine.language import ast


@dataclass
class Explanation:
    question: str
    agent: str
    holds: bool  # the atom is derived / the action is available / the agent is feasible
    reasons: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"question": self.question, "agent": self.agent, "holds": self.holds, "reasons": self.reasons}

    def text(self) -> str:
        lines = [f"{self.question} (agent {self.agent}): {'yes' if self.holds else 'no'}"]
        lines.extend(f"  - {reason['text']}" for reason in self.reasons)
        return "\n".join(lines)


def _ground_term(text: str, what: str):
    from engine.facts import read_term

    _require_text(text, what)
    symbol = read_term(text.strip(), what)
    if symbol is None or symbol.type.name != "Function" or not symbol.arguments:
        raise RequestError(f"{what}: {text.strip()!r} is not a ground action such as fire_at_drone(b1,r1)")
    return symbol


def _require_text(text: Any, what: str) -> None:
    if not isinstance(text, str):
        raise RequestError(f"{what}: a text such as \"F fire_at_drone(b1,r1)\", not a {type(text).__name__}")


def _status(text: str) -> tuple[str, Any]:
    _require_text(text, "--why")
    op, _, rest = text.strip().partition(" ")
    if op not in ("F", "P", "O", "Do"):
        raise RequestError(f"--why: a status atom starts with F, P, O or Do, e.g. \"F fire_at_drone(b1,r1)\", "
                           f"not {text.strip()!r}")
    return op, _ground_term(rest, "--why")


def _with_metadata(program, entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The provenance entries with their norms' metadata (article, jurisdiction, validity)."""
    from engine.metadata import describe

    norms = {n.name: n for n in program.normfile.of_type(ast.Norm)}
    return [dict(entry, metadata=dict(norms[entry["rule"]].metadata) if entry["rule"] in norms else {},
                 cited=describe(norms.get(entry["rule"]))) for entry in entries]


def _cite(entry: dict[str, Any]) -> str:
    title = f' "{entry["title"]}"' if entry.get("title") else ""
    where = f" at {entry['file']}:{entry['line']}" if entry.get("file") else ""
    binding = ", ".join(f"{k}={v}" for k, v in entry.get("bindings", {}).items())
    via = f" (via {entry['via']})" if entry.get("via") else ""
    return f"{entry['rule']}{title}{entry.get('cited', '')}{where}" + (f" with {binding}" if binding else "") + via


# ---------------------------------------------------------------- why


def why(program, state, atom_text: str, joint: bool = False) -> Explanation:
    op, action = _status(atom_text)
    atom = f"{op} {action}"
    agent = "joint" if joint else str(action.arguments[0])
    result = _lss(program, state, agent, joint)
    if not result.feasible and result.lss is None:
        return Explanation(f"why {atom}", agent, False, [{"kind": "infeasible", "text": result.reason}])
    if atom not in (result.lss or []):
        return Explanation(f"why {atom}", agent, False, [
            {"kind": "not-derived", "text": f"{atom} is not in the least status set: no norm derives it"
             + ("" if op != "Do" else " (a Do outside the LSS is a choice of some feasible status sets)")}])
    entries = _with_metadata(program, (result.provenance or {}).get(atom, []))
    reasons = [dict(entry, kind="rule", text=_cite(entry)) for entry in entries]
    return Explanation(f"why {atom}", agent, True, reasons or [{"kind": "closure", "text": "the closure"}])


def _lss(program, state, agent: str, joint: bool):
    answer = program.solve(state, mode="lss", agents=None if joint else [agent], joint=joint, explain=True)
    return answer.agents["joint"] if joint else answer[agent]


# ---------------------------------------------------------------- why not


def why_not(program, state, action_text: str, joint: bool = False) -> Explanation:
    action = _ground_term(action_text, "--why-not")
    agent = "joint" if joint else str(action.arguments[0])
    question = f"why not {action}"
    declared = program.table.actions.get((action.name, len(action.arguments)))
    if declared is None:
        raise RequestError(f"--why-not: {action.name}/{len(action.arguments)} is not a declared action")
    reasons = _precondition_reasons(program, state, declared, action)
    if reasons and reasons[0]["kind"] == "not-an-action":
        return Explanation(question, agent, False, reasons)
    result = program.solve(state, mode="cas", agents=None if joint else [agent], joint=joint, explain=True)
    group = result.agents["joint"] if joint else result[agent]
    if group.feasible and any(str(action) in cas for cas in group.cas):
        return Explanation(question, agent, True, [{"kind": "available", "text": f"{action} is in a CAS: "
                                                    + "{" + ", ".join(next(c for c in group.cas if str(action) in c))
                                                    + "}"}])
    if not group.feasible:
        reasons.append({"kind": "infeasible", "text": f"the agent has no feasible status set: {group.reason}"})
        return Explanation(question, agent, False, reasons)
    forbidden = f"F {action}"
    for entry in _with_metadata(program, (group.provenance or {}).get(forbidden, [])):
        reasons.append(dict(entry, kind="forbidden", text=f"forbidden by {_cite(entry)}"))
    if not reasons:
        reasons.extend(_violation_reasons(program, state, group, action, agent, joint))
    return Explanation(question, agent, False, reasons)


def _violation_reasons(program, state, group, action, agent: str, joint: bool) -> list[dict[str, Any]]:
    """What fails when the action is added to the least status set (Definition 4.1)."""
    wanted = sorted(set(group.lss or []) | {f"P {action}", f"Do {action}"})
    check = program.check(state, wanted, agent=None if joint else agent, joint=joint)
    found = [{"kind": "condition", "condition": v.condition, "rule": v.source, "text": v.message}
             for v in check.violations]
    return found or [{"kind": "choice", "text": "its status set is feasible, but every extension to a CAS with it "
                      "violates an action constraint or an invariant together with other actions"}]


def _precondition_reasons(program, state, declared: ast.Action, action) -> list[dict[str, Any]]:
    """The first ``for`` and ``requires`` condition that fails for this action instance."""
    binding = _head_binding(declared.head, action)
    if binding is None:
        return [{"kind": "not-an-action", "text": f"{action} does not match the declaration of {declared.head.name}"}]
    for kind, literals in (("not-an-action", declared.domain), ("precondition", declared.requires)):
        failed = _first_failing(program, state, literals, binding)
        if failed is not None:
            literal, reason = failed
            clause = "for" if kind == "not-an-action" else "requires"
            where = f"{literal.span.filename}:{literal.span.line}" if literal.span else "?"
            lead = (f"{action} is not an action in this state" if kind == "not-an-action"
                    else "its precondition fails")
            return [{"kind": kind, "condition": _literal_text(literal, binding), "file": where,
                     "text": f"{lead}: `{clause} {_literal_text(literal, binding)}` ({where}) {reason}"}]
    return []


def _head_binding(head: ast.Atom, action) -> dict[str, str] | None:
    binding: dict[str, str] = {}
    for term, value in zip(head.args, action.arguments):
        if isinstance(term, ast.Var):
            if binding.setdefault(term.name, str(value)) != str(value):
                return None
        elif isinstance(term, ast.Const) and term.name != str(value):
            return None
    return binding


def _first_failing(program, state, literals, binding: dict[str, str]):
    """(literal, why) of the first literal whose prefix of conditions has no solution, or None.
    Positive conditions are tried first, in order, then the others (their variables are bound
    by then, as the checker's safety rule guarantees)."""
    ordered = [lit for lit in literals if isinstance(lit, ast.StateLiteral) and not lit.negated]
    ordered += [lit for lit in literals if lit not in ordered]
    for index, literal in enumerate(ordered):
        if _solutions(program, state, ordered[:index + 1], binding):
            continue
        free = sorted({v.name for v in ast.literal_vars(literal)} - set(binding))
        witnesses = _solutions(program, state, ordered[:index], binding, free) if free else []
        return literal, _why_failing(literal, {**binding, **(witnesses[0] if witnesses else {})})
    return None


def _why_failing(literal, binding: dict[str, str]) -> str:
    text = _literal_text(literal, binding)
    if isinstance(literal, ast.StateLiteral) and not literal.negated:
        ground = not any(v.name not in binding for arg in literal.atom.args for v in ast.term_vars(arg))
        return f"is false: the state lacks {text}" if ground else f"is false: no fact matches {text}"
    if isinstance(literal, ast.StateLiteral):
        return f"is false: the state holds {text[4:]}"
    return "is false in this state"


def _solutions(program, state, literals, binding: dict[str, str], shown: list[str] = ()) -> list[dict[str, str]]:
    """The bindings of ``shown`` that satisfy ``literals`` in ``state`` and the program's
    definitions ([{}] when some binding does and nothing is shown; [] when none does)."""
    import clingo

    from engine.compiler import Compiler
    from engine.facts import state_to_text

    compiler = Compiler(program.normfile, program.table)
    rules = [_define_rule(compiler, item) for item in program.normfile.of_type(ast.Define)]
    fixed = [f"{name}={value}" for name, value in binding.items()]
    body = ", ".join(fixed + [compiler.literal(lit, None, None) for lit in literals]) or "#true"
    head = f"__wn_ok(({','.join(shown)},))" if shown else "__wn_ok"
    control = clingo.Control(["--warn=none"])
    try:
        control.add("base", [], "\n".join([state_to_text(state), *rules, f"{head} :- {body}.",
                                           f"#show __wn_ok/{1 if shown else 0}."]))
        control.ground([("base", [])], context=compiler.out.context())
    except RuntimeError:  # a condition clingo cannot ground alone here: no detail, not a failure
        return [{}]
    found: list[dict[str, str]] = []

    def read(model) -> None:
        for symbol in sorted(model.symbols(shown=True)):
            values = symbol.arguments[0].arguments if shown else []
            found.append(dict(zip(shown, map(str, values))))
    control.solve(on_model=read)
    return found


def _define_rule(compiler, item: ast.Define) -> str:
    head = compiler.atom(item.head)
    body = compiler.state_body(item.body)
    return f"{head} :- {body}." if body else f"{head}."


def _literal_text(literal, binding: dict[str, str]) -> str:
    def term(t) -> str:
        if isinstance(t, ast.Var):
            return binding.get(t.name, t.name)
        if isinstance(t, ast.Anon):
            return "_"
        if isinstance(t, ast.Const):
            return t.name
        if isinstance(t, ast.Num):
            return str(t.value)
        if isinstance(t, ast.Str):
            return t.value
        if isinstance(t, ast.Func):
            return f"{t.name}({', '.join(term(a) for a in t.args)})"
        if isinstance(t, ast.BinOp):
            return f"{term(t.left)} {t.op} {term(t.right)}"
        return f"-{term(t.operand)}"

    if isinstance(literal, ast.Comparison):
        return f"{term(literal.left)} {literal.op} {term(literal.right)}"
    atom = literal.atom
    text = atom.name + (f"({', '.join(term(a) for a in atom.args)})" if atom.args else "")
    return ("not " if getattr(literal, "negated", False) else "") + text


# ---------------------------------------------------------------- why infeasible


def progress_line(what: str) -> Callable[[int, int], None]:
    """A one-line counter on stderr for long searches, when stderr is a terminal (else nothing)."""
    if not sys.stderr.isatty():
        return lambda done, total: None

    def show(done: int, total: int) -> None:
        end = "\n" if done == total else ""
        print(f"\r{what}: {done}/{total}", end=end, file=sys.stderr, flush=True)
    return show


def why_infeasible(program, state, agent: str, joint: bool = False,
                   progress: Callable[[int, int], None] = lambda done, total: None,
                   max_clashes: int = clash.MAX_CLASHES, repairs: bool = True) -> Explanation:
    """Disjoint minimal clashing sets of norms, constraints and invariants (from clingo's
    unsatisfiable cores, :func:`engine.clash.minimal_clashes`), then (unless ``repairs`` is
    false) the smallest changes to the state that make the agent feasible
    (:func:`engine.clash.smallest_repairs`)."""
    from engine.program import _agent_text

    # validated and in normal form before it becomes program text: a non-ASCII name such as
    # "é" made clingo's parser abort the process (PANIC in its logger callback)
    agent = "joint" if joint else _agent_text(agent)
    question = "why infeasible"
    budget = Budget(program.limits)  # one clock for the whole answer
    guarded = clash.guarded_program(program, state, agent, joint, budget)
    # Feasible: asked through the product's solve as well, which refuses an agent the program
    # does not know. Not when infeasible: the product then explains its bottom, which costs
    # seconds on big states, and an agent that is infeasible has norms that name it.
    if guarded.clash(guarded.literals) is None and _feasible(program, state, agent, joint):
        return Explanation(question, agent, True, [{"kind": "feasible", "text": "the agent is feasible"}])
    items = {item.name: item for item in program.normfile.items if isinstance(item, GUARDED_KINDS)}
    reasons = []
    for rules in clash.search_clashes(guarded, max_clashes, progress):
        reasons.append({"kind": "clash", "rules": rules, "members": [_item_entry(items[name]) for name in rules],
                        "text": "a minimal clashing set (leaving out any one of them makes the agent feasible): "
                        + "; ".join(_item_text(items[name]) for name in rules)})
    if not repairs:
        return Explanation(question, agent, False, reasons)
    try:
        reasons.extend(_repair_reasons(clash.smallest_repairs(program, state, agent, joint, budget)))
    except LimitExceeded as err:  # the clashes stand; say why the repairs are missing
        reasons.append({"kind": "repair-note", "text": f"state repairs not searched to the end: {err}"})
    return Explanation(question, agent, False, reasons)


def _feasible(program, state, agent: str, joint: bool) -> bool:
    """Has the agent a feasible status set? (one CAS is enough to know)"""
    answer = program.solve(state, mode="cas", agents=None if joint else [agent], joint=joint, limit=1)
    return answer.agents["joint" if joint else agent].feasible


def _item_text(item) -> str:
    kind = type(item).__name__.lower()
    title = f' "{item.title}"' if item.title else ""
    where = f" at {item.span.filename}:{item.span.line}" if item.span else ""
    return f"{kind} {item.name}{title}{where}"


def _item_entry(item) -> dict[str, Any]:
    """A clash member as data (as ``_item_text`` says it)."""
    return {"rule": item.name, "kind": type(item).__name__.lower(), "title": item.title,
            "file": item.span.filename if item.span else None, "line": item.span.line if item.span else None}


def _repair_reasons(repairs: clash.Repairs) -> list[dict[str, Any]]:
    """One reason per smallest change (``-`` a fact removed, ``+`` a fact added), then how the
    search was bounded."""
    if not repairs.changes:
        found = [{"kind": "repair", "remove": [], "add": [], "size": None,
                  "text": "no change to the state's facts (over these candidates) makes the agent feasible"}]
    else:
        size = repairs.changes[0].size
        found = [{"kind": "repair", "remove": list(c.remove), "add": list(c.add), "size": size,
                  "text": f"smallest change to the state ({size} fact{'s' if size != 1 else ''}): {c.text()}"}
                 for c in repairs.changes]
    if not repairs.complete:
        found.append({"kind": "repair-note", "text": f"more smallest changes exist; the first "
                      f"{len(repairs.changes)} are listed"})
    return found + [{"kind": "repair-note", "text": note} for note in repairs.notes]
