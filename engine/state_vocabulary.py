"""A state checked against the vocabulary a rule set declares (``fact p(X, Y: int).``).

A rule set that declares no fact accepts any state (as before). One that declares some reads
only those: a state fact of another predicate, of another arity, or with an argument of the
wrong type is a :class:`StateError` naming ``file:line:col`` in the state file. The check reads
the state itself (the solver's hot path does not), so the CLI and scenario tests call it on
files; library users call :func:`check_state` when they want it.
"""

from __future__ import annotations

import difflib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

from engine.diagnostics import StateError
from engine.facts import read_text_file
from engine.language import ast


@dataclass(frozen=True)
class StateFact:
    """One fact of a state with where it was written (line/column 0 when unknown)."""

    predicate: str
    args: tuple[Any, ...]  # clingo symbols (.lp) or JSON values
    line: int = 0
    column: int = 0


def check_state(facts: Mapping[tuple[str, int], ast.FactDecl], state: Any, where: str = "state") -> None:
    """Raise StateError on the first fact of ``state`` the declared vocabulary does not admit."""
    if not facts or state is None:
        return
    for fact in _state_facts(state, where):
        problem = _problem(facts, fact)
        if problem is not None:
            position = f":{fact.line}:{fact.column}" if fact.line else ""
            raise StateError(f"{_where_of(state, where)}{position}: {problem}")


def _where_of(state: Any, where: str) -> str:
    return str(state) if isinstance(state, (str, Path)) and _is_path(state) else where


def _is_path(state: str | Path) -> bool:
    return isinstance(state, Path) or ("\n" not in state and Path(state).suffix in (".lp", ".json"))


def _problem(facts: Mapping[tuple[str, int], ast.FactDecl], fact: StateFact) -> str | None:
    decl = facts.get((fact.predicate, len(fact.args)))
    if decl is None:
        arities = sorted(arity for name, arity in facts if name == fact.predicate)
        if arities:
            return (f"'{fact.predicate}' has {len(fact.args)} argument(s) here; the rule set declares it with "
                    f"{' or '.join(map(str, arities))}")
        close = difflib.get_close_matches(fact.predicate, sorted({name for name, _ in facts}), n=1)
        hint = f"did you mean '{close[0]}'?" if close else "declare it with `fact ...` in the rule set"
        return f"unknown predicate '{fact.predicate}' (the rule set declares its facts): {hint}"
    for position, (arg, value) in enumerate(zip(decl.args, fact.args), start=1):
        kind = _kind(value)
        if arg.type not in (None, "any") and kind != arg.type:
            return (f"argument {position} ({arg.name}) of '{fact.predicate}' must be {arg.type}, "
                    f"got {kind} {value}")
    return None


def _kind(value: Any) -> str:
    """int, string or symbol, for a clingo symbol or a JSON value."""
    import clingo

    if isinstance(value, clingo.Symbol):
        return {clingo.SymbolType.Number: "int", clingo.SymbolType.String: "string"}.get(value.type, "symbol")
    if isinstance(value, int) and not isinstance(value, bool):
        return "int"
    if isinstance(value, str):
        from engine.facts import read_term

        symbol = read_term(value)
        return "symbol" if symbol is not None else "string"
    return "symbol"


def _state_facts(state: Any, where: str) -> Iterator[StateFact]:
    if isinstance(state, Mapping):
        yield from _mapping_facts(state, {})
        return
    if isinstance(state, (str, Path)) and _is_path(state):
        path = Path(state)
        text = read_text_file(path, "state file", StateError)
        if path.suffix == ".json":
            yield from _json_facts(text, path)
        else:
            yield from _lp_facts(text, str(path))
        return
    if isinstance(state, str):
        yield from _lp_facts(state, where)


def _lp_facts(text: str, where: str) -> Iterator[StateFact]:
    from lark.exceptions import UnexpectedInput

    from engine.facts import _facts_parser, _symbol, _facts_syntax_error

    try:
        tree = _facts_parser().parse(text, start="facts")
    except UnexpectedInput as err:
        raise StateError(_facts_syntax_error(err, text, where)) from None
    for fact in tree.children:
        name, *args = fact.children
        symbols = tuple(_symbol(a, where, 1) for a in args if a is not None)
        yield StateFact(str(name), symbols, name.line, name.column)


def _json_facts(text: str, path: Path) -> Iterator[StateFact]:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise StateError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from None
    if not isinstance(data, dict):
        raise StateError(f"{path}: a JSON state is an object {{\"predicate\": [[arg, ...], ...]}}")
    yield from _mapping_facts(data, _key_positions(text))


def _key_positions(text: str) -> dict[str, tuple[int, int]]:
    """Where each top-level key of a JSON object first appears (for file:line:col)."""
    positions: dict[str, tuple[int, int]] = {}
    for match in re.finditer(r'"((?:[^"\\]|\\.)*)"\s*:', text):
        line = text.count("\n", 0, match.start()) + 1
        column = match.start() - (text.rfind("\n", 0, match.start()) + 1) + 1
        positions.setdefault(match.group(1), (line, column))
    return positions


def _mapping_facts(state: Mapping, positions: dict[str, tuple[int, int]]) -> Iterator[StateFact]:
    for predicate, rows in state.items():
        line, column = positions.get(predicate, (0, 0))
        if not isinstance(rows, (list, tuple)):
            continue  # the state reader refuses it in its own words
        for row in rows:
            args = tuple(row) if isinstance(row, (list, tuple)) else (row,)
            yield StateFact(str(predicate), args, line, column)
