"""What each grammar rule builds in the fast reading (engine/language/lalr_driver.py's loop):
the AST node the reference reading's builder would make from Lark's parse tree, with the span
Lark's ``propagate_positions`` would give it.

A stack entry is a tuple: a token ``(text, start, end, 0, terminal)``, a node ``(value, start,
end, height)``, start and end as positions ``line << LINE | column`` (an inlined rule's node,
``_item`` or a ``x*`` list, holds the list of its children's entries). A node's run from its
first child's start to its last child's end, the tokens the tree leaves out (``"norm"``,
``"("``) included, as Lark's positions do; the height counts the parse-tree nodes below, to
hold the nesting bound where the tree reading holds it.

The rules met in every rule body (terms, atoms, literals, bodies) build their nodes here, in a
few lines each; every other rule goes through the builder's own method, with Lark tokens for
its kept tokens. tests/test_parser_inline.py checks the two readings give the same AST
with the same spans.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction
from typing import Callable

from lark import Token

from engine.diagnostics import Span
from engine.language import ast
from engine.language.lalr_driver import COLUMN, LINE, Refused

Entry = tuple
Reduction = Callable[[list], Entry]


def _maker(cls: type) -> Callable:
    """A constructor of ``cls`` (a frozen dataclass) that writes the fields into the new
    instance's ``__dict__`` in order, as the generated ``__init__`` leaves them: that one writes
    each field through ``object.__setattr__``, and costs about twice as much; the fast reading
    makes ~350,000 nodes and spans per MB. Any class this cannot mirror (a ``__post_init__``,
    slots, defaults to fill, not frozen) keeps its own constructor; tests/test_parser_inline.py
    checks the made objects equal the constructor's, field for field."""
    params = getattr(cls, "__dataclass_params__", None)
    names = tuple(f.name for f in dataclasses.fields(cls))
    if params is None or not params.frozen or hasattr(cls, "__post_init__") or "__slots__" in vars(cls) \
            or not 2 <= len(names) <= 5:
        return cls
    new = object.__new__
    first, second, *rest = names
    if not rest:
        def make(a, b):
            made = new(cls)
            fields = made.__dict__
            fields[first] = a
            fields[second] = b
            return made
    elif len(rest) == 1:
        third, = rest

        def make(a, b, c):
            made = new(cls)
            fields = made.__dict__
            fields[first] = a
            fields[second] = b
            fields[third] = c
            return made
    elif len(rest) == 2:
        third, fourth = rest

        def make(a, b, c, d):
            made = new(cls)
            fields = made.__dict__
            fields[first] = a
            fields[second] = b
            fields[third] = c
            fields[fourth] = d
            return made
    else:
        third, fourth, fifth = rest

        def make(a, b, c, d, e):
            made = new(cls)
            fields = made.__dict__
            fields[first] = a
            fields[second] = b
            fields[third] = c
            fields[fourth] = d
            fields[fifth] = e
            return made
    return make


_SPAN = _maker(Span)
_NODE = {cls: _maker(cls) for cls in (ast.Var, ast.Const, ast.Num, ast.Atom, ast.Func, ast.StateLiteral,
                                      ast.StatusLiteral, ast.Comparison, ast.BinOp, ast.Neg)}


