"""``guardian norms lint``: the mistakes that a rule set can make and still pass ``norms check``.

Every finding has a code, a severity, ``file:line:col`` and a fix hint. One run reports every
syntax error (each item is parsed on its own after the first), every static error (the checker
runs again without the item it refused) and every lint finding. The checks, with their codes:

==================== ======== ==============================================================
code                 severity what
==================== ======== ==============================================================
syntax / check       error    the file would be refused by ``norms check``
unknown-predicate    error    a body predicate that no fact declaration, definition or effect
                              provides (only when the file declares its facts); ``warning``
                              without declarations when the name is close to another one
unused-variable      warning  a named variable written once (write ``_``)
unused-param         warning  a param no rule reads
never-fires          warning  a norm whose body cannot hold (``p(X), not p(X)``, ``1 > 2``)
never-valid          warning  a norm whose ``valid_to`` is before its ``valid_from``
permit-no-effect     warning  ``permit`` on an action that nothing forbids and no rule reads
permit-vs-forbid     warning  ``permit`` and ``forbid`` of one action that can both fire (the
                              agent is then infeasible: a permission is no exception)
obligation-conflict  warning  ``oblige``/``do`` and ``forbid`` of one action that can both fire
cross-agent          warning  an action constraint over two agents' actions: per-agent solving
                              never sees them together (only ``--joint`` does)
duplicate-norm       warning  a norm with the same modality, action and conditions as another
shadowed-norm        warning  a norm whose conditions include another's (it adds nothing)
reserved-name        warning  a keyword used as a name
empty-file           warning  a rule set with no item
no-vocabulary        note     the file declares no ``fact``: predicates cannot be checked
==================== ======== ==============================================================

A finding is silenced by ``# lint: ignore CODE`` on its line or the line above.
"""

from __future__ import annotations

import difflib
import re
from collections import Counter
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Iterable, Iterator

from engine.diagnostics import NormError, NormSemanticError, NormSyntaxError, Span, render
from engine.fmt import ITEM_START
from engine.language import ast, parser
from engine.language.checks import SymbolTable, check, item_conditions

# Names that read as keywords: the grammar's, and the status words of rule bodies.
KEYWORDS = frozenset(parser.KEYWORDS) | {"forbidden", "permitted", "obligatory", "done"}
IGNORE = re.compile(r"#\s*lint:\s*ignore\s+([\w, -]+)")
MAX_CHECK_ROUNDS = 200  # the checker re-runs once per refused item; a file has at most this many errors
SEVERITY_ORDER = {"error": 0, "warning": 1, "note": 2}


@dataclass(frozen=True)
class Finding:
    code: str
    severity: str  # error | warning | note
    message: str
    span: Span | None
    hint: str | None = None

    def render(self, sources: dict[str, str]) -> str:
        source = sources.get(self.span.filename) if self.span else None
        return render(f"{self.message} [{self.code}]", self.span, source, self.hint, kind=self.severity)

    def to_dict(self) -> dict:
        span = self.span
        return {"code": self.code, "severity": self.severity, "message": self.message, "hint": self.hint,
                "file": span.filename if span else None, "line": span.line if span else None,
                "column": span.column if span else None}


@dataclass
class LintResult:
    findings: list[Finding]
    sources: dict[str, str]
    refused: bool  # a syntax or static error: `norms check` would refuse the file


def lint_file(path: str | Path, params: dict[str, Fraction] | None = None,
              include_roots: Iterable[str | Path] = (), valid_on=None) -> LintResult:
    """Every finding of one rule file (and its includes). Unreadable files raise NormError."""
    from engine.language.parser import parse_file

    path = Path(path)
    try:
        normfile = parse_file(path, include_roots)
    except NormSyntaxError as err:
        if err.span is None or err.source is None:
            raise
        return LintResult(syntax_findings(err.source, err.span.filename), {err.span.filename: err.source}, True)
    return lint_normfile(normfile, params, valid_on)


