"""States as ASP facts: from ``.lp`` files, JSON files or Python mappings.

A state is a set of ground atoms. JSON and Python give it as ``{"predicate": [[arg, ...], ...]}``
(``"q": [[]]`` is the 0-ary fact ``q``); an integer stays an integer, a string that reads as a
clingo term (``"b1"``, ``"move_to(b1,up)"``) becomes that term, any other string a quoted string.
The hot path (an RL step) hands a mapping of tuples; :func:`mapping_rows` validates it once and
the solver passes the facts to clingo's backend (``engine.solver``) without a text round trip.

Every reader holds a state to ground facts over the rule set's vocabulary: no directive, no
rule, no name the engine reserves (``engine.vocabulary``), no integer clingo would wrap, no NUL.
``.lp`` text is read by a strict grammar of its own (below), never by clingo's parser, and what
clingo gets is printed back from the symbols read (docs/security.md).
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import clingo

from engine.diagnostics import StateError
from engine.vocabulary import RESERVED_PREFIX, is_user_predicate

NAME = r"[a-z][A-Za-z0-9_']*"  # the facts grammar's NAME: a constant's, a function's, a predicate's
_NAME = re.compile(NAME)
# Names clingo reads as a keyword wherever a name could stand (`not` is negation), so no program
# text can hold them as a constant, a function or a predicate: a state's "not" is the string "not",
# and an agent, action or fact named by one is refused in words instead of failing clingo's parse.
RESERVED_NAMES = frozenset({"not"})


def is_constant(text: str) -> bool:
    """Whether ``text`` reads as a plain constant, a NAME that is no keyword: the one test of
    every fast path that takes such a text as it is (the backends, sessions)."""
    return _NAME.fullmatch(text) is not None and text not in RESERVED_NAMES

State = Mapping[str, Sequence[Sequence[Any]]] | str | Path


def state_to_text(state: State | None) -> str:
    """Facts text for a state given as a path (``.lp``/``.json``), a mapping, or ``None``."""
    if state is None:
        return ""
    if isinstance(state, Path) or (isinstance(state, str) and _looks_like_path(state)):
        return _from_file(Path(state))
    if isinstance(state, str):
        return facts_text(state, "<facts>")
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
        if not is_user_predicate(predicate):
            raise StateError(f"{where}: '{predicate}' is not a predicate name "
                             "(lower-case letter first, then letters, digits, _)")
        if isinstance(rows, (str, bytes)) or not _is_iterable(rows):
            raise StateError(f"{where}: '{predicate}' must map to a list of argument lists")
        out = []
        for row in rows:
            if type(row) is tuple or type(row) is list:
                # The hot path (an RL step): ints and constants seen before, no checks repeated.
                try:
                    args = [known[x] if type(x) is str else (str(x) if type(x) is int and MIN_INT <= x <= MAX_INT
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
MIN_INT, MAX_INT = -(2**31), 2**31 - 1  # clingo's integers: it wraps the rest silently


def _term(value: Any, predicate: str, where: str) -> str:
    if isinstance(value, bool):
        raise StateError(f"{where}: booleans are not terms (in '{predicate}'): use a constant such as true/false")
    if isinstance(value, int):
        if not MIN_INT <= value <= MAX_INT:
            raise StateError(f"{where}: {value} in '{predicate}' is outside clingo's integers "
                             f"({MIN_INT}..{MAX_INT}); clingo would wrap it silently")
        return str(value)
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):  # numpy scalar
        return _term(value.item(), predicate, where)
    if isinstance(value, float):
        if value.is_integer():
            return str(int(value))
        raise StateError(f"{where}: {value} in '{predicate}' is not an integer: ASP terms are integers "
                         "(scale the value, e.g. value*100, and compare scaled)")
    if isinstance(value, str):
        text = _string_term(value, predicate, where)
        if len(_KNOWN) < 1_000_000:
            _KNOWN[value] = text
        return text
    if isinstance(value, clingo.Symbol):
        return str(value)
    raise StateError(f"{where}: unsupported argument {value!r} in '{predicate}'")


def _string_term(value: str, predicate: str, where: str) -> str:
    """A string that reads as a clingo term becomes that term, anything else a quoted string."""
    if is_constant(value):
        return value
    return str(string_symbol(value, predicate, where))  # clingo's own quoting (JSON's \u escapes are not clingo's)


def value_symbol(value: Any, predicate: str = "", where: str = "state") -> clingo.Symbol:
    """The symbol a state's argument stands for, validated as its facts text is (:func:`_term`):
    what a backend that does not go through the text reads a state with."""
    if isinstance(value, str):
        return string_symbol(value, predicate, where)
    if isinstance(value, clingo.Symbol):
        return value
    return clingo.Number(int(_term(value, predicate, where)))


def string_symbol(value: str, predicate: str = "", where: str = "state") -> clingo.Symbol:
    """The symbol a state's string argument stands for: the term it reads as, else the string.
    Every backend reads a state's strings through this, so they all see one state."""
    if "\x00" in value:
        raise StateError(f"{where}: a NUL character in a string of '{predicate}': clingo would cut the string there")
    term = read_term(value, f"{where}: '{predicate}'")
    if term is not None and term.type != clingo.SymbolType.String:
        return term
    return clingo.String(value)