class Reductions:
    """The reductions of one parse: spans name this file."""

    def __init__(self, builder, drop: frozenset[str], status_ops: dict[str, str], filename: str) -> None:
        self.builder, self.drop, self.status_ops = builder, drop, status_ops

        def span(start: int, end: int) -> Span:
            return _SPAN(filename, start >> LINE, start & COLUMN, end >> LINE, end & COLUMN)

        self.span = span

    def for_rules(self, rules: list) -> list[Reduction]:
        return [self._reduction(rule) for rule in rules]

    # ---------------------------------------------------------------- positions

    def position(self, start: int, end: int) -> tuple[int, int, int, int]:
        return start >> LINE, start & COLUMN, end >> LINE, end & COLUMN

    def token(self, entry: Entry) -> Token:
        text, start, end, _, kind = entry
        return Token(kind, text, None, start >> LINE, start & COLUMN, end >> LINE, end & COLUMN, None)

    # ---------------------------------------------------------------- choosing a rule's reduction

    def _reduction(self, rule) -> Reduction:
        name = rule.alias or rule.origin.name
        symbols = tuple(symbol.name for symbol in rule.expansion)
        inlined = tuple(not symbol.is_term and symbol.name.startswith("_") for symbol in rule.expansion)
        if name.startswith("_"):
            return self._inline(inlined)
        if rule.options.expand1 and not rule.alias:
            return self._single_child(inlined)
        fast = _FAST.get((name, symbols))
        if fast is not None and not any(inlined[:-2] if name in _STARRED else inlined):
            return fast(self)
        return self._generic(getattr(self.builder, name), inlined)

    def _flat(self, children: list, inlined: tuple[bool, ...]) -> list:
        """The children with each inlined child's own children in its place. A first inlined
        child's list is extended in place (no one else holds it), so growing lists stay linear."""
        if inlined[0]:
            flat, children, inlined = children[0][0], children[1:], inlined[1:]
        else:
            flat = []
        for child, spliced in zip(children, inlined):
            if spliced:
                flat.extend(child[0])
            else:
                flat.append(child)
        return flat

    def _inline(self, inlined: tuple[bool, ...]) -> Reduction:
        """An inlined rule (``_item``, ``x*``): its parent takes its children. A list growing
        by one item (``x* x``) is extended in place, so a list of n items costs n steps."""
        if not any(inlined):
            def reduce(children):  # a fresh list from the loop: the children themselves
                height = 0
                for child in children:
                    if child[3] > height:
                        height = child[3]
                return children, children[0][1], children[-1][2], height
        elif inlined[0] and not any(inlined[1:]):
            def reduce(children):
                first = children[0]
                flat, height = first[0], first[3]
                for child in children[1:]:
                    flat.append(child)
                    if child[3] > height:
                        height = child[3]
                return flat, first[1], children[-1][2], height
        else:
            def reduce(children):
                flat = self._flat(children, inlined)  # a spliced child's height is its list's
                return flat, flat[0][1], flat[-1][2], max(child[3] for child in children)

        return reduce

    def _single_child(self, inlined: tuple[bool, ...]) -> Reduction:
        """A `?rule` whose tokens the tree drops but one child (``"(" term ")"``): the child
        itself, spanning the whole rule in its parent's position (Lark's container position)."""
        drop = self.drop

        def reduce(children):
            flat = self._flat(children, inlined)
            kept = [entry for entry in flat if not (len(entry) == 5 and entry[4] in drop)]
            if len(kept) != 1 or len(kept[0]) != 4:  # not in this grammar: leave it to Lark
                raise Refused
            return kept[0][0], flat[0][1], flat[-1][2], kept[0][3]

        return reduce

    def _generic(self, method, inlined: tuple[bool, ...]) -> Reduction:
        """The builder's method, given the children the tree keeps (tokens as Lark Tokens)."""
        drop = self.drop

        def reduce(children):
            flat = self._flat(children, inlined) if any(inlined) else children
            if not flat:
                return method(None, []), 0, 0, 1
            kept, height = [], 0
            for entry in flat:
                if len(entry) == 5:
                    if entry[4] not in drop:
                        kept.append(self.token(entry))
                else:
                    kept.append(entry[0])
                    if entry[3] > height:
                        height = entry[3]
            start, end = flat[0][1], flat[-1][2]
            return method(self.position(start, end), kept), start, end, height + 1

        return reduce


# ---------------------------------------------------------------- the rules of every rule body
# Each makes exactly what the builder's method of the same name makes (parser._Builder).


def _leaf(cls: type, read: Callable[[str], object] = str) -> Callable[[Reductions], Reduction]:
    """A term of one token: a variable, a constant, a number (its text read as a Fraction)."""
    def factory(r: Reductions) -> Reduction:
        span, make = r.span, _NODE[cls]

        def reduce(children):
            text, start, end, _, _ = children[0]
            return make(read(text), span(start, end)), start, end, 1

        return reduce

    return factory


def _atom_name(r: Reductions) -> Reduction:
    span, Atom = r.span, _NODE[ast.Atom]

    def reduce(children):
        text, start, end, _, _ = children[0]
        return Atom(text, (), span(start, end)), start, end, 1

    return reduce


def _call(make) -> Callable[[Reductions], Reduction]:
    """``NAME "(" term ")"`` for atoms and function terms."""
    def factory(r: Reductions) -> Reduction:
        span = r.span

        def reduce(children):
            name, (value, _, _, height), close = children[0], children[2], children[3]
            start, end = name[1], close[2]
            return make(name[0], (value,), span(start, end)), start, end, height + 1

        return reduce

    return factory


