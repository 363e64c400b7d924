"""Norm text -> AST (frozen dataclasses), with includes expanded and errors in words."""

from __future__ import annotations

import difflib
import re
from fractions import Fraction
from functools import lru_cache
from pathlib import Path
from typing import Iterable

from lark import Lark, Token, Transformer, Tree
from lark.exceptions import VisitError, UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from engine.diagnostics import NormError, NormSemanticError, NormSyntaxError, Span
from engine.facts import read_text_file
from engine.limits import check_rule_file_size
from engine.language import ast, lalr_driver
from engine.language.gc_pause import no_cyclic_gc
from engine.language.reductions import Reductions

STATUS_OPS = {"forbidden": "F", "permitted": "P", "obligatory": "O", "done": "Do", "do": "Do"}
DEONTIC_OPS = {"forbid": "F", "permit": "P", "oblige": "O", "do": "Do"}

# Known mistakes, matched by Lark's match_examples: a wrong input -> words for the user.
KNOWN_MISTAKES: dict[tuple[str, str], list[str]] = {
    ("missing the final '.'", "every item ends with a full stop: `norm n: forbid a(X) when p(X).`"): [
        "norm n: forbid a(X) when p(X)",
        "action a(X) for p(X)",
        "param x = 1",
        "norm n: forbid a(X) when p(X) norm m: permit a(X).",
    ],
    ("a norm needs a name and a colon", "write `norm NAME [\"title\"]: forbid|permit|oblige|do ACTION [when ...].`"): [
        "norm forbid a(X).",
        "norm n forbid a(X).",
        'norm "title": forbid a(X).',
    ],
    ("a norm's head must start with forbid, permit, oblige or do", "e.g. `norm n: forbid fire(D) when p(D).`"): [
        "norm n: a(X).",
        "norm n: forbidden a(X).",
        "norm n: permitted a(X).",
        "norm n: obligatory a(X).",
        "norm n: done a(X).",
        "norm n: must a(X).",
    ],
    ("variables cannot name predicates or actions", "predicate and action names start with a lower-case letter"): [
        "norm n: forbid A(X).",
        "norm n: forbid a(X) when P(X).",
        "action A(X).",
    ],
    ("conditions are separated by commas", "write `when p(X), q(X)`; `and`/`&` are not part of the language"): [
        "norm n: forbid a(X) when p(X) q(X).",
        "norm n: forbid a(X) when p(X) and q(X).",
        "norm n: forbid a(X) when p(X) & q(X).",
    ],
    ("unbalanced parentheses", "check that every `(` has its `)`"): [
        "norm n: forbid a(X when p(X).",
        "norm n: forbid a(X) when p(X.",
        "norm n: forbid a(X)) when p(X).",
    ],
}


@lru_cache(maxsize=1)
def _parser() -> Lark:
    """The LALR parser that builds Lark's parse tree with positions: the reference reading of the
    grammar, used for every text the fast reading refuses (so errors are its own, word for word)
    and by the known-mistake matcher; the fast reading runs its tables. Its tables are kept between runs in a private cache file
    (building them is ~0.3 s, most of a ``guardian norms check``; loading them ~15 ms)."""
    return Lark.open("norms.lark", rel_to=__file__, parser="lalr", propagate_positions=True,
                     cache=_private_cache_file("tree") or False)


@lru_cache(maxsize=1)
def _machine() -> tuple[lalr_driver.Machine | None, frozenset[str]]:
    """The fast reading's tables (the reference parser's own: same grammar, same LALR tables,
    same contextual lexers), and the tokens the tree leaves out ("norm", ".", "(")."""
    lark = _parser()
    drop = frozenset(sym.name for rule in lark.rules for sym in rule.expansion if sym.is_term and sym.filter_out)
    return lalr_driver.machine(lark), drop


def _private_cache_file(kind: str = "tree") -> str | None:
    """Where Lark may keep its tables: a folder only this user can write to, or None.

    Lark reads its cache file with pickle, so the file must be this user's own: never a
    predictable name in a shared temporary folder (Lark's ``cache=True``), where another user
    could plant one. Lark keys the file's content by the grammar and its options."""
    import os
    import lark

    if os.environ.get("GUARDIAN_NO_PARSER_CACHE") or not hasattr(os, "getuid"):
        return None
    folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "guardian"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = folder.stat()
    except (OSError, RuntimeError):  # no home, a read-only one: build the tables each time
        return None
    if info.st_uid != os.getuid() or info.st_mode & 0o022:
        return None
    return str(folder / f"norms-lalr-{kind}-lark{lark.__version__}.cache")