def lint_normfile(normfile: ast.NormFile, params: dict[str, Fraction] | None = None, valid_on=None) -> LintResult:
    from engine.metadata import valid_on as in_force_on

    normfile = in_force_on(normfile, valid_on)
    findings, table = _static_findings(normfile, params)
    kept = _without_refused(normfile, findings)
    findings.extend(_lint_checks(kept, table))
    findings = _not_ignored(findings, normfile.sources)
    findings.sort(key=_order)
    return LintResult(findings, dict(normfile.sources), any(f.code in ("syntax", "check") for f in findings))


def _order(finding: Finding) -> tuple:
    span = finding.span
    return (span.filename if span else "", span.line if span else 0, span.column if span else 0,
            SEVERITY_ORDER[finding.severity], finding.code)


# ---------------------------------------------------------------- every error, not only the first


def syntax_findings(text: str, filename: str) -> list[Finding]:
    """Each item parsed alone (the rest blanked, positions kept): one finding per broken item."""
    from engine.language.parser import parse_text

    starts = [m.start(1) for m in ITEM_START.finditer(text)] or [0]
    if starts[0] != 0:
        starts.insert(0, 0)
    findings = []
    for begin, end in zip(starts, starts[1:] + [len(text)]):
        alone = _blank(text, begin, end)
        if not alone.strip():
            continue
        try:
            parse_text(alone, filename)
        except NormError as err:
            findings.append(Finding("syntax", "error", err.message, err.span, err.hint))
    return findings


def _blank(text: str, begin: int, end: int) -> str:
    """``text`` with everything outside [begin, end) turned to spaces, line breaks kept."""
    def spaces(part: str) -> str:
        return re.sub(r"[^\n]", " ", part)
    return spaces(text[:begin]) + text[begin:end] + spaces(text[end:])


def _static_findings(normfile: ast.NormFile, params) -> tuple[list[Finding], SymbolTable]:
    """The checker's errors, all of them: after each, the item holding it is left out."""
    from engine.compiler import check_numbers

    from engine.exceptions import compile_exceptions

    findings: list[Finding] = []
    items = list(normfile.items)
    for _ in range(MAX_CHECK_ROUNDS):
        current = ast.NormFile(tuple(items), normfile.sources)
        try:
            table = check(compile_exceptions(current), params)
            check_numbers(compile_exceptions(current), table)
            return findings, table
        except NormSemanticError as err:
            findings.append(Finding("check", "error", err.message, err.span, err.hint))
            holder = _item_at(items, err.span)
            if holder is None:
                break
            items.remove(holder)
    return findings, SymbolTable()


def _item_at(items: list[ast.Item], span: Span | None) -> ast.Item | None:
    if span is None:
        return None
    for item in items:
        where = item.span
        if where and where.filename == span.filename and where.line <= span.line <= (where.end_line or where.line):
            return item
    return None


def _without_refused(normfile: ast.NormFile, findings: list[Finding]) -> ast.NormFile:
    refused = {id(_item_at(list(normfile.items), f.span)) for f in findings}
    return ast.NormFile(tuple(i for i in normfile.items if id(i) not in refused), normfile.sources)


def _not_ignored(findings: list[Finding], sources: dict[str, str]) -> list[Finding]:
    def ignored(finding: Finding) -> bool:
        if finding.span is None or finding.code in ("syntax", "check"):
            return False
        rows = sources.get(finding.span.filename, "").splitlines()
        for number in (finding.span.line - 1, finding.span.line - 2):
            if 0 <= number < len(rows):
                match = IGNORE.search(rows[number])
                if match and finding.code in re.split(r"[,\s]+", match.group(1)):
                    return True
        return False
    return [f for f in findings if not ignored(f)]


# ---------------------------------------------------------------- the lint checks


