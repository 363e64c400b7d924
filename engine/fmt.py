"""``guardian norms fmt``: one canonical layout for norm files.

The file is cut into items (at each line that starts with a keyword); the text between items
(comments, blank lines) is kept as written, blank runs shortened to one line, and each item is
printed again from its syntax tree:

* a norm, invariant, constraint or objective: ``norm NAME "title":`` on its own line, the rule
  on the next, indented by four spaces, long conditions continued by eight;
* a definition or an action on one line when it fits in ``WIDTH`` columns, else each clause
  (``when``, ``for``, ``requires``, an effect group) on its own line indented by four;
* a trailing comment two spaces after its item;
* one space after commas and around ``when``, comparisons and arithmetic operators, none
  inside parentheses; parentheses only where the tree needs them.

An item with a comment inside it is kept as written (reprinting would lose the comment).
``fmt`` is idempotent and ``parse(fmt(x))`` has the same syntax tree as ``parse(x)``
(tests/test_fmt.py checks both with hypothesis).
"""

from __future__ import annotations

import re
from fractions import Fraction

from engine.language import ast

WIDTH = 100
INDENT = "    "
CONTINUE = "        "
ITEM_START = re.compile(r"(?m)^[ \t]*(include|param|define|action|closed(?=\s+action\b)|norm|invariant|constraint|objective|fact)\b"
    r"(?![ \t]*[(,.)])")  # a keyword, not a predicate of that name at a line's start
STATUS_WORDS = {"F": "forbidden", "P": "permitted", "O": "obligatory", "Do": "do"}
DEONTIC_WORDS = {"F": "forbid", "P": "permit", "O": "oblige", "Do": "do"}
PRECEDENCE = {"+": 1, "-": 1, "*": 2, "/": 2, "\\": 2}


def format_text(text: str, filename: str = "<string>") -> str:
    """The canonical layout of a norm text; a NormError (with file:line:col) if it does not parse."""
    from engine.language.parser import parse_text

    parse_text(text, filename)  # every syntax error first, as `norms check` reports it
    pieces: list[str] = []
    starts = [m.start(1) for m in ITEM_START.finditer(text)]
    pieces.append(_between(text[:starts[0]] if starts else text, first=True))
    for index, begin in enumerate(starts):
        end = starts[index + 1] if index + 1 < len(starts) else len(text)
        chunk = text[begin:end]
        item_text, rest = _split_item(chunk)
        pieces.append(_item(item_text, filename))
        pieces.append(_between(rest, first=False))
    out = "".join(pieces).rstrip("\n")
    return out + "\n" if out else ""


def _split_item(chunk: str) -> tuple[str, str]:
    """The item (up to its final full stop) and what follows it (comments, blank lines)."""
    end = _item_end(chunk)
    return chunk[:end], chunk[end:]


def _item_end(chunk: str) -> int:
    """Index just past the item's final '.': the last full stop outside strings, comments and numbers."""
    last = 0
    quoted = False
    index = 0
    while index < len(chunk):
        char = chunk[index]
        if quoted:
            if char == "\\":
                index += 1
            elif char == '"':
                quoted = False
        elif char == '"':
            quoted = True
        elif char == "#":
            newline = chunk.find("\n", index)
            index = len(chunk) if newline < 0 else newline
            continue
        elif char == "." and not (index + 1 < len(chunk) and chunk[index + 1].isdigit()
                                  and index > 0 and chunk[index - 1].isdigit()):
            last = index + 1
        index += 1
    return last


def _between(text: str, first: bool) -> str:
    """The text between two items: a trailing comment on the item's last line, then whole lines
    of comments and blank lines (kept, indentation dropped, blank runs shortened to one). The
    last, partial line holds only the next item's indentation."""
    lines = text.split("\n")
    trailing = "" if first else lines.pop(0).strip()
    whole = [line.strip() for line in lines[:-1]]
    kept: list[str] = []
    for line in whole:
        if line or (kept and kept[-1]) or (not kept and not first):
            kept.append(line)
    out = "".join(line + "\n" for line in kept)
    if first:
        return out
    return (f"  {trailing}" if trailing else "") + "\n" + out