# How deep a parse tree may nest (terms in terms, sums, negations, ...). The tree is built
# without recursion, but the builder, the checks and the compiler walk it recursively: past
# Python's recursion limit they would fail with a RecursionError instead of a message.
MAX_NESTING = 100


def parse_text(text: str, filename: str = "<string>") -> list[ast.Item]:
    """Parse one source text (no include expansion)."""
    if "\x00" in text:
        line = text[:text.index("\x00")].count("\n") + 1
        raise NormSyntaxError("a NUL character in the text", Span(filename, line, 1),
                              hint="a norm file is plain UTF-8 text")
    with no_cyclic_gc():
        try:
            return _parse_inline(text, filename)
        except (UnexpectedInput, NormError, _TooDeep, lalr_driver.Refused):
            pass  # the reference reading below says what is wrong, exactly as it always has
        return _parse_with_tree(text, filename)


def _parse_inline(text: str, filename: str) -> list[ast.Item]:
    """The fast reading: the AST built while the LALR tables are run (engine/language/
    lalr_driver.py, reductions.py), about three times as fast as a parse tree with positions
    plus a transform. Any error is left to :func:`_parse_with_tree`, so that which error is
    reported first (a syntax error after a semantic one, the nesting bound) does not depend on
    the order the reductions meet them."""
    machine, drop = _machine()
    if machine is None:  # a Lark whose tables the loop cannot read: the reference reading
        raise lalr_driver.Refused
    building = Reductions(_Builder(filename, text), drop, STATUS_OPS, filename)
    items, *_, height = lalr_driver.parse(machine, text, building.for_rules(machine.rules))
    if height > MAX_NESTING + 1:  # a node deeper than MAX_NESTING below the root
        raise _TooDeep
    return items


class _TooDeep(Exception):
    """The fast reading met nesting past MAX_NESTING; the tree reading words the error."""


def _parse_with_tree(text: str, filename: str) -> list[ast.Item]:
    """The reference reading: Lark's parse tree with positions, then the builder over it."""
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as err:
        raise _syntax_error(err, text, filename) from None
    _check_nesting(tree, text, filename)
    try:
        return _TreeBuilder(_Builder(filename, text)).transform(tree)
    except VisitError as err:  # a builder method rejected a construct: surface our own error
        if isinstance(err.orig_exc, (NormSemanticError, NormSyntaxError)):
            raise err.orig_exc from None
        raise


def _check_nesting(tree: Tree, text: str, filename: str) -> None:
    stack = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise NormSyntaxError(
                f"an expression nested deeper than {MAX_NESTING} levels", _span(filename, node.meta),
                source=text, hint="a sum of many terms nests too: name parts with `define` or params")
        stack.extend((child, depth + 1) for child in node.children if isinstance(child, Tree))


NORM_SUFFIX = ".norms"


def parse_file(path: str | Path, include_roots: Iterable[str | Path] = ()) -> ast.NormFile:
    """Parse a file and everything it includes (each file once; cycles are errors).

    Only files ending in ``.norms`` are read as rule text. Includes resolve inside the folder
    of ``path`` and its subfolders, or inside one of ``include_roots`` (docs/security.md)."""
    path = Path(path)
    if path.suffix != NORM_SUFFIX:
        raise NormSemanticError(f"not a norm file: {_shown_path(path)}", hint="norm files end in `.norms`")
    try:
        missing = not path.is_file()
    except (OSError, ValueError):
        missing = False  # read_text_file says why it cannot be read
    if missing:
        raise NormSemanticError(f"no such norm file: {_shown_path(path)}",
                                hint="check the path; norm files end in `.norms`")
    check_rule_file_size(path)  # before reading: a huge file would take minutes to parse
    text = read_text_file(path, "norm file", NormSemanticError)
    resolved = _resolve(path, None, "")
    roots = _roots(resolved.parent, include_roots)
    items: list[ast.Item] = []
    sources: dict[str, str] = {}
    _read_into(items, resolved, text, sources, set(), [], roots)
    return ast.NormFile(tuple(items), sources)