def _lint_checks(normfile: ast.NormFile, table: SymbolTable) -> list[Finding]:
    if not normfile.items:
        return [Finding("empty-file", "warning", "the rule set is empty", None,
                        "declare actions and norms: `action a(A) for agent(A).`")]
    findings: list[Finding] = []
    for check_ in (_unknown_predicates, _unused_variables, _unused_params, _never_fires, _never_valid, _permissions,
                   _obligation_conflicts, _cross_agent, _duplicates, _reserved_names):
        findings.extend(check_(normfile, table))
    return findings


def _body_atoms(item: ast.Item) -> Iterator[ast.Atom]:
    """State atoms read by conditions (not heads, not effects)."""
    for literal in item_conditions(item):
        if isinstance(literal, ast.StateLiteral):
            yield literal.atom


def _unknown_predicates(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    provided = set(table.facts) | table.defined | table.affected
    reads = [atom for item in normfile.items for atom in _body_atoms(item)]
    uses = Counter(atom.signature for atom in reads)
    declared = bool(table.facts)
    if not declared:
        yield Finding("no-vocabulary", "note", "the rule set declares no `fact`: its predicates cannot be checked",
                      Span(next(iter(normfile.sources), "<string>"), 1, 1),
                      "declare what a state holds, e.g. `fact drone(D: symbol).`, and lint finds misspelt names")
    names = sorted({name for name, _ in provided | set(uses)})
    by_name = Counter(atom.name for atom in reads)
    provided_names = {name for name, _ in provided}
    for atom in reads:
        if atom.signature in provided:
            continue
        others = [n for n in names if n != atom.name]
        close = difflib.get_close_matches(atom.name, others, n=1, cutoff=0.8)
        if declared:
            hint = f"did you mean '{close[0]}'?" if close else \
                f"declare it: `fact {atom.name}{_args_text(len(atom.args))}.` or define it"
            yield Finding("unknown-predicate", "error",
                          f"'{atom.name}/{len(atom.args)}' is read here but no fact declaration, definition "
                          "or effect provides it", atom.span, hint)
        elif close and uses[atom.signature] == 1 and (by_name[close[0]] > 1 or close[0] in provided_names):
            yield Finding("unknown-predicate", "warning",
                          f"'{atom.name}' is used only here, and '{close[0]}' elsewhere", atom.span,
                          f"did you mean '{close[0]}'? (declare the facts with `fact` to be sure)")


def _args_text(arity: int) -> str:
    return "(" + ", ".join(f"X{i}" for i in range(1, arity + 1)) + ")" if arity else ""


def _variable_groups(item: ast.Item) -> Iterator[tuple[list[ast.Var], set[str]]]:
    """(occurrences, names the head gives meaning to) per scope of an item."""
    if isinstance(item, ast.Objective):
        for element in item.elements:
            found = [v for lit in (element.literal, *element.conditions) for v in ast.literal_vars(lit)]
            if element.weight is not None:
                found.extend(ast.term_vars(element.weight))
            yield found, set()
        return
    heads: list[ast.Atom | ast.Comparison] = []
    if isinstance(item, ast.Define):
        heads.append(item.head)
    elif isinstance(item, ast.Action):
        heads.append(item.head)
        for group in item.effects:
            heads.extend(group.adds + group.deletes)
    elif isinstance(item, ast.Norm):
        heads.append(item.action)
    elif isinstance(item, (ast.Invariant, ast.Constraint)) and item.head is not None:
        heads.append(item.head)
    found = [v for lit in item_conditions(item) for v in ast.literal_vars(lit)]
    for head in heads:
        found.extend(ast.literal_vars(head) if isinstance(head, ast.Comparison)
                     else (v for arg in head.args for v in ast.term_vars(arg)))
    head_names = set()
    if isinstance(item, ast.Norm):  # a head variable the body leaves free ranges over the domain
        head_names = {v.name for arg in item.action.args for v in ast.term_vars(arg)}
    yield found, head_names


def _unused_variables(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for item in normfile.items:
        for occurrences, head_names in _variable_groups(item):
            counts = Counter(v.name for v in occurrences)
            for var in occurrences:
                if counts[var.name] == 1 and var.name not in head_names:
                    yield Finding("unused-variable", "warning", f"the variable {var.name} is used only once",
                                  var.span or item.span, "write `_` where any value will do")


def _all_terms(item: ast.Item) -> Iterator[ast.Term]:
    stack: list[object] = [item]
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.Var, ast.Anon, ast.Const, ast.Num, ast.Str, ast.Func, ast.BinOp, ast.Neg)):
            yield node
        if isinstance(node, (tuple, list)):
            stack.extend(node)
        elif hasattr(node, "__dataclass_fields__"):
            stack.extend(getattr(node, name) for name in node.__dataclass_fields__ if name != "span")