def _call_list(make) -> Callable[[Reductions], Reduction]:
    """``NAME "(" term ("," term)+ ")"``: the list holds comma, term, comma, term, ..."""
    def factory(r: Reductions) -> Reduction:
        span = r.span

        def reduce(children):
            name, first, rest, close = children[0], children[2], children[3], children[4]
            args, height = [first[0]], max(first[3], rest[3])
            args.extend(entry[0] for entry in rest[0][1::2])
            start, end = name[1], close[2]
            return make(name[0], tuple(args), span(start, end)), start, end, height + 1

        return reduce

    return factory


def _positive(r: Reductions) -> Reduction:
    StateLiteral = _NODE[ast.StateLiteral]

    def reduce(children):
        atom, start, end, height = children[0]
        return StateLiteral(atom, False, atom.span), start, end, height + 1  # the atom's span: equal, shared

    return reduce


def _negative(r: Reductions) -> Reduction:
    span, StateLiteral = r.span, _NODE[ast.StateLiteral]

    def reduce(children):
        (_, start, _, _, _), (atom, _, end, height) = children
        return StateLiteral(atom, True, span(start, end)), start, end, height + 1

    return reduce


def _status_literal(r: Reductions) -> Reduction:
    span, StatusLiteral, ops = r.span, _NODE[ast.StatusLiteral], r.status_ops

    def reduce(children):
        (word, start, _, _, _), (atom, _, end, height) = children
        return StatusLiteral(ops[word], atom, span(start, end)), start, end, height + 1

    return reduce


def _body_one(r: Reductions) -> Reduction:
    def reduce(children):
        value, start, end, height = children[0]
        return [value], start, end, height + 1

    return reduce


def _body_list(r: Reductions) -> Reduction:
    def reduce(children):
        (value, start, _, height), (rest, _, end, rest_height) = children
        literals = [value]
        literals.extend(entry[0] for entry in rest[1::2])
        return literals, start, end, max(height, rest_height) + 1

    return reduce


def _comparison(r: Reductions) -> Reduction:
    span, Comparison = r.span, _NODE[ast.Comparison]

    def reduce(children):
        (left, start, _, left_height), op, (right, _, end, right_height) = children
        return Comparison(op[0], left, right, span(start, end)), start, end, max(left_height, right_height) + 1

    return reduce


def _binop(op: str) -> Callable[[Reductions], Reduction]:
    def factory(r: Reductions) -> Reduction:
        span, BinOp = r.span, _NODE[ast.BinOp]

        def reduce(children):
            (left, start, _, left_height), _, (right, _, end, right_height) = children
            return BinOp(op, left, right, span(start, end)), start, end, max(left_height, right_height) + 1

        return reduce

    return factory


def _neg(r: Reductions) -> Reduction:
    span, Neg = r.span, _NODE[ast.Neg]

    def reduce(children):
        minus, (operand, _, end, height) = children
        start = minus[1]
        return Neg(operand, span(start, end)), start, end, height + 1

    return reduce


_STARRED = {"atom", "function", "body"}  # their last-but-one symbol is an inlined ``("," x)*`` list
_FAST: dict[tuple[str, tuple[str, ...]], Callable[[Reductions], Reduction]] = {
    ("var", ("VARIABLE",)): _leaf(ast.Var),
    ("constant", ("NAME",)): _leaf(ast.Const),
    ("number", ("NUMBER",)): _leaf(ast.Num, Fraction),
    ("atom", ("NAME",)): _atom_name,
    ("atom", ("NAME", "LPAR", "term", "RPAR")): _call(_NODE[ast.Atom]),
    ("atom", ("NAME", "LPAR", "term", "__atom_star_9", "RPAR")): _call_list(_NODE[ast.Atom]),
    ("function", ("NAME", "LPAR", "term", "RPAR")): _call(_NODE[ast.Func]),
    ("function", ("NAME", "LPAR", "term", "__atom_star_9", "RPAR")): _call_list(_NODE[ast.Func]),
    ("positive", ("atom",)): _positive,
    ("negative", ("NOT", "atom")): _negative,
    ("status_literal", ("STATUS", "atom")): _status_literal,
    ("status_literal", ("DO", "atom")): _status_literal,
    ("body", ("literal",)): _body_one,
    ("body", ("literal", "__body_star_8")): _body_list,
    ("comparison", ("term", "CMP", "term")): _comparison,
    ("add", ("sum", "PLUS", "product")): _binop("+"),
    ("sub", ("sum", "MINUS", "product")): _binop("-"),
    ("mul", ("product", "STAR", "unary")): _binop("*"),
    ("div", ("product", "SLASH", "unary")): _binop("/"),
    ("mod", ("product", "BACKSLASH", "unary")): _binop("\\"),
    ("neg", ("MINUS", "unary")): _neg,
}