def parse_source(text: str, filename: str = "<string>", base: Path | None = None,
                 include_roots: Iterable[str | Path] = ()) -> ast.NormFile:
    """Parse a text; its includes resolve relative to ``base`` (default: the working directory),
    inside ``base``'s folder tree or one of ``include_roots``."""
    folder = _resolve(Path(base or Path.cwd()), None, "")
    roots = _roots(folder, include_roots)
    sources: dict[str, str] = {filename: text}
    items: list[ast.Item] = []
    seen: set[Path] = set()
    for item in parse_text(text, filename):
        items.append(item)
        if isinstance(item, ast.Include):
            _expand_include(items, folder, sources, seen, [], item, text, roots)
    return ast.NormFile(tuple(items), sources)


def _roots(folder: Path, extra: Iterable[str | Path]) -> tuple[Path, ...]:
    return (folder, *(_resolve(Path(root), None, "") for root in extra))


def _read_into(items: list[ast.Item], path: Path, text: str, sources: dict[str, str], seen: set[Path],
               stack: list[Path], roots: tuple[Path, ...]) -> None:
    seen.add(path)
    name = _display_name(path)
    sources[name] = text
    stack = stack + [path]
    for item in parse_text(text, name):
        items.append(item)
        if isinstance(item, ast.Include):
            _expand_include(items, path.parent, sources, seen, stack, item, text, roots)


def _resolve(path: Path, include: ast.Include | None, text: str) -> Path:
    """``path`` with its symlinks resolved; a loop, an over-long name or a NUL is a NormError."""
    try:
        return path.resolve(strict=False)
    except (OSError, RuntimeError, ValueError) as err:
        what = "an include" if include is not None else "a path"
        raise NormSemanticError(f"{what} cannot be resolved: {_shown_path(path)} ({_os_reason(err)})",
                                include.span if include else None, source=text or None) from None


def _shown_path(path: Path | str) -> str:
    shown = str(path).replace("\x00", "\\0")
    return shown if len(shown) <= 200 else shown[:200] + "..."


def _os_reason(err: Exception) -> str:
    if isinstance(err, RuntimeError):
        return "symlink loop"
    return getattr(err, "strerror", None) or str(err).split(":")[0]


def _included_path(include: ast.Include, folder: Path, text: str, roots: tuple[Path, ...]) -> Path:
    """The file an include names, refused unless it is a ``.norms`` file inside a root."""
    if "\x00" in include.path:
        raise NormSemanticError("an include path with a NUL character", include.span, source=text)
    if not include.path.endswith(NORM_SUFFIX):
        raise NormSemanticError(f"an include must name a `{NORM_SUFFIX}` file, not {_shown_path(include.path)!r}",
                                include.span, source=text, hint="only norm files are read as rules")
    target = _resolve(folder / include.path, include, text)
    if not any(target == root or root in target.parents for root in roots):
        raise NormSemanticError(
            f"an include outside the norm file's folder: {_shown_path(include.path)!r}", include.span, source=text,
            hint="includes resolve inside the including file's folder tree; "
                 "widen it with --include-root DIR (include_roots= in the API)")
    return target


def _expand_include(
    items: list[ast.Item],
    folder: Path,
    sources: dict[str, str],
    seen: set[Path],
    stack: list[Path],
    include: ast.Include,
    text: str,
    roots: tuple[Path, ...],
) -> None:
    target = _included_path(include, folder, text, roots)
    if target in stack:
        chain = " -> ".join(_display_name(p) for p in stack + [target])
        raise NormSemanticError(
            f"include cycle: {chain}", include.span, source=text,
            hint="a file must not include itself, directly or through other files",
        )
    try:
        missing = not target.is_file()
    except (OSError, ValueError) as err:  # a name too long for the file system
        raise NormSemanticError(f"an include cannot be read: {_shown_path(include.path)!r} ({_os_reason(err)})",
                                include.span, source=text) from None
    if missing:
        raise NormSemanticError(
            f"included file not found: {include.path}", include.span, source=text,
            hint=f"looked for {target}; include paths are relative to the including file",
        )
    if target in seen:
        return  # already included once (diamond includes are fine)
    check_rule_file_size(target)
    try:
        included = read_text_file(target, "included file", NormSemanticError)
    except NormSemanticError as err:
        raise NormSemanticError(err.message, include.span, source=text) from None
    _read_into(items, target, included, sources, seen, stack, roots)


