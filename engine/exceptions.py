"""Exceptions between norms and closed-world actions, compiled away into plain norms and
definitions before the checks (docs/semantics.md, "Exceptions and closed-world actions").

* ``norm e ... overrides n1, n2: OP a(T1..Tk) when B.``: for every ground action ``a(t)``, the
  norms n1 and n2 do not fire on ``a(t)`` when B holds for ``a(t)`` (some binding of B's other
  variables satisfies it with e's head equal to ``a(t)``), whatever e's own modality. Compiled to
  ``define _exc_e(T1..Tk) when B[, the action's for conditions].`` and ``not _exc_e(S1..Sk)``
  added to each overridden norm (``a(S1..Sk)`` its head). B must read the state only (no status
  literal): an exception decided by statuses could undo its own premise.
* ``closed action a(...) ...``: an instance of ``a`` that no ``permit``, ``oblige`` or ``do`` norm
  derives (fires on, after the exceptions above) is forbidden. Compiled to ``define _perm_a(...) when B_i[, for ...]`` for each such norm
  and ``norm a_closed_world: forbid a(...) when not _perm_a(...)``. Their bodies read the state
  only, for the same reason.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

from engine.diagnostics import NormSemanticError
from engine.language import ast
from engine.language.checks import bound_by

EXCEPTION_PREFIX = "_exc_"
PERMITTED_PREFIX = "_perm_"
CLOSED_SUFFIX = "_closed_world"


def compile_exceptions(normfile: ast.NormFile) -> ast.NormFile:
    """The file with its closed-world actions and ``overrides`` as plain items (unchanged when
    it has neither)."""
    actions = {a.head.signature: a for a in normfile.of_type(ast.Action)}
    if not any(a.closed for a in actions.values()) and not any(n.overrides for n in normfile.of_type(ast.Norm)):
        return normfile
    items = _overrides(list(normfile.items), actions, normfile)
    for action in (a for a in actions.values() if a.closed):
        items = _close(items, action, normfile)  # after the exceptions: an overridden grant grants nothing
    return replace(normfile, items=tuple(items))


def _error(normfile: ast.NormFile, message: str, span, hint: str) -> NormSemanticError:
    return NormSemanticError(message, span, hint=hint, source=normfile.sources.get(span.filename) if span else None)


def _state_only(norm: ast.Norm, normfile: ast.NormFile, why: str) -> None:
    for literal in norm.body:
        if isinstance(literal, ast.StatusLiteral):
            raise _error(normfile, f"norm '{norm.name}' {why}, so its conditions must read the state only",
                         literal.span or norm.span, "move the status condition into the norms it qualifies")


def _close(items: list, action: ast.Action, normfile: ast.NormFile) -> list:
    name, arity = action.head.signature
    granting = [n for n in items if isinstance(n, ast.Norm) and n.action.signature == (name, arity)
                and n.op in ("P", "O", "Do")]
    permitted = f"{PERMITTED_PREFIX}{name}_{arity}"
    defines = []
    for norm in granting:
        _state_only(norm, normfile, f"grants the closed-world action {name}")
        defines.append(ast.Define(ast.Atom(permitted, norm.action.args, norm.span),
                                  _with_domain(norm.body, norm.action, action), norm.span))
    # the domain written out (not left to the action's range): every backend can then evaluate it
    body = _with_domain((), action.head, action)
    if granting:
        body += (ast.StateLiteral(ast.Atom(permitted, action.head.args), negated=True),)
    closing = ast.Norm(f"{name}{CLOSED_SUFFIX}", f"closed-world action: only what a norm permits may be done",
                       "F", action.head, body, action.span)
    at = items.index(action) + 1
    return items[:at] + defines + [closing] + items[at:]


def _overrides(items: list, actions: dict, normfile: ast.NormFile) -> list:
    norms = {item.name: item for item in items if isinstance(item, ast.Norm)}
    extra: dict[str, list[ast.Literal]] = {}
    defines: dict[str, ast.Define] = {}
    for exception in (n for n in norms.values() if n.overrides):
        _state_only(exception, normfile, "is an exception (`overrides`)")
        for target in exception.overrides:
            _check_target(exception, target, norms, normfile)
        head = ast.Atom(f"{EXCEPTION_PREFIX}{exception.name}", exception.action.args, exception.span)
        body = _with_domain(exception.body, exception.action, actions[exception.action.signature])
        defines[exception.name] = ast.Define(head, body, exception.span)
        for target in exception.overrides:
            overridden = norms[target].action.args
            extra.setdefault(target, []).append(
                ast.StateLiteral(ast.Atom(head.name, overridden, exception.span), negated=True, span=exception.span))
    out = []
    for item in items:
        if isinstance(item, ast.Norm) and item.name in extra:
            item = replace(item, body=item.body + tuple(extra[item.name]))
        if isinstance(item, ast.Norm) and item.name in defines:
            out.append(defines[item.name])
        out.append(item)
    return out


def _check_target(exception: ast.Norm, target: str, norms: dict, normfile: ast.NormFile) -> None:
    if target == exception.name:
        raise _error(normfile, f"norm '{exception.name}' overrides itself", exception.span,
                     "name the norms it is an exception to")
    if target not in norms:
        raise _error(normfile, f"norm '{exception.name}' overrides '{target}', which is no norm of this file",
                     exception.span, "the norms are " + ", ".join(sorted(norms)))
    if norms[target].action.signature != exception.action.signature:
        other = norms[target].action
        raise _error(normfile, f"norm '{exception.name}' is about {exception.action.name}/"
                     f"{len(exception.action.args)} but overrides '{target}', about {other.name}/{len(other.args)}",
                     exception.span, "an exception is about the same action as the norms it overrides")


def _with_domain(body: tuple, head: ast.Atom, action: ast.Action) -> tuple:
    """``body``, plus the action's ``for`` conditions when it leaves a head variable free (the
    norm then ranges over the action's domain): renamed so the action's head reads ``head``."""
    head_vars = {v.name for arg in head.args for v in ast.term_vars(arg)}
    if head_vars <= bound_by(body, set()):
        return body
    renaming: dict[str, ast.Term] = {}
    for declared, used in zip(action.head.args, head.args):
        if isinstance(declared, ast.Var):
            renaming[declared.name] = used
    fresh = (f"Dom{n}" for n in itertools.count())
    names = {v.name for lit in action.domain for v in ast.literal_vars(lit)} - set(renaming)
    taken = head_vars | {v.name for lit in body for v in ast.literal_vars(lit)}
    for name in sorted(names):
        renaming[name] = ast.Var(next(f for f in fresh if f not in taken))
    return body + tuple(_rename(lit, renaming) for lit in action.domain)


def _rename(literal, renaming: dict[str, ast.Term]):
    def term(t):
        if isinstance(t, ast.Var):
            return renaming.get(t.name, t)
        if isinstance(t, ast.Func):
            return ast.Func(t.name, tuple(term(a) for a in t.args), t.span)
        if isinstance(t, ast.BinOp):
            return ast.BinOp(t.op, term(t.left), term(t.right), t.span)
        if isinstance(t, ast.Neg):
            return ast.Neg(term(t.operand), t.span)
        return t
    if isinstance(literal, ast.Comparison):
        return ast.Comparison(literal.op, term(literal.left), term(literal.right), literal.span)
    atom = ast.Atom(literal.atom.name, tuple(term(a) for a in literal.atom.args), literal.atom.span)
    return replace(literal, atom=atom)