def _unused_params(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    read = {t.name for item in normfile.items if not isinstance(item, ast.Param)
            for t in _all_terms(item) if isinstance(t, ast.Const)}
    for param in normfile.of_type(ast.Param):
        if param.name not in read:
            yield Finding("unused-param", "warning", f"param '{param.name}' is never read", param.span,
                          "remove it, or use it in a comparison (`S >= " + param.name + "`)")


def _never_fires(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for norm in normfile.of_type(ast.Norm):
        reason = _contradiction(norm.body, table)
        if reason:
            yield Finding("never-fires", "warning", f"norm '{norm.name}' can never fire: {reason}", norm.span,
                          "remove the contradictory condition")


def _never_valid(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for norm in normfile.of_type(ast.Norm):
        start, end = norm.meta("valid_from"), norm.meta("valid_to")
        if start and end and end < start:  # ISO dates compare as text
            yield Finding("never-valid", "warning", f"norm '{norm.name}' is valid from {start} to {end}: never",
                          norm.span, "swap the dates, or remove the norm")


def _contradiction(body: tuple[ast.Literal, ...], table: SymbolTable) -> str | None:
    positive = {lit.atom for lit in body if isinstance(lit, ast.StateLiteral) and not lit.negated}
    for lit in body:
        if isinstance(lit, ast.StateLiteral) and lit.negated and lit.atom in positive:
            return f"it needs both {_atom_text(lit.atom)} and not {_atom_text(lit.atom)}"
        if isinstance(lit, ast.Comparison):
            left, right = _constant(lit.left, table), _constant(lit.right, table)
            if left is not None and right is not None and not _compare(lit.op, left, right):
                return f"{left} {lit.op} {right} is false"
    return None


def _constant(term: ast.Term, table: SymbolTable) -> Fraction | None:
    if isinstance(term, ast.Num):
        return term.value
    if isinstance(term, ast.Const) and term.name in table.params:
        return table.params[term.name]
    if isinstance(term, ast.Neg):
        inner = _constant(term.operand, table)
        return None if inner is None else -inner
    return None


def _compare(op: str, left: Fraction, right: Fraction) -> bool:
    return {"=": left == right, "!=": left != right, "<": left < right, "<=": left <= right,
            ">": left > right, ">=": left >= right}[op]


def _atom_text(atom: ast.Atom) -> str:
    return atom.name + ("(" + ", ".join(_term_text(a) for a in atom.args) + ")" if atom.args else "")


def _term_text(term: ast.Term) -> str:
    if isinstance(term, ast.Var):
        return term.name
    if isinstance(term, (ast.Const,)):
        return term.name
    if isinstance(term, ast.Num):
        return str(term.value)
    if isinstance(term, ast.Str):
        return term.value
    if isinstance(term, ast.Func):
        return term.name + "(" + ", ".join(_term_text(a) for a in term.args) + ")"
    return "_"


def _norms_by_action(normfile: ast.NormFile) -> dict[tuple[str, int], list[ast.Norm]]:
    grouped: dict[tuple[str, int], list[ast.Norm]] = {}
    for norm in normfile.of_type(ast.Norm):
        grouped.setdefault(norm.action.signature, []).append(norm)
    return grouped


def _read_statuses(normfile: ast.NormFile) -> set[tuple[str, str]]:
    """(op, action name) of every status literal some rule reads."""
    return {(lit.op, lit.atom.name) for item in normfile.items for lit in item_conditions(item)
            if isinstance(lit, ast.StatusLiteral)}


def _overriding(first: ast.Norm, second: ast.Norm) -> bool:
    """One is an exception to the other: where the exception holds, the other does not fire."""
    return first.name in second.overrides or second.name in first.overrides


def _permissions(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    read = _read_statuses(normfile)
    closed = {a.head.signature for a in normfile.of_type(ast.Action) if a.closed}
    for signature, norms in _norms_by_action(normfile).items():
        forbids = [n for n in norms if n.op == "F"]
        for permit in (n for n in norms if n.op == "P"):
            if not forbids and ("P", signature[0]) not in read and signature not in closed:
                yield Finding("permit-no-effect", "warning",
                              f"norm '{permit.name}' permits {signature[0]}, which nothing forbids: it has no effect",
                              permit.span, "whatever no norm forbids is permitted (Definition 4.1); to allow "
                              "the action only under these conditions, forbid it under the others")
            for forbid in forbids:
                if not _overriding(permit, forbid) and _can_both_fire(permit, forbid):
                    yield Finding("permit-vs-forbid", "warning",
                                  f"norms '{permit.name}' (permit) and '{forbid.name}' (forbid) can both fire on "
                                  f"{signature[0]}: the agent is then infeasible", permit.span,
                                  f"a permission is no exception to a prohibition; write `norm {permit.name} overrides "
                                  f"{forbid.name}: ...` if it is an exception, or negate its conditions in "
                                  f"'{forbid.name}'")


def _obligation_conflicts(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for signature, norms in _norms_by_action(normfile).items():
        for must in (n for n in norms if n.op in ("O", "Do")):
            for forbid in (n for n in norms if n.op == "F"):
                if not _overriding(must, forbid) and _can_both_fire(must, forbid):
                    word = "obliges" if must.op == "O" else "does"
                    yield Finding("obligation-conflict", "warning",
                                  f"norm '{must.name}' {word} and '{forbid.name}' forbids {signature[0]}; both can "
                                  "fire, and then the agent is infeasible", must.span,
                                  f"make their conditions exclusive (e.g. a `not` of one of '{forbid.name}''s "
                                  f"conditions in '{must.name}'), if that is what the law means")


def _can_both_fire(first: ast.Norm, second: ast.Norm) -> bool:
    """False only when the two bodies, on the same action instance, plainly exclude each other.

    Facts are read as attributes of their first argument (one value per subject:
    ``car_colour(C, red)`` and ``car_colour(C, green)`` exclude each other, two ``speed(C, S)``
    are one speed); a clash this reading hides is missed, never invented the other way round."""
    renaming = _head_renaming(second.action, first.action)
    if renaming is None:
        return False  # different constants in the heads: never the same action instance
    body = first.body + tuple(_renamed(lit, renaming) for lit in second.body)
    substitution = _unify_attributes(body)
    if substitution is None:
        return False
    body = tuple(_renamed(lit, substitution, keep_free=True) for lit in body)
    return _contradiction(body, SymbolTable()) is None and not _comparisons_clash(body)


def _unify_attributes(body: tuple[ast.Literal, ...]) -> dict[str, ast.Term] | None:
    """A substitution making facts with one predicate and one first argument agree; None when
    two of them hold different constants in the same place."""
    substitution: dict[str, ast.Term] = {}
    grew = True
    while grew:
        grew = False
        subjects: dict[tuple, ast.Atom] = {}
        for literal in body:
            if not isinstance(literal, ast.StateLiteral) or literal.negated or not literal.atom.args:
                continue
            atom = _renamed(literal, substitution, keep_free=True).atom
            key = (atom.name, len(atom.args), atom.args[0])
            other = subjects.setdefault(key, atom)
            for mine, theirs in zip(atom.args[1:], other.args[1:]):
                if mine == theirs or isinstance(mine, ast.Anon) or isinstance(theirs, ast.Anon):
                    continue
                if isinstance(mine, ast.Var):
                    substitution = _bind(substitution, mine.name, theirs)
                elif isinstance(theirs, ast.Var):
                    substitution = _bind(substitution, theirs.name, mine)
                elif _is_value(mine) and _is_value(theirs):
                    return None
                else:
                    continue
                grew = True
    return substitution


def _bind(substitution: dict[str, ast.Term], name: str, value: ast.Term) -> dict[str, ast.Term]:
    bound = {key: (value if isinstance(term, ast.Var) and term.name == name else term)
             for key, term in substitution.items()}
    bound[name] = value
    return bound


def _is_value(term: ast.Term) -> bool:
    return isinstance(term, (ast.Const, ast.Num, ast.Str))


_FLIPPED = {"<": ">", ">": "<", "<=": ">=", ">=": "<=", "=": "=", "!=": "!="}


def _comparisons_clash(body: tuple[ast.Literal, ...]) -> bool:
    """Two comparisons of the same two terms that cannot both hold (``X = N``, ``X < N``), or
    bounds on one variable that leave no integer (``1 <= S, S <= 3`` against ``S > 3``)."""
    relations: dict[tuple, set[str]] = {}
    for literal in body:
        if isinstance(literal, ast.Comparison):
            relations.setdefault((literal.left, literal.right), set()).add(literal.op)
            relations.setdefault((literal.right, literal.left), set()).add(_FLIPPED[literal.op])
    for (left, right), ops in relations.items():
        if not _is_value(left) and not _is_value(right) and _ops_clash(ops):
            return True
    return any(_empty_interval(var, ops_by_value)
               for var, ops_by_value in _bounds(relations).items())


def _ops_clash(ops: set[str]) -> bool:
    clashing = [{"=", "<"}, {"=", ">"}, {"=", "!="}, {"<", ">"}, {"<", ">="}, {">", "<="}, {"<", "="}]
    return any(pair <= ops for pair in clashing)


def _bounds(relations: dict[tuple, set[str]]) -> dict[ast.Term, list[tuple[str, Fraction]]]:
    found: dict[ast.Term, list[tuple[str, Fraction]]] = {}
    for (left, right), ops in relations.items():
        if isinstance(left, ast.Var) and isinstance(right, ast.Num):
            found.setdefault(left, []).extend((op, right.value) for op in ops)
    return found


def _empty_interval(var: ast.Term, bounds: list[tuple[str, Fraction]]) -> bool:
    low, high = Fraction(-10**18), Fraction(10**18)
    for op, value in bounds:
        if op in (">", ">="):
            low = max(low, value + 1 if op == ">" else value)
        elif op in ("<", "<="):
            high = min(high, value - 1 if op == "<" else value)
        elif op == "=":
            low, high = max(low, value), min(high, value)
    excluded = {value for op, value in bounds if op == "!="}
    return low > high or (low == high and low in excluded)


def _head_renaming(source: ast.Atom, target: ast.Atom) -> dict[str, ast.Term] | None:
    renaming: dict[str, ast.Term] = {}
    for mine, theirs in zip(source.args, target.args):
        if isinstance(mine, ast.Var):
            renaming[mine.name] = theirs
        elif isinstance(mine, (ast.Const, ast.Num)) and isinstance(theirs, (ast.Const, ast.Num)) and mine != theirs:
            return None
    return renaming


def _renamed(literal: ast.Literal, renaming: dict[str, ast.Term], keep_free: bool = False) -> ast.Literal:
    """``literal`` with its variables renamed; those ``renaming`` does not name become ``_V``
    (the body-only variables of two norms stay apart) unless ``keep_free``."""
    def term(t: ast.Term) -> ast.Term:
        if isinstance(t, ast.Var):
            return renaming.get(t.name, t if keep_free else ast.Var("_" + t.name))
        if isinstance(t, ast.Func):
            return ast.Func(t.name, tuple(term(a) for a in t.args))
        if isinstance(t, ast.BinOp):
            return ast.BinOp(t.op, term(t.left), term(t.right))
        if isinstance(t, ast.Neg):
            return ast.Neg(term(t.operand))
        return t
    if isinstance(literal, ast.StateLiteral):
        return ast.StateLiteral(ast.Atom(literal.atom.name, tuple(term(a) for a in literal.atom.args)), literal.negated)
    if isinstance(literal, ast.Comparison):
        return ast.Comparison(literal.op, term(literal.left), term(literal.right))
    return literal


def _cross_agent(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for constraint in normfile.of_type(ast.Constraint):
        done = [lit.atom for lit in constraint.body if isinstance(lit, ast.StatusLiteral) and lit.op == "Do"]
        if constraint.head is not None:
            done.append(constraint.head)
        agents = {atom.args[0] for atom in done if atom.args}
        if len(agents) > 1:
            yield Finding("cross-agent", "warning",
                          f"constraint '{constraint.name}' relates the actions of several agents; solving per "
                          "agent never sees them together, so it only acts under --joint", constraint.span,
                          "solve with --joint, or rewrite it about one agent's actions")


def _duplicates(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    norms = normfile.of_type(ast.Norm)
    for index, later in enumerate(norms):
        for earlier in norms[:index]:
            if earlier.op != later.op or earlier.action.signature != later.action.signature:
                continue
            renaming = _head_renaming(later.action, earlier.action)
            if renaming is None or any(not isinstance(a, ast.Var) for a in later.action.args):
                continue
            mine = {_renamed(lit, renaming) for lit in later.body}
            theirs = {_renamed(lit, _identity(earlier)) for lit in earlier.body}
            if mine == theirs:
                yield Finding("duplicate-norm", "warning", f"norm '{later.name}' repeats '{earlier.name}'",
                              later.span, f"remove one of them (first at line {earlier.span.line if earlier.span else '?'})")
            elif theirs < mine:
                yield Finding("shadowed-norm", "warning",
                              f"norm '{later.name}' is shadowed by '{earlier.name}': whenever it fires, so does "
                              f"'{earlier.name}'", later.span, "remove it, or its conditions are not what you meant")
            elif mine < theirs:
                yield Finding("shadowed-norm", "warning",
                              f"norm '{earlier.name}' is shadowed by '{later.name}': whenever it fires, so does "
                              f"'{later.name}'", earlier.span, "remove it, or its conditions are not what you meant")


def _identity(norm: ast.Norm) -> dict[str, ast.Term]:
    return {v.name: v for arg in norm.action.args for v in ast.term_vars(arg)}


def _reserved_names(normfile: ast.NormFile, table: SymbolTable) -> Iterator[Finding]:
    for item in normfile.items:
        name = getattr(item, "name", None)
        if isinstance(name, str) and name in KEYWORDS:
            yield Finding("reserved-name", "warning", f"'{name}' is a keyword of the language, used as a name",
                          item.span, "choose another name; a keyword as a name reads ambiguously")
    seen: set[str] = set()
    for item in normfile.items:
        atoms = list(_body_atoms(item))
        if isinstance(item, ast.Action):
            atoms.append(item.head)
        if isinstance(item, ast.FactDecl):
            atoms.append(ast.Atom(item.predicate, (), item.span))
        for atom in atoms:
            if atom.name in KEYWORDS and atom.name not in seen:
                seen.add(atom.name)
                yield Finding("reserved-name", "warning", f"the predicate '{atom.name}' is a keyword of the language",
                              atom.span or item.span, "rename the predicate")