def _item(text: str, filename: str) -> str:
    from engine.language.parser import parse_text

    if _has_comment(text):
        return text.strip()
    return "\n".join(render_item(item) for item in parse_text(text, filename))  # `p. q.` on one line: two


def _has_comment(text: str) -> bool:
    quoted = False
    for index, char in enumerate(text):
        if char == '"' and (index == 0 or text[index - 1] != "\\"):
            quoted = not quoted
        elif char == "#" and not quoted:
            return True
    return False


# ---------------------------------------------------------------- items


def render_item(item: ast.Item) -> str:
    renderer = {ast.FactDecl: _fact, ast.Include: _include, ast.Param: _param, ast.Define: _define,
                ast.Action: _action, ast.Norm: _norm, ast.Invariant: _invariant,
                ast.Constraint: _constraint, ast.Objective: _objective}[type(item)]
    return renderer(item)


def _fact(item: ast.FactDecl) -> str:
    args = ", ".join(a.name + (f": {a.type}" if a.type else "") for a in item.args)
    return f"fact {item.predicate}" + (f"({args})" if item.args else "") + "."


def _include(item: ast.Include) -> str:
    return f"include {_quote(item.path)}."


def _param(item: ast.Param) -> str:
    return f"param {item.name} = {_decimal(item.value)}."


def _define(item: ast.Define) -> str:
    head = f"define {atom(item.head)}"
    return _clauses(head, [("when", item.body)] if item.body else [])


def _action(item: ast.Action) -> str:
    clauses: list[tuple[str, tuple]] = []
    if item.domain:
        clauses.append(("for", item.domain))
    if item.requires:
        clauses.append(("requires", item.requires))
    for group in item.effects:
        parts = []
        if group.adds:
            parts.append("adds " + ", ".join(atom(a) for a in group.adds))
        if group.deletes:
            parts.append("deletes " + ", ".join(atom(a) for a in group.deletes))
        if group.when:
            parts.append("when " + literals(group.when))
        clauses.append(("", (" ".join(parts),)))
    return _clauses(f"{'closed ' if item.closed else ''}action {atom(item.head)}", clauses)


def _clauses(head: str, clauses: list[tuple[str, tuple]]) -> str:
    rendered = [f"{word} {literals(body)}" if word else body[0] for word, body in clauses]
    one_line = " ".join([head, *rendered]) + "."
    if len(one_line) <= WIDTH:
        return one_line
    return "\n".join([head] + [INDENT + _wrap(line, INDENT) for line in rendered]) + "."


def _header(kind: str, name: str, title: str | None) -> str:
    return f"{kind} {name}" + (f" {_quote(title)}" if title is not None else "") + ":"


def _norm(item: ast.Norm) -> str:
    body = f"{DEONTIC_WORDS[item.op]} {atom(item.action)}" + (f" when {literals(item.body)}" if item.body else "")
    header = _header("norm", item.name, item.title)
    if item.metadata:
        header = header[:-1] + " with " + ", ".join(f"{key} {_quote(value)}" for key, value in item.metadata) + ":"
    if item.overrides:
        header = header[:-1] + f" overrides {', '.join(item.overrides)}:"
    return _headed(header, body)


def _headed(header: str, body: str) -> str:
    """A named rule: its header on a line of its own, the rule below it (as legal texts set an
    article's title above its text)."""
    return f"{header}\n{INDENT}{_wrap(body, INDENT)}."


def _wrap(line: str, indent: str) -> str:
    """A long line broken after commas at the top level, continued by CONTINUE."""
    if len(indent) + len(line) <= WIDTH:
        return line
    parts = _top_level_commas(line)
    lines, current = [], ""
    for part in parts:
        candidate = f"{current}, {part}" if current else part
        if current and len(indent) + len(candidate) > WIDTH:
            lines.append(current + ",")
            current = part
        else:
            current = candidate
    lines.append(current)
    return ("\n" + CONTINUE).join(lines)