def read_term(value: str, where: str = "term") -> clingo.Symbol | None:
    """The ground term a text reads as (by the facts grammar), or None; an out-of-range integer
    is a StateError. Safe where ``clingo.parse_term`` is not: that wraps integers past 32 bits,
    cuts at a NUL and aborts the process on a non-ASCII character outside a string."""
    if not isinstance(value, str) or "\x00" in value:
        return None
    from lark.exceptions import UnexpectedInput

    try:
        tree = _facts_parser().parse(value, start="term")
        return _symbol(tree, where, 1)
    except (UnexpectedInput, _ReservedName):
        return None


def reserved_hint(text: str) -> str:
    """A clause naming the reserved word a refused name contains, or ''."""
    words = set(_NAME.findall(text)) & RESERVED_NAMES
    return f" ({', '.join(f'`{w}`' for w in sorted(words))}: a keyword of the rule language)" if words else ""


def _is_iterable(value: Any) -> bool:
    try:
        iter(value)
    except TypeError:
        return False
    return True


_FILE_NAME = re.compile(r"[^\s()\"]+\.[A-Za-z0-9]+")


def _looks_like_path(text: str) -> bool:
    """A one-line text that names a file (``s.lp``, ``state.txt``, an existing path) is a path,
    so a mistyped file name is "unknown state format", never read as facts."""
    if "\n" in text:
        return False
    name = text.strip()
    if _FILE_NAME.fullmatch(name):
        return True
    try:
        return bool(name) and Path(name).exists()
    except (OSError, ValueError):
        return False


def _from_file(path: Path) -> str:
    text = read_text_file(path, "state file", StateError)
    if path.suffix == ".json":
        return mapping_to_text(_json_object(text, path), str(path))
    if path.suffix == ".lp":
        return facts_text(text, str(path))
    raise StateError(f"{path}: unknown state format (use .lp facts or .json)")


