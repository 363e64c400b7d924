"""States as ASP facts: from ``.lp`` files, JSON files or Python mappings.

A state is a set of ground atoms. JSON and Python give it as ``{"predicate": [[arg, ...], ...]}``
(``"q": [[]]`` is the 0-ary fact ``q``); an integer stays an integer, a string that reads as a
clingo term (``"b1"``, ``"move_to(b1,up)"``) becomes that term, any other string a quoted string.
The hot path (an RL step) hands a mapping of tuples; :func:`mapping_rows` validates it once and
the solver passes the facts to clingo's backend (``engine.solver``) without a text round trip.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import clingo

from engine.diagnostics import StateError

_PREDICATE = re.compile(r"^[a-z][A-Za-z0-9_']*$")
_CONSTANT = re.compile(r"^-?[a-z][A-Za-z0-9_']*$|^-?[0-9]+$")

State = Mapping[str, Sequence[Sequence[Any]]] | str | Path


def state_to_text(state: State | None) -> str:
    """Facts text for a state given as a path (``.lp``/``.json``), a mapping, or ``None``."""
    if state is None:
        return ""
    if isinstance(state, Path) or (isinstance(state, str) and _looks_like_path(state)):
        return _from_file(Path(state))
    if isinstance(state, str):
        _validate_facts(state, "<facts>")
        return state
    if isinstance(state, Mapping):
        return mapping_to_text(state)
    raise StateError(f"a state is a path, a facts text or a mapping, not {type(state).__name__}")


def mapping_to_text(state: Mapping[str, Sequence[Sequence[Any]]], where: str = "state") -> str:
    lines: list[str] = []
    for predicate, rows in mapping_rows(state, where):
        lines.extend(f"{predicate}({','.join(args)})." if args else f"{predicate}." for args in rows)
    return "\n".join(lines)


def mapping_rows(state: Mapping[str, Sequence[Sequence[Any]]], where: str = "state"
                 ) -> Iterator[tuple[str, list[list[str]]]]:
    """``(predicate, rows)`` of a mapping, validated, each row the clingo text of its arguments."""
    known = _KNOWN
    for predicate, rows in state.items():
        if not isinstance(predicate, str) or not _PREDICATE.match(predicate):
            raise StateError(f"{where}: '{predicate}' is not a predicate name "
                             "(lower-case letter first, then letters, digits, _)")
        if isinstance(rows, (str, bytes)) or not _is_iterable(rows):
            raise StateError(f"{where}: '{predicate}' must map to a list of argument lists")
        out = []
        for row in rows:
            if type(row) is tuple or type(row) is list:
                # The hot path (an RL step): ints and constants seen before, no checks repeated.
                try:
                    args = [known[x] if type(x) is str else (str(x) if type(x) is int and _MIN_INT <= x <= _MAX_INT
                                                             else None) for x in row]
                except KeyError:
                    args = [None]
                if None not in args:
                    out.append(args)
                    continue
            out.append(_args(predicate, row, where))
        yield predicate, out


def _args(predicate: str, row: Any, where: str) -> list[str]:
    if isinstance(row, (str, bytes)) or not _is_iterable(row):
        raise StateError(f"{where}: each '{predicate}' entry must be a list of arguments, got {row!r}")
    return [_term(arg, predicate, where) for arg in row]


_KNOWN: dict[str, str] = {}
_MIN_INT, _MAX_INT = -(2**31), 2**31 - 1


def _term(value: Any, predicate: str, where: str) -> str:
    if isinstance(value, bool):
        raise StateError(f"{where}: booleans are not terms (in '{predicate}'): use a constant such as true/false")
    if isinstance(value, int):
        if not _MIN_INT <= value <= _MAX_INT:
            raise StateError(f"{where}: {value} in '{predicate}' is outside clingo's integers "
                             f"({_MIN_INT}..{_MAX_INT}); clingo would wrap it silently")
        return str(value)
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # numpy scalar
        return _term(value.item(), predicate, where)
    if isinstance(value, float):
        if value.is_integer():
            return str(int(value))
        raise StateError(f"{where}: {value} in '{predicate}' is not an integer: ASP terms are integers "
                         "(scale the value, e.g. value*100, and compare scaled)")
    if isinstance(value, str):
        text = _string_term(value)
        if len(_KNOWN) < 1_000_000:
            _KNOWN[value] = text
        return text
    if isinstance(value, clingo.Symbol):
        return str(value)
    raise StateError(f"{where}: unsupported argument {value!r} in '{predicate}'")


def _string_term(value: str) -> str:
    """A string that reads as a clingo term becomes that term, anything else a quoted string."""
    if _CONSTANT.match(value):
        return value
    try:
        term = clingo.parse_term(value)
    except (RuntimeError, UnicodeDecodeError):  # clingo's message about non-ASCII input fails to decode
        term = None
    if term is not None and term.type != clingo.SymbolType.String:
        return str(term)
    return str(clingo.String(value))  # clingo's own quoting (JSON's \u escapes are not clingo's)


def _is_iterable(value: Any) -> bool:
    try:
        iter(value)
    except TypeError:
        return False
    return True


def _looks_like_path(text: str) -> bool:
    return "\n" not in text and text.rstrip().endswith((".lp", ".json")) and "." in text


def _from_file(path: Path) -> str:
    if not path.is_file():
        raise StateError(f"state file not found: {path}")
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise StateError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from None
        if not isinstance(data, dict):
            raise StateError(f"{path}: a JSON state is an object {{\"predicate\": [[arg, ...], ...]}}")
        return mapping_to_text(data, str(path))
    if path.suffix == ".lp":
        _validate_facts(text, str(path))
        return text
    raise StateError(f"{path}: unknown state format (use .lp facts or .json)")


def _validate_facts(text: str, where: str) -> None:
    """A state file holds ground facts only: rules there would change the semantics silently."""
    messages: list[str] = []

    def keep(code, message):  # noqa: ANN001 - clingo's logger signature
        messages.append(message)

    from clingo import ast as cast

    def check(statement) -> None:
        if statement.ast_type == cast.ASTType.Program or str(statement.ast_type).endswith("Comment"):
            return
        if statement.ast_type != cast.ASTType.Rule or statement.body:
            raise StateError(f"{where}:{statement.location.begin.line}: a state holds facts only, "
                             f"not `{statement}`")
        head = statement.head
        if head.ast_type != cast.ASTType.Literal or head.sign != cast.Sign.NoSign:
            raise StateError(f"{where}:{statement.location.begin.line}: not a plain fact: `{statement}`")
        if "Variable" in _ast_kinds(head):
            raise StateError(f"{where}:{statement.location.begin.line}: a fact must be ground: `{statement}`")

    try:
        cast.parse_string(text, check, logger=keep)
    except RuntimeError:
        detail = messages[0].strip() if messages else "syntax error"
        raise StateError(f"{where}: cannot read the facts: {detail}") from None


def _ast_kinds(node) -> set[str]:
    kinds: set[str] = set()

    def visit(n):
        kinds.add(str(n.ast_type).split(".")[-1])
        for key in n.child_keys:
            child = getattr(n, key)
            if child is None:
                continue
            if isinstance(child, Sequence) and not isinstance(child, str):
                for c in child:
                    visit(c)
            else:
                visit(child)

    visit(node)
    return kinds