def _display_name(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


# ---------------------------------------------------------------- syntax errors in words


def _syntax_error(err: UnexpectedInput, text: str, filename: str) -> NormSyntaxError:
    line = getattr(err, "line", None) or 1
    column = getattr(err, "column", None) or 1
    if isinstance(err, UnexpectedEOF) or (isinstance(err, UnexpectedToken) and err.token.type == "$END"):
        rows = text.rstrip().splitlines() or [""]
        line, column = len(rows), len(rows[-1]) + 1
    span = Span(filename, line, column)
    misspelt = _misspelt_keyword(err)
    if misspelt is not None:
        word, keyword = misspelt
        return NormSyntaxError(f"unknown keyword '{word}'", span, hint=f"did you mean '{keyword}'?", source=text)
    known = _known_mistake(err) or _known_mistake_in_item(err, text)
    if known is not None:
        message, hint = known
        return NormSyntaxError(message, span, hint=hint, source=text)
    return NormSyntaxError(_describe(err), span, hint=_expected_hint(err), source=text)


def _misspelt_keyword(err: UnexpectedInput) -> tuple[str, str] | None:
    """A name where a keyword was expected and close to one (``nrom``, ``forbd``): both words."""
    if not isinstance(err, UnexpectedToken) or err.token.type != "NAME":
        return None
    keywords = [_KEYWORD_TEXT[kind] for kind in err.expected if kind in _KEYWORD_TEXT]
    close = difflib.get_close_matches(str(err.token), keywords, n=1, cutoff=0.6)
    return (str(err.token), close[0]) if close else None


# The keywords of the grammar; Lark names an anonymous "norm" token NORM.
KEYWORDS = ("include", "param", "define", "action", "norm", "invariant", "constraint", "objective", "fact",
            "closed", "overrides", "with", "forbid", "permit", "oblige", "do", "when", "for", "requires", "adds",
            "deletes", "never", "not", "maximize", "minimize", "sum", "count")
_KEYWORD_TEXT = {word.upper(): word for word in KEYWORDS}
_KEYWORD_TEXT.update({"SENSE": "maximize", "AGGREGATE": "sum"})


def _known_mistake(err: UnexpectedInput) -> tuple[str, str] | None:
    try:
        return err.match_examples(_parser().parse, KNOWN_MISTAKES, use_accepts=True)
    except Exception:  # match_examples re-parses examples; never let it mask the user's error
        return None


_ITEM_START = re.compile(r"(?m)^\s*(include|param|define|action|closed|norm|invariant|constraint|objective|fact)\b")


def _known_mistake_in_item(err: UnexpectedInput, text: str) -> tuple[str, str] | None:
    """The examples are single items, and Lark compares parser states, so an error in a later
    item is matched again on that item alone."""
    position = getattr(err, "pos_in_stream", None)
    if position is None:
        return None
    starts = [m.start(1) for m in _ITEM_START.finditer(text) if m.start(1) <= position]
    if not starts or starts[-1] == 0:
        return None
    snippet = text[starts[-1]:]
    try:
        _parser().parse(snippet)
    except UnexpectedInput as inner:
        return _known_mistake(inner)
    return None


def _describe(err: UnexpectedInput) -> str:
    if isinstance(err, UnexpectedCharacters):
        return f"unexpected character {err.char!r}"
    if isinstance(err, UnexpectedToken):
        if err.token.type == "$END":
            return "unexpected end of file"
        word = _token_words(err.token.type).removeprefix("a ").removeprefix("an ")
        if word.startswith("'"):  # a keyword or punctuation: its words are its text
            return f"unexpected {word}"
        return f"unexpected {word} {str(err.token)!r}"
    return "unexpected end of file"


_WORDS = {
    "NAME": "a name", "VARIABLE": "a variable", "NUMBER": "a number", "STRING": "a quoted string",
    "DOT": "'.'", "COMMA": "','", "COLON": "':'", "LPAR": "'('", "RPAR": "')'", "SEMICOLON": "';'",
    "LBRACE": "'{'", "RBRACE": "'}'", "CMP": "a comparison", "EQUAL": "'='", "STATUS": "a status word",
    "NOT": "'not'", "DO": "'do'", "NEVER": "'never'", "WHEN": "'when'", "FOR": "'for'",
    "REQUIRES": "'requires'", "ADDS": "'adds'", "DELETES": "'deletes'", "ANON": "'_'",
    "FORBID": "'forbid'", "PERMIT": "'permit'", "OBLIGE": "'oblige'", "SENSE": "maximize/minimize",
    "AGGREGATE": "sum/count", "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "SLASH": "'/'",
    "INCLUDE": "'include'", "PARAM": "'param'", "ACTION": "'action'", "NORM": "'norm'",
    "INVARIANT": "'invariant'", "CONSTRAINT": "'constraint'", "DEFINE": "'define'",
    "OBJECTIVE": "'objective'",
}


def _token_words(kind: str) -> str:
    return _WORDS.get(kind, kind.lower())


def _expected_hint(err: UnexpectedInput) -> str | None:
    expected = sorted(getattr(err, "expected", None) or getattr(err, "allowed", None) or ())
    if not expected:
        return None
    words = sorted({_token_words(kind) for kind in expected if not kind.startswith("__")})
    return "expected " + ", ".join(words[:-1]) + (" or " if len(words) > 1 else "") + words[-1]


# ---------------------------------------------------------------- tree -> AST


def _position(meta) -> tuple[int, int, int, int] | None:
    """A parse-tree node's (line, column, end line, end column), or None for an empty node."""
    if getattr(meta, "empty", True):
        return None
    return meta.line, meta.column, meta.end_line, meta.end_column


def _span(filename: str, meta) -> Span | None:
    position = _position(meta)
    return None if position is None else Span(filename, *position)


class _TreeBuilder(Transformer):
    """Drives the builder over a parse tree: each node's children and its position."""

    def __init__(self, builder: "_Builder") -> None:
        super().__init__()
        self.builder = builder

    def __default__(self, data, children, meta):
        return getattr(self.builder, data)(_position(meta), children)


class _Builder:
    """One short method per grammar rule (pddl's DomainTransformer style): ``pos`` is the
    construct's (line, column, end line, end column), ``children`` what the parse tree keeps."""

    def __init__(self, filename: str, text: str) -> None:
        self.filename = filename
        self.text = text

    def _s(self, pos: tuple[int, int, int, int] | None) -> Span | None:
        return None if pos is None else Span(self.filename, *pos)

    def _tok_span(self, tok: Token) -> Span:
        return Span(self.filename, tok.line, tok.column, tok.end_line, tok.end_column)

    # items -------------------------------------------------------
    def start(self, pos, items):
        return list(items)

    def include(self, pos, children):
        return ast.Include(_unquote(children[0], self.filename, self.text), self._s(pos))

    def param(self, pos, children):
        name, value = children
        return ast.Param(str(name), value, self._s(pos))

    def pos_number(self, pos, children):
        return Fraction(str(children[0]))

    def neg_number(self, pos, children):
        return -Fraction(str(children[0]))

    def fact_decl(self, pos, children):
        return ast.FactDecl(str(children[0]), tuple(children[1:]), self._s(pos))

    def fact_arg(self, pos, children):
        kind = str(children[1]) if len(children) > 1 else None
        if kind is not None and kind not in ast.FACT_TYPES:
            close = difflib.get_close_matches(kind, ast.FACT_TYPES, n=1)
            raise NormSemanticError(f"unknown argument type '{kind}'", self._tok_span(children[1]), source=self.text,
                                    hint=(f"did you mean '{close[0]}'? " if close else "")
                                    + "the types are " + ", ".join(ast.FACT_TYPES))
        return ast.FactArg(str(children[0]), kind, self._s(pos))

    def define(self, pos, children):
        head = children[0]
        body = children[1] if len(children) > 1 else ()
        return ast.Define(head, tuple(body), self._s(pos))

    def action(self, pos, children):
        closed = isinstance(children[0], Token) and children[0].type == "CLOSED"
        children = children[1:] if closed else children
        head, domain, requires, effects = children[0], (), (), []
        for child in children[1:]:
            if isinstance(child, tuple) and child and child[0] == "for":
                domain = child[1]
            elif isinstance(child, tuple) and child and child[0] == "requires":
                requires = child[1]
            else:
                effects.append(child)
        return ast.Action(head, tuple(domain), tuple(requires), tuple(effects), self._s(pos), closed)

    def for_clause(self, pos, children):
        return ("for", tuple(children[0]))

    def requires_clause(self, pos, children):
        return ("requires", tuple(children[0]))

    def effect_group(self, pos, children):
        adds: list[ast.Atom] = []
        deletes: list[ast.Atom] = []
        when: tuple = ()
        for kind, atoms in children:
            if kind == "adds":
                adds.extend(atoms)
            elif kind == "deletes":
                deletes.extend(atoms)
            else:
                when = atoms
        return ast.EffectGroup(tuple(adds), tuple(deletes), tuple(when))

    def adds(self, pos, children):
        return ("adds", list(children))

    def deletes(self, pos, children):
        return ("deletes", list(children))

    def when_clause(self, pos, children):
        return ("when", tuple(children[0]))

    def norm(self, pos, children):
        name, rest = str(children[0]), list(children[1:])
        title = rest.pop(0) if rest and isinstance(rest[0], _Title) else None
        metadata = rest.pop(0).pairs if rest and isinstance(rest[0], _Metadata) else ()
        overrides = rest.pop(0).names if rest and isinstance(rest[0], _Overrides) else ()
        op, action = rest[0], rest[1]
        body = tuple(rest[2]) if len(rest) > 2 else ()
        return ast.Norm(name, title and title.text, op, action, body, self._s(pos), overrides, metadata)

    def metadata(self, pos, children):
        keys = [key for key, _ in children]
        repeated = next((key for key in keys if keys.count(key) > 1), None)
        if repeated:
            raise NormSemanticError(f"metadata '{repeated}' is given twice", self._s(pos), source=self.text,
                                    hint="give each of " + ", ".join(ast.METADATA_KEYS) + " at most once")
        return _Metadata(tuple(children))

    def meta_pair(self, pos, children):
        key, value = str(children[0]), _unquote(children[1], self.filename, self.text)
        if key not in ast.METADATA_KEYS:
            close = difflib.get_close_matches(key, ast.METADATA_KEYS, n=1)
            raise NormSemanticError(f"unknown metadata '{key}'", self._tok_span(children[0]), source=self.text,
                                    hint=(f"did you mean '{close[0]}'? " if close else "")
                                    + "the keys are " + ", ".join(ast.METADATA_KEYS))
        if key in ast.DATE_KEYS:
            _iso_date(value, self._tok_span(children[1]), self.text)
        return key, value

    def overrides(self, pos, children):
        return _Overrides(tuple(str(child) for child in children))

    def deontic(self, pos, children):
        return DEONTIC_OPS[str(children[0])]

    def title(self, pos, children):
        return _Title(_unquote(children[0], self.filename, self.text))

    def invariant(self, pos, children):
        name, title, (head, body) = self._named(children)
        return ast.Invariant(name, title, head, body, self._s(pos))

    def constraint(self, pos, children):
        name, title, (head, body) = self._named(children)
        return ast.Constraint(name, title, head, body, self._s(pos))

    def _named(self, children):
        name, rest = str(children[0]), list(children[1:])
        title = rest.pop(0).text if rest and isinstance(rest[0], _Title) else None
        return name, title, rest[0]

    def never(self, pos, children):
        return (None, tuple(children[1]))

    def definite(self, pos, children):
        return (children[0], tuple(children[1]))

    def do_definite(self, pos, children):
        return (children[1], tuple(children[2]))

    def objective(self, pos, children):
        name, rest = str(children[0]), list(children[1:])
        title = rest.pop(0).text if rest and isinstance(rest[0], _Title) else None
        sense, aggregate, elements = str(rest[0]), str(rest[1]), tuple(rest[2:])
        return ast.Objective(name, title, sense, aggregate, elements, self._s(pos))

    def obj_element(self, pos, children):
        weight = None
        if not isinstance(children[0], ast.StatusLiteral):
            weight, children = children[0], children[1:]
        conditions = tuple(children[1]) if len(children) > 1 else ()
        return ast.ObjectiveElement(weight, children[0], conditions, self._s(pos))

    # literals ----------------------------------------------------
    def body(self, pos, children):
        return list(children)

    def positive(self, pos, children):
        return ast.StateLiteral(children[0], False, self._s(pos))

    def negative(self, pos, children):
        return ast.StateLiteral(children[1], True, self._s(pos))

    def negated_status(self, pos, children):
        literal = children[1]
        word = {v: k for k, v in STATUS_OPS.items() if k != "do"}[literal.op]
        raise NormSemanticError(
            f"negated status literal `not {word} {literal.atom.name}(...)`",
            self._s(pos), source=self.text,
            hint="the semantics has only positive status atoms in rule bodies (Definition 4.1); "
            "state the condition on the state instead, or split the norm",
        )

    def status_literal(self, pos, children):
        return ast.StatusLiteral(STATUS_OPS[str(children[0])], children[1], self._s(pos))

    def comparison(self, pos, children):
        left, op, right = children
        return ast.Comparison(str(op), left, right, self._s(pos))

    def atom(self, pos, children):
        return ast.Atom(str(children[0]), tuple(children[1:]), self._s(pos))

    # terms -------------------------------------------------------
    def var(self, pos, children):
        return ast.Var(str(children[0]), self._s(pos))

    def anon(self, pos, children):
        return ast.Anon(self._s(pos))

    def number(self, pos, children):
        return ast.Num(Fraction(str(children[0])), self._s(pos))

    def string(self, pos, children):
        _unquote(children[0], self.filename, self.text)  # refuses escapes clingo would refuse when solving
        return ast.Str(str(children[0]), self._s(pos))

    def constant(self, pos, children):
        return ast.Const(str(children[0]), self._s(pos))

    def function(self, pos, children):
        return ast.Func(str(children[0]), tuple(children[1:]), self._s(pos))

    def _binop(op):  # noqa: N805 - tiny factory for the arithmetic rules
        def build(self, pos, children):
            return ast.BinOp(op, children[0], children[1], self._s(pos))

        return build

    add, sub, mul, div, mod = _binop("+"), _binop("-"), _binop("*"), _binop("/"), _binop("\\")

    def neg(self, pos, children):
        return ast.Neg(children[0], self._s(pos))


# The builder's methods named by grammar rules and aliases (the rest are its helpers).
_RULE_METHODS = tuple(name for name in vars(_Builder) if not name.startswith("_"))


def _iso_date(value: str, span: Span, text: str) -> None:
    from datetime import date

    try:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", value):
            raise ValueError(value)
        date.fromisoformat(value)
    except ValueError:
        raise NormSemanticError(f"{value!r} is not a date", span, source=text,
                                hint="write dates as YYYY-MM-DD, e.g. \"2027-01-01\"") from None


class _Metadata:
    __slots__ = ("pairs",)

    def __init__(self, pairs: tuple[tuple[str, str], ...]) -> None:
        self.pairs = pairs


class _Overrides:
    __slots__ = ("names",)

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names


class _Title:
    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


# The escapes a quoted string may use: clingo's own, so a string term means the same to
# `norms check` and to clingo when solving (clingo refuses any other escape).
_ESCAPES = {"\\": "\\", '"': '"', "n": "\n"}
_ESCAPE = re.compile(r"\\(.)", re.DOTALL)


def _unquote(token: Token, filename: str, text: str) -> str:
    """A quoted string's value; an escape other than clingo's is a NormSyntaxError at it."""
    body = str(token)[1:-1]
    if "\\" not in body:
        return body
    for match in _ESCAPE.finditer(body):
        if match.group(1) not in _ESCAPES:
            column = token.column + 1 + match.start()
            raise NormSyntaxError(f"unknown escape '\\{match.group(1)}' in a string",
                                  Span(filename, token.line, column, token.line, column + 2), source=text,
                                  hint="strings know only \\\\, \\\" and \\n (clingo's escapes)")
    return _ESCAPE.sub(lambda m: _ESCAPES[m.group(1)], body)


__all__ = ["parse_file", "parse_source", "parse_text", "Tree"]