def _top_level_commas(line: str) -> list[str]:
    parts, depth, quoted, start = [], 0, False, 0
    for index, char in enumerate(line):
        if char == '"' and (index == 0 or line[index - 1] != "\\"):
            quoted = not quoted
        elif quoted:
            continue
        elif char in "({":
            depth += 1
        elif char in ")}":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(line[start:index].strip())
            start = index + 1
    parts.append(line[start:].strip())
    return parts


def _invariant(item: ast.Invariant) -> str:
    if item.head is None:
        body = f"never {literals(item.body)}"
    else:
        head = atom(item.head) if isinstance(item.head, ast.Atom) else literal(item.head)
        body = f"{head} when {literals(item.body)}"
    return _headed(_header("invariant", item.name, item.title), body)


def _constraint(item: ast.Constraint) -> str:
    if item.head is None:
        body = f"never {literals(item.body)}"
    else:
        body = f"do {atom(item.head)} when {literals(item.body)}"
    return _headed(_header("constraint", item.name, item.title), body)


def _objective(item: ast.Objective) -> str:
    elements = []
    for element in item.elements:
        text = (f"{term(element.weight)} : " if element.weight is not None else "") + literal(element.literal)
        if element.conditions:
            text += ", " + literals(element.conditions)
        elements.append(text)
    header = _header("objective", item.name, item.title)
    one_line = f"{INDENT}{item.sense} {item.aggregate} {{ {' ; '.join(elements)} }}."
    if len(one_line) <= WIDTH:
        return f"{header}\n{one_line}"
    inner = (" ;\n" + CONTINUE).join(elements)
    return f"{header}\n{INDENT}{item.sense} {item.aggregate} {{\n{CONTINUE}{inner}\n{INDENT}}}."


# ---------------------------------------------------------------- literals and terms


def literals(body: tuple) -> str:
    return ", ".join(literal(lit) for lit in body)


def literal(lit) -> str:
    if isinstance(lit, ast.Comparison):
        return f"{term(lit.left)} {lit.op} {term(lit.right)}"
    if isinstance(lit, ast.StatusLiteral):
        return f"{STATUS_WORDS[lit.op]} {atom(lit.atom)}"
    return ("not " if lit.negated else "") + atom(lit.atom)


def atom(a: ast.Atom) -> str:
    return a.name + (f"({', '.join(term(t) for t in a.args)})" if a.args else "")


def term(t, parent: int = 0, right: bool = False) -> str:
    """A term with the parentheses its tree needs: a child of lower precedence, or a right child
    of equal precedence (the operators associate to the left)."""
    if isinstance(t, ast.Var):
        return t.name
    if isinstance(t, ast.Anon):
        return "_"
    if isinstance(t, ast.Const):
        return t.name
    if isinstance(t, ast.Num):
        return str(t.value.numerator) if t.value.denominator == 1 else _decimal(t.value)
    if isinstance(t, ast.Str):
        return t.value
    if isinstance(t, ast.Func):
        return f"{t.name}({', '.join(term(a) for a in t.args)})"
    if isinstance(t, ast.Neg):
        inner = term(t.operand, 3)
        return f"-{inner}" if not inner.startswith("-") else f"-({inner})"
    level = PRECEDENCE[t.op]
    text = f"{term(t.left, level)} {t.op} {term(t.right, level, right=True)}"
    return f"({text})" if level < parent or (right and level == parent) or parent == 3 else text


def _decimal(value: Fraction) -> str:
    """A param's value as the decimal it was written as (the grammar only has finite decimals)."""
    if value.denominator == 1:
        return str(value.numerator)
    sign = "-" if value < 0 else ""
    value = abs(value)
    whole, rest = divmod(value.numerator, value.denominator)
    digits = ""
    while rest and len(digits) < 1000:
        rest *= 10
        digit, rest = divmod(rest, value.denominator)
        digits += str(digit)
    return f"{sign}{whole}.{digits}"


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
