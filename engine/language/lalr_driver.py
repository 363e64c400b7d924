"""A tight loop that runs one Lark LALR parser: Lark's own tables, contextual lexers and rule
callbacks, without the per-token layers of Lark's generic driver.

Lark's driver spends most of an inline parse outside the grammar: a generator per token,
position bookkeeping objects, a deprecation shim in every ``Token``, and a dictionary keyed by
rule objects that compares them in Python. This loop does the same steps (lex with the current
state's lexer, shift, reduce through the rule's callback) over plain dictionaries. It gives up
at the first thing it does not expect (no token matches, no action for a token) by raising
:class:`Refused`; the caller then parses with Lark itself, whose errors are the ones users see.

Only Lark's LALR parser with the contextual lexer, no lexer callbacks and no postlexer is
driven; :func:`machine` returns None for anything else (or a Lark whose internals moved).
"""

from __future__ import annotations

from typing import Any, Callable

from lark import Lark, Token
from lark.parse_tree_builder import ExpandSingleChild
from lark.parsers.lalr_analysis import Shift


class Refused(Exception):
    """The text is not one the loop reads (an error, or something unusual): ask Lark."""


class Machine:
    """The tables of one Lark parser in the shape the loop reads."""

    def __init__(self, lark: Lark) -> None:
        frontend = lark.parser
        table = frontend.parser.parser.parse_table
        callbacks = frontend.parser.parser.callbacks
        # per state: terminal or rule name -> new state (an int: shift or goto) or a reduction
        self.actions: dict[int, dict[str, Any]] = {
            state: {name: arg if action is Shift else _reduction(arg, callbacks[arg])
                    for name, (action, arg) in row.items()}
            for state, row in table.states.items()}
        self.start = table.start_states["start"]
        self.end = table.end_states["start"]
        # per state: its lexer's regular expressions, keyword callbacks, ignored and newline terminals
        self.lexers = {state: (tuple(lexer.scanner._mres), dict(lexer.callback), lexer.ignore_types,
                               lexer.newline_types)
                       for state, lexer in frontend.lexer.lexers.items()}


def _reduction(rule, callback) -> tuple[Callable | None, int, str]:
    """(callback, children, rule name); the callback None where Lark's would hand its only child
    up unchanged (a `?rule` of one symbol: ``?sum: product``), so the loop skips the call."""
    single = isinstance(callback, ExpandSingleChild) and len(rule.expansion) == 1
    return None if single else callback, len(rule.expansion), rule.origin.name


def machine(lark: Lark) -> Machine | None:
    """The loop's tables for ``lark``, or None when the loop cannot drive it faithfully."""
    options = lark.options
    if options.parser != "lalr" or options.lexer != "contextual" or options.postlex is not None \
            or options.lexer_callbacks:
        return None
    try:
        if any(isinstance(key, str) for key in lark.parser.parser.parser.callbacks):
            return None  # a terminal's callback (a transformer method named like a terminal)
        return Machine(lark)
    except AttributeError:  # another Lark version keeps these elsewhere
        return None


def parse(machine: Machine, text: str) -> Any:
    """What ``lark.parse(text)`` returns, or :class:`Refused`."""
    actions, lexers = machine.actions, machine.lexers
    states: list[int] = [machine.start]
    values: list[Any] = []
    new_token: Callable[..., Token] = str.__new__  # Token's own __new__ is a slow compatibility shim
    pos, line, line_start, length = 0, 1, 0, len(text)
    while pos < length:
        patterns, keyword, ignored, newlines = lexers[states[-1]]
        for pattern in patterns:
            match = pattern.match(text, pos)
            if match is not None:
                break
        else:
            raise Refused
        kind, end = match.lastgroup, match.end()
        value = match.group()
        if kind in ignored:
            if kind in newlines and "\n" in value:
                line += value.count("\n")
                line_start = pos + value.rindex("\n") + 1
            pos = end
            continue
        token = new_token(Token, value)
        token.type, token.value, token.start_pos, token.line, token.column = kind, value, pos, line, pos - line_start + 1
        if kind in newlines and "\n" in value:
            line += value.count("\n")
            line_start = pos + value.rindex("\n") + 1
        token.end_line, token.end_column, token.end_pos = line, end - line_start + 1, end
        if kind in keyword:
            token = keyword[kind](token)
            kind = token.type
        pos = end
        while True:  # reduce as the table says, then shift the token
            action = actions[states[-1]].get(kind)
            if type(action) is int:
                states.append(action)
                values.append(token)
                break
            if action is None:
                raise Refused
            if action[0] is None:  # a `?rule` of one symbol hands its child up unchanged: a goto only
                states[-1] = actions[states[-2]][action[2]]
            else:
                _reduce(actions, states, values, action)
    while True:  # the end of the text: reduce up to the end state
        action = actions[states[-1]].get("$END")
        if type(action) is not tuple:  # no action, or a shift of the end: Lark's error too
            raise Refused
        _reduce(actions, states, values, action)
        if states[-1] == machine.end:
            return values[-1]


def _reduce(actions: dict, states: list[int], values: list, action: tuple) -> None:
    callback, size, origin = action
    if callback is None:  # a `?rule` with one child: Lark hands the child up unchanged
        states[-1] = actions[states[-2]][origin]
        return
    if size:
        children = values[-size:]
        del states[-size:]
        del values[-size:]
    else:
        children = []
    values.append(callback(children))
    states.append(actions[states[-1]][origin])