def read_text_file(path: Path, what: str, error: type[Exception]) -> str:
    """A file's text as UTF-8 (a leading byte-order mark dropped); ``error`` in words otherwise."""
    try:
        if not path.is_file():
            raise error(f"{what} not found: {path}")
        data = path.read_bytes()
    except (OSError, ValueError) as err:  # a NUL in the name, a name too long, a symlink loop
        raise error(f"{what} cannot be read: {_path_text(path)} ({_os_reason(err)})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise error(f"{_path_text(path)}:{line}: not UTF-8 text (byte {err.start})") from None


def _path_text(path: Path) -> str:
    text = str(path)
    return (text[:200] + "...") if len(text) > 200 else text.replace("\x00", "\\0")


def _os_reason(err: Exception) -> str:
    return getattr(err, "strerror", None) or str(err).split(":")[0]


def _json_object(text: str, path: Path) -> dict:
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise StateError(f"{path}:{err.lineno}:{err.colno}: invalid JSON: {err.msg}") from None
    except RecursionError:
        raise StateError(f"{path}: JSON nested too deeply to be a state") from None
    if not isinstance(data, dict):
        raise StateError(f"{path}: a JSON state is an object {{\"predicate\": [[arg, ...], ...]}}")
    return data


def _no_constant(name: str):
    raise StateError(f"{name} is not a term: a state holds integers, constants and strings")


# ---------------------------------------------------------------- .lp facts: a strict grammar
# Not clingo's parser: clingo would accept directives and rules (that is what a state must not
# hold), wraps integers past 32 bits silently, and its logger callback aborts the whole process
# on a non-ASCII character outside a string. This grammar reads ground facts and nothing else;
# the text handed to clingo is printed back from the symbols read.

MAX_TERM_DEPTH = 64

_FACTS_GRAMMAR = r"""
facts: fact*
fact: NAME ["(" _terms ")"] "."
_terms: term ("," term)*
?term: NUMBER -> number
     | "-" NUMBER -> negative
     | STRING -> string
     | NAME -> constant
     | NAME "(" _terms ")" -> function
     | "(" ")" -> tuple
     | "(" term "," ")" -> tuple
     | "(" term ("," term)+ ")" -> tuple
     | "(" term ")"
NAME: /[a-z][A-Za-z0-9_']*/
NUMBER: /[0-9]+/
STRING: /"(\\["\\n]|[^"\\\n\x00])*"/
BLOCK_COMMENT: /%\*(.|\n)*?\*%/
LINE_COMMENT: /%[^\n]*/
%ignore BLOCK_COMMENT
%ignore LINE_COMMENT
%ignore /[ \t\r\n]+/
"""


@functools.lru_cache(maxsize=1)
def _facts_parser():
    from lark import Lark

    return Lark(_FACTS_GRAMMAR, start=["facts", "term"], parser="lalr")


def facts_text(text: str, where: str = "<facts>") -> str:
    """The ground facts of an ``.lp`` state, printed back by clingo; StateError otherwise."""
    symbols = read_facts(text, where)
    return "\n".join(f"{symbol}." for symbol in symbols)


def read_facts(text: str, where: str = "<facts>") -> list[clingo.Symbol]:
    """The facts of an ``.lp`` state text as clingo symbols (see the grammar above)."""
    from lark.exceptions import UnexpectedInput

    try:
        tree = _facts_parser().parse(text, start="facts")
    except UnexpectedInput as err:
        raise StateError(_facts_syntax_error(err, text, where)) from None
    return [_fact_symbol(fact, where) for fact in tree.children]


def _fact_symbol(fact, where: str) -> clingo.Symbol:
    name, *args = fact.children
    args = [a for a in args if a is not None]
    return clingo.Function(_name(name, where), [_symbol(a, where, 1) for a in args])


class _ReservedName(StateError):
    """A keyword where a name stands (a StateError for a facts text, None from read_term)."""


def _name(token, where: str) -> str:
    name = str(token)
    if name in RESERVED_NAMES:
        raise _ReservedName(f"{where}:{token.line}:{token.column}: `{name}` is a keyword of the rule language, "
                            f"not a name; write \"{name}\" for the string")
    return name


def _symbol(tree, where: str, depth: int) -> clingo.Symbol:
    """A term tree -> its symbol; recursive, so bounded in depth."""
    if depth > MAX_TERM_DEPTH:
        raise StateError(f"{where}: a term nested deeper than {MAX_TERM_DEPTH} levels")
    kind, children = tree.data, tree.children
    if kind in ("number", "negative"):
        token = children[0]
        value = int(token) if kind == "number" else -int(token)
        if not MIN_INT <= value <= MAX_INT:
            raise StateError(f"{where}:{token.line}:{token.column}: {value} is outside clingo's integers "
                             f"({MIN_INT}..{MAX_INT}); clingo would wrap it silently")
        return clingo.Number(value)
    if kind == "string":
        return clingo.String(_unescape(str(children[0])[1:-1]))
    if kind == "constant":
        return clingo.Function(_name(children[0], where))
    if kind == "function":
        return clingo.Function(_name(children[0], where), [_symbol(c, where, depth + 1) for c in children[1:]])
    return clingo.Tuple_([_symbol(c, where, depth + 1) for c in children])


def _unescape(body: str) -> str:
    """clingo's string escapes (the only ones the grammar lets through): \\, \" and \n."""
    return re.sub(r'\\(.)', lambda m: "\n" if m.group(1) == "n" else m.group(1), body)


def _facts_syntax_error(err, text: str, where: str) -> str:
    line, column = getattr(err, "line", 1) or 1, getattr(err, "column", 1) or 1
    position = getattr(err, "pos_in_stream", None)
    rest = text[position:position + 2] if isinstance(position, int) and position >= 0 else ""
    if type(err).__name__ == "UnexpectedEOF" or getattr(getattr(err, "token", None), "type", "") == "$END":
        why = "unexpected end of text: every fact ends with '.'"
    elif rest.startswith("#"):
        why = "a state holds ground facts only, not directives (#program, #show, #false, #include, ...)"
    elif rest.startswith(":-") or rest.startswith(":"):
        why = "a state holds ground facts only, not rules or constraints"
    elif rest.startswith(RESERVED_PREFIX):
        why = (f"names starting with '{RESERVED_PREFIX}' belong to the engine "
               "(its internal predicates); a state cannot hold them")
    elif rest.startswith('"'):
        why = ("a string must close on its line and use only clingo's escapes \\\\, \\\" and \\n "
               "(no NUL character)")
    elif rest[:1] and rest[:1] in "ABCDEFGHIJKLMNOPQRSTUVWXYZ":
        why = "a state holds ground facts only: no variables"
    elif rest[:1] and (ord(rest[0]) > 126 or ord(rest[0]) < 32) and rest[0] not in "\t\r\n":
        why = f"unexpected character {rest[0]!r} (outside a quoted string a state is ASCII)"
    else:
        found = rest[:1] or "end of text"
        why = f"unexpected {found!r}: expected facts such as `p(a, 1, \"text\").`"
    return f"{where}:{line}:{column}: {why}"
