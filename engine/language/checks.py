"""Static checks on a parsed norm file: every mistake found here becomes a diagnostic.

Checks: parameters (duplicates, unknown names in arithmetic), declared actions (agent
argument, duplicates, norms/literals about undeclared actions), predicate arities, safety of
variables, fractional numbers outside params, stratified definitions, unique item names.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterable, Iterator

from engine.diagnostics import NormSemanticError, Span
from engine.language import ast
from engine.language.gc_pause import no_cyclic_gc

ORDERING = {"<", "<=", ">", ">="}


@dataclass
class SymbolTable:
    """What the checks learned about the file; the compiler reads it."""

    params: dict[str, Fraction] = field(default_factory=dict)
    actions: dict[tuple[str, int], ast.Action] = field(default_factory=dict)
    predicates: dict[tuple[str, int], Span | None] = field(default_factory=dict)
    defined: set[tuple[str, int]] = field(default_factory=set)
    affected: set[tuple[str, int]] = field(default_factory=set)
    # affected, plus the defined predicates that depend on an affected one (they change with conc)
    changed: set[tuple[str, int]] = field(default_factory=set)
    names: dict[str, ast.Item] = field(default_factory=dict)
    # the declared vocabulary (`fact p(X, Y).`); empty when the file declares none
    facts: dict[tuple[str, int], ast.FactDecl] = field(default_factory=dict)


class Checker:
    def __init__(self, normfile: ast.NormFile, overrides: dict[str, Fraction] | None = None) -> None:
        self.file = normfile
        self.overrides = dict(overrides or {})
        self.table = SymbolTable()
        self._first_use: dict[str, tuple[int, Any]] = {}  # predicate name -> (arity, span) first met

    # ------------------------------------------------------------ entry point
    def run(self) -> SymbolTable:
        self._params()
        self._actions()
        for item in self.file.items:
            self._item_names(item)
        self._predicates()
        for item in self.file.items:
            self._status_placement(item)
            self._numbers_and_params(item)
            self._safety(item)
            self._action_references(item)
        self._stratification()
        self._changed()
        return self.table

    def error(self, message: str, span: Span | None, hint: str | None = None, notes=()) -> NormSemanticError:
        source = self.file.sources.get(span.filename) if span else None
        return NormSemanticError(message, span, hint=hint, source=source, notes=tuple(notes))

    # ------------------------------------------------------------ params
    def _params(self) -> None:
        for param in self.file.of_type(ast.Param):
            if param.name in self.table.params:
                raise self.error(f"param '{param.name}' is declared twice", param.span,
                                 hint="keep one declaration; override values with --param name=value")
            self.table.params[param.name] = param.value
        for name, value in self.overrides.items():
            if name not in self.table.params:
                known = ", ".join(sorted(self.table.params)) or "none"
                raise self.error(f"unknown param '{name}' in override", None,
                                 hint=f"the file declares: {known}")
            self.table.params[name] = Fraction(value)

    # ------------------------------------------------------------ actions
    def _actions(self) -> None:
        for action in self.file.of_type(ast.Action):
            head = action.head
            if not head.args:
                raise self.error(f"action '{head.name}' has no agent argument", head.span,
                                 hint=f"the first argument is the acting agent: `action {head.name}(A) for agent(A).`")
            if head.signature in self.table.actions:
                first = self.table.actions[head.signature].span
                raise self.error(f"action {head.name}/{len(head.args)} is declared twice", head.span,
                                 notes=[f"first declared at {_where(first)}"],
                                 hint="declare each action once; use several `for` conditions to widen its domain")
            self.table.actions[head.signature] = action
            for group in action.effects:
                for atom in group.adds + group.deletes:
                    self.table.affected.add(atom.signature)

    def _action_references(self, item: ast.Item) -> None:
        for atom, span in _action_atoms(item):
            if atom.signature in self.table.actions:
                continue
            same_name = [s for s in self.table.actions if s[0] == atom.name]
            if same_name:
                hint = f"'{atom.name}' is declared with {same_name[0][1]} argument(s)"
            else:
                close = difflib.get_close_matches(atom.name, [s[0] for s in self.table.actions], n=1)
                hint = f"did you mean '{close[0]}'?" if close else \
                    f"declare it first: `action {atom.name}(Agent, ...) for ... requires ... .`"
            raise self.error(f"'{atom.name}/{len(atom.args)}' is not a declared action", atom.span or span, hint=hint)

    def _status_placement(self, item: ast.Item) -> None:
        """Status literals belong in norm bodies; only `do` in action constraints; none elsewhere."""
        if isinstance(item, (ast.Norm, ast.Objective)):
            return
        for literal in _all_literals(item):
            if not isinstance(literal, ast.StatusLiteral):
                continue
            if isinstance(item, ast.Constraint):
                if literal.op != "Do":
                    raise self.error("action constraints can only test `do` atoms", literal.span,
                                     hint="write a norm to react to permissions, obligations or prohibitions")
                continue
            where = {ast.Define: "a definition", ast.Action: "an action declaration",
                     ast.Invariant: "an invariant"}[type(item)]
            raise self.error(f"status literal in {where}", literal.span,
                             hint="definitions, action domains, preconditions, effects and invariants speak "
                             "about the state only; status literals go in norm bodies and action constraints")

    # ------------------------------------------------------------ names
    def _item_names(self, item: ast.Item) -> None:
        name = getattr(item, "name", None)
        if name is None or isinstance(item, ast.Param):
            return
        if name in self.table.names:
            first = self.table.names[name].span
            raise self.error(f"the name '{name}' is used twice", item.span,
                             notes=[f"first used at {_where(first)}"],
                             hint="norms, invariants, constraints and objectives need distinct names")
        self.table.names[name] = item

    # ------------------------------------------------------------ predicate arities
    def _fact_declarations(self, action_names: set[str]) -> None:
        for decl in self.file.of_type(ast.FactDecl):
            if decl.predicate in action_names:
                raise self.error(f"'{decl.predicate}' is an action, declared here as a state fact", decl.span,
                                 hint="actions are declared with `action`; `fact` names what the state holds")
            if decl.signature in self.table.facts:
                first = self.table.facts[decl.signature].span
                raise self.error(f"fact {decl.predicate}/{len(decl.args)} is declared twice", decl.span,
                                 notes=[f"first declared at {_where(first)}"], hint="keep one declaration")
            self._arity(ast.Atom(decl.predicate, tuple(ast.Var(a.name) for a in decl.args), decl.span))
            self.table.facts[decl.signature] = decl

    def _predicates(self) -> None:
        action_names = {name for name, _ in self.table.actions}
        self._fact_declarations(action_names)
        for atom in _state_atoms(self.file):
            if atom.name in action_names:
                raise self.error(f"'{atom.name}' is an action, used here as a state condition", atom.span,
                                 hint=f"to test whether it is done, write `done {atom.name}(...)`")
            self._arity(atom)
        for define in self.file.of_type(ast.Define):
            self.table.defined.add(define.head.signature)
            if define.head.signature in self.table.affected:
                raise self.error(f"'{define.head.name}' is defined by a rule and also changed by an action effect",
                                 define.head.span,
                                 hint="effects may only add or delete state facts; change the facts it is derived from")

    def _changed(self) -> None:
        """Defined predicates whose definitions read (transitively) what effects change: what
        reaches them from an affected predicate, read against the definitions (each edge
        followed once; a fixpoint over all definitions took a pass per link of a chain)."""
        readers: dict[tuple[str, int], set[tuple[str, int]]] = {}  # predicate -> heads that read it
        for define in self.file.of_type(ast.Define):
            for literal in define.body:
                if isinstance(literal, ast.StateLiteral):
                    readers.setdefault(literal.atom.signature, set()).add(define.head.signature)
        changed = set(self.table.affected)
        frontier = list(changed)
        while frontier:
            for head in readers.get(frontier.pop(), ()):
                if head not in changed:
                    changed.add(head)
                    frontier.append(head)
        self.table.changed = changed

    def _arity(self, atom: ast.Atom) -> None:
        # Looked up by name: scanning every predicate for each atom made a 1 MB file take seconds.
        first = self._first_use.setdefault(atom.name, (len(atom.args), atom.span))
        arity, span = first
        if arity != len(atom.args):
            raise self.error(f"'{atom.name}' is used with {len(atom.args)} argument(s) here "
                             f"and with {arity} elsewhere", atom.span,
                             notes=[f"used with {arity} at {_where(span)}"],
                             hint="a predicate has one arity; rename one of them")
        self.table.predicates.setdefault(atom.signature, atom.span)

    # ------------------------------------------------------------ numbers and params
    def _numbers_and_params(self, item: ast.Item) -> None:
        Var = ast.Var  # a variable passes _check_term as it is: most arguments are one, skipped here
        for literal in _all_literals(item):
            if isinstance(literal, ast.Comparison):
                ordering = literal.op in ORDERING
                for side in (literal.left, literal.right):
                    self._check_term(side, arithmetic=ordering and isinstance(side, ast.Const))
            else:
                for arg in literal.atom.args:
                    if type(arg) is not Var:
                        self._check_term(arg, arithmetic=False)
        for atom in _item_atoms(item):
            for arg in atom.args:
                if type(arg) is not Var:
                    self._check_term(arg, arithmetic=False)

    def _check_term(self, term: ast.Term, arithmetic: bool) -> None:
        if isinstance(term, ast.Num) and term.value.denominator != 1:
            raise self.error(f"fractional number {float(term.value):g} in a rule", term.span,
                             hint="declare it as a param (`param lambda = 1.1.`) and use its name")
        if isinstance(term, ast.Const) and arithmetic and term.name not in self.table.params:
            raise self.error(f"unknown param '{term.name}'", term.span,
                             hint=f"declare it: `param {term.name} = ... .` (or use a variable)")
        if isinstance(term, ast.Func):
            for arg in term.args:
                self._check_term(arg, arithmetic=False)
        elif isinstance(term, ast.BinOp):
            self._check_term(term.left, arithmetic=True)
            self._check_term(term.right, arithmetic=True)
        elif isinstance(term, ast.Neg):
            self._check_term(term.operand, arithmetic=True)

    # ------------------------------------------------------------ safety
    def _safety(self, item: ast.Item) -> None:
        if isinstance(item, ast.Define):
            bound = self._bind(item.body, set())
            self._require(_atom_vars(item.head), bound, "the defined atom")
        elif isinstance(item, ast.Action):
            self._action_safety(item)
        elif isinstance(item, ast.Norm):
            head_vars = {v.name for v in _atom_vars(item.action)}
            body_bound = bound_by(item.body, set())
            # Head variables the body leaves free range over the action's declared domain.
            if head_vars <= body_bound:
                self._bind(item.body, set(), bound=body_bound)
            else:
                self._bind(item.body, head_vars)
            self._no_anon(item.action, "a norm's action")
        elif isinstance(item, (ast.Invariant, ast.Constraint)):
            bound = self._bind(item.body, set())
            if isinstance(item.head, ast.Atom):
                self._require(_atom_vars(item.head), bound, "the constraint's head")
            elif isinstance(item.head, ast.Comparison):
                self._require(ast.literal_vars(item.head), bound, "the constraint's head")
            if isinstance(item, ast.Constraint) and not _has_do(item):
                raise self.error(f"action constraint '{item.name}' has no `do` literal", item.span,
                                 hint="action constraints speak about actions done (`do a(X)`); "
                                 "a condition on states only is an `invariant`")
        elif isinstance(item, ast.Objective):
            for element in item.elements:
                body = (element.literal,) + element.conditions
                bound = self._bind(body, set())
                if element.weight is not None:
                    self._require(ast.term_vars(element.weight), bound, "the weight")

    def _action_safety(self, action: ast.Action) -> None:
        head_vars = list(_atom_vars(action.head))
        bound = self._bind(action.domain, set())
        if head_vars and not action.domain:
            raise self.error(f"action '{action.head.name}' has variables but no `for` domain", action.head.span,
                             hint="say which ground actions exist: `action a(D) for drone(D) ...`")
        self._require(head_vars, bound, "the action's arguments",
                      hint="every argument must appear in a positive `for` condition")
        self._no_anon(action.head, "an action's head")
        bound = self._bind(action.requires, bound)
        for group in action.effects:
            inner = self._bind(group.when, bound)
            for atom in group.adds + group.deletes:
                self._require(_atom_vars(atom), inner, "an effect",
                              hint="bind it in the head, `for`, `requires` or the effect's own `when`")
                self._no_anon(atom, "an effect")

    def _bind(self, literals: Iterable[ast.Literal], start: set[str], bound: set[str] | None = None) -> set[str]:
        """The variables the literals bind from ``start`` (``bound``: already computed);
        an unsafe variable, or an `_` in a comparison, is an error."""
        literals = tuple(literals)
        bound = bound_by(literals, start) if bound is None else bound
        Var = ast.Var
        for literal in literals:
            if isinstance(literal, ast.Comparison):
                variables = ast.literal_vars(literal)
            else:  # an atom's arguments, most of them variables: no generator for those
                variables = ()
                for arg in literal.atom.args:
                    if type(arg) is Var:
                        if arg.name not in bound:
                            raise self._unsafe(arg, literal)
                    else:
                        for var in ast.term_vars(arg):
                            if var.name not in bound:
                                raise self._unsafe(var, literal)
            for var in variables:
                if var.name not in bound:
                    raise self._unsafe(var, literal)
            if isinstance(literal, ast.Comparison):
                for side in (literal.left, literal.right):
                    if _contains_anon(side):
                        raise self.error("'_' cannot be used in a comparison", literal.span,
                                         hint="name the variable and bind it in a positive condition")
        return bound

    def _require(self, variables: Iterable[ast.Var], bound: set[str], where: str, hint: str | None = None) -> None:
        for var in variables:
            if var.name not in bound:
                raise self.error(f"unsafe variable {var.name} in {where}", var.span,
                                 hint=hint or f"{var.name} must appear in a positive condition, e.g. `p({var.name})`")

    def _unsafe(self, var: ast.Var, literal: ast.Literal) -> NormSemanticError:
        if isinstance(literal, ast.StateLiteral) and literal.negated:
            why = "it appears only under `not`"
        elif isinstance(literal, ast.Comparison):
            why = "it appears only in a comparison"
        else:
            why = "it appears only inside arithmetic"
        return self.error(f"unsafe variable {var.name}: {why}", var.span,
                          hint=f"bind {var.name} in a positive condition such as `p({var.name})`, "
                          f"or assign it with `{var.name} = ...`")

    def _no_anon(self, atom: ast.Atom, where: str) -> None:
        for arg in atom.args:
            if _contains_anon(arg):
                raise self.error(f"'_' cannot appear in {where}", atom.span, hint="use a named variable")

    # ------------------------------------------------------------ stratification
    def _stratification(self) -> None:
        edges: dict[tuple[Any, Any], bool] = {}  # (head, body predicate) -> through `not`, in file order
        for define in self.file.of_type(ast.Define):
            for literal in define.body:
                if isinstance(literal, ast.StateLiteral):
                    edge = (define.head.signature, literal.atom.signature)
                    edges[edge] = edges.get(edge, False) | literal.negated
        component_of = _components(edges)
        if any(negative and component_of[u] == component_of[v] for (u, v), negative in edges.items()):
            self._unstratified(edges)

    def _unstratified(self, edges: dict[tuple[Any, Any], bool]) -> None:
        """The error, for the component networkx lists first (as this check always has); networkx
        is imported only here, so a file that passes does not pay for its import (~0.15 s)."""
        import networkx as nx

        graph = nx.DiGraph()
        for (u, v), negative in edges.items():
            graph.add_edge(u, v, negative=negative)
        components = list(nx.strongly_connected_components(graph))
        component_of = {node: k for k, component in enumerate(components) for node in component}
        unstratified = {component_of[u] for u, v, negative in graph.edges(data="negative")
                        if negative and component_of[u] == component_of[v]}
        for k, component in enumerate(components):
            if k in unstratified:
                name = sorted(component)[0]
                define = next(d for d in self.file.of_type(ast.Define) if d.head.signature in component)
                raise self.error(f"definitions of {', '.join(f'{n}/{a}' for n, a in sorted(component))} "
                                 "depend on each other through `not`", define.span,
                                 hint=f"{name[0]} must not depend negatively on itself; "
                                 "split it into layers (stratify the definitions)")


def _components(edges: Iterable[tuple[Any, Any]]) -> dict[Any, int]:
    """Each node's strongly connected component (a number), by Tarjan's algorithm without
    recursion (a chain of 10^4 definitions would pass Python's recursion limit)."""
    successors: dict[Any, list] = {}
    for u, v in edges:
        successors.setdefault(u, []).append(v)
        successors.setdefault(v, [])
    index: dict[Any, int] = {}
    low: dict[Any, int] = {}
    component: dict[Any, int] = {}
    stack: list = []
    for root in successors:
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        work = [(root, iter(successors[root]))]
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    work.append((child, iter(successors[child])))
                    break
                if child not in component:  # still on the stack: in this node's component
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:  # the component's root: number it by its index
                    while True:
                        member = stack.pop()
                        component[member] = index[node]
                        if member == node:
                            break
    return component


# ---------------------------------------------------------------- helpers


def _where(span: Span | None) -> str:
    return f"{span.filename}:{span.line}:{span.column}" if span else "?"


def _atom_vars(atom: ast.Atom) -> Iterator[ast.Var]:
    for arg in atom.args:
        yield from ast.term_vars(arg)


def _contains_anon(term: ast.Term) -> bool:
    if isinstance(term, ast.Anon):
        return True
    if isinstance(term, ast.Func):
        return any(_contains_anon(a) for a in term.args)
    if isinstance(term, ast.BinOp):
        return _contains_anon(term.left) or _contains_anon(term.right)
    if isinstance(term, ast.Neg):
        return _contains_anon(term.operand)
    return False


def bound_by(literals: tuple[ast.Literal, ...], start: set[str]) -> set[str]:
    """Variables bound by positive literals and by assignments ``X = expr``, to a fixpoint."""
    bound = set(start)
    assignments = []
    for literal in literals:
        if isinstance(literal, ast.StatusLiteral) or (isinstance(literal, ast.StateLiteral) and not literal.negated):
            for arg in literal.atom.args:
                if isinstance(arg, ast.Var):  # most arguments: no generator for them
                    bound.add(arg.name)
                else:
                    bound.update(v.name for v in ast.binding_vars(arg))
        elif isinstance(literal, ast.Comparison) and literal.op == "=":
            assignments.append(literal)
    changed = bool(assignments)
    while changed:
        changed = False
        for literal in assignments:
            for target, expr in ((literal.left, literal.right), (literal.right, literal.left)):
                if isinstance(target, ast.Var) and target.name not in bound and \
                        all(v.name in bound for v in ast.term_vars(expr)):
                    bound.add(target.name)
                    changed = True
    return bound


def item_conditions(item: ast.Item) -> Iterator[ast.Literal]:
    """The literals an item's conditions read: bodies, domains, requirements, effect and
    objective conditions (not heads)."""
    if isinstance(item, (ast.Define, ast.Norm, ast.Invariant, ast.Constraint)):
        yield from item.body
    elif isinstance(item, ast.Action):
        yield from item.domain
        yield from item.requires
        for group in item.effects:
            yield from group.when
    elif isinstance(item, ast.Objective):
        for element in item.elements:
            yield element.literal
            yield from element.conditions


def _all_literals(item: ast.Item) -> Iterator[ast.Literal]:
    """The conditions, and an invariant's comparison head (it is checked like a condition)."""
    yield from item_conditions(item)
    if isinstance(item, ast.Invariant) and isinstance(item.head, ast.Comparison):
        yield item.head


def _item_atoms(item: ast.Item) -> Iterator[ast.Atom]:
    """Atoms that are not inside a literal (heads, effects)."""
    if isinstance(item, ast.Define):
        yield item.head
    elif isinstance(item, ast.Action):
        yield item.head
        for group in item.effects:
            yield from group.adds
            yield from group.deletes
    elif isinstance(item, ast.Norm):
        yield item.action
    elif isinstance(item, (ast.Invariant, ast.Constraint)) and isinstance(item.head, ast.Atom):
        yield item.head


def _state_atoms(normfile: ast.NormFile) -> Iterator[ast.Atom]:
    for item in normfile.items:
        for literal in _all_literals(item):
            if isinstance(literal, ast.StateLiteral):
                yield literal.atom
        if isinstance(item, ast.Define):
            yield item.head
        elif isinstance(item, ast.Action):
            for group in item.effects:
                yield from group.adds
                yield from group.deletes
        elif isinstance(item, ast.Invariant) and isinstance(item.head, ast.Atom):
            yield item.head


def _action_atoms(item: ast.Item) -> Iterator[tuple[ast.Atom, Span | None]]:
    if isinstance(item, ast.Norm):
        yield item.action, item.span
    if isinstance(item, ast.Constraint) and item.head is not None:
        yield item.head, item.span
    for literal in _all_literals(item):
        if isinstance(literal, ast.StatusLiteral):
            yield literal.atom, literal.span


def _has_do(constraint: ast.Constraint) -> bool:
    return constraint.head is not None or any(
        isinstance(lit, ast.StatusLiteral) and lit.op == "Do" for lit in constraint.body)


def check(normfile: ast.NormFile, overrides: dict[str, Fraction] | None = None) -> SymbolTable:
    """Run every static check; raise :class:`NormSemanticError` on the first problem."""
    with no_cyclic_gc():  # the checks allocate as they walk a tree of up to millions of objects
        return Checker(normfile, overrides).run()
