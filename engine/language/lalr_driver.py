"""A tight loop that runs Lark's LALR tables and contextual lexers, with the caller's own
reductions: Lark decides what the grammar means (its tables, each state's lexer, its keyword
rule), the caller decides what a reduction builds.

Lark's driver spends most of a parse outside the grammar: a generator per token, a ``Token``
object per token (eight attribute writes and a deprecation shim), position bookkeeping, and a
chain of generic callback wrappers per reduction. This loop keeps a token as a plain tuple
``(text, start, end, 0, terminal)``, its start and end as ``line << LINE | column`` ints
(counted as the loop passes each line; the caller makes spans of them only for what it
builds), runs a chain of one-child ``?rule`` reductions as one memoised state move, and hands
each other reduction the stack entries of its rule's symbols. It gives up at the first thing
it does not expect (no token matches, no action for a token) by raising :class:`Refused`; the
caller then parses with Lark itself, whose errors are the ones users see.

Only Lark's LALR parser with the contextual lexer, no lexer callbacks but Lark's own keyword
rule and no postlexer is driven; :func:`machine` returns None for anything else (or a Lark
whose internals moved).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

from lark import Lark
from lark.lexer import PatternStr, UnlessCallback
from lark.parsers.lalr_analysis import Shift


class Refused(Exception):
    """The text is not one the loop reads (an error, or something unusual): ask Lark."""


class _Unsupported(Exception):
    """A Lark feature the loop does not reproduce: every text goes to the reference reading."""


class Machine:
    """The tables of one Lark parser in the shape the loop reads.

    ``rules``: Lark's rule objects, indexed as the loop's reductions name them; the caller
    makes one reduction per rule (:func:`parse`'s ``reductions``)."""

    def __init__(self, lark: Lark) -> None:
        frontend = lark.parser
        table = frontend.parser.parser.parse_table
        self.rules: list = []
        index: dict = {}
        # per state: terminal or rule name -> new state (an int: shift or goto) or a reduction
        # (rule index or None, number of symbols, rule name); None where the rule hands its only
        # child up unchanged (a `?rule` of one symbol: ``?sum: product``): only the state moves
        self.actions: dict[int, dict[str, Any]] = {}
        for state, row in table.states.items():
            self.actions[state] = {name: arg if action is Shift else self._reduction(arg, index)
                                   for name, (action, arg) in row.items()}
        self.start = table.start_states["start"]
        self.end = table.end_states["start"]
        # per state: its lexer's one regular expression, keywords per terminal, ignored terminals
        self.lexers = {state: _state_lexer(lexer) for state, lexer in frontend.lexer.lexers.items()}
        # (state below, top, terminal) -> the top state after a chain of `?rule`s, met so far
        self.units: dict[tuple[int, int, str], int] = {}

    def _reduction(self, rule, index: dict) -> tuple[int | None, int, str]:
        size = len(rule.expansion)
        if rule.options.expand1 and not rule.alias and size == 1:
            return None, size, rule.origin.name
        if rule not in index:
            index[rule] = len(self.rules)
            self.rules.append(rule)
        return index[rule], size, rule.origin.name


def _state_lexer(lexer) -> tuple[Any, dict[str, dict[str, str]], frozenset[str]]:
    """One state's lexer: Lark's own alternation (so the terminals' order and priorities are
    its), and its keyword rule (a NAME whose text is a keyword of this state becomes it)."""
    if lexer.user_callbacks or len(lexer.scanner._mres) != 1:
        raise _Unsupported
    keywords: dict[str, dict[str, str]] = {}
    for terminal, callback in lexer.callback.items():
        if type(callback) is not UnlessCallback:
            raise _Unsupported
        words: dict[str, str] = {}
        for keyword in callback.scanner.terminals:  # fullmatch: the first equal string wins
            if not isinstance(keyword.pattern, PatternStr) or keyword.pattern.flags:
                raise _Unsupported
            words.setdefault(keyword.pattern.value, keyword.name)
        keywords[terminal] = words
    return lexer.scanner._mres[0], keywords, frozenset(lexer.ignore_types)


def machine(lark: Lark) -> Machine | None:
    """The loop's tables for ``lark``, or None when the loop cannot drive it faithfully."""
    options = lark.options
    if options.parser != "lalr" or options.lexer != "contextual" or options.postlex is not None \
            or options.lexer_callbacks or options.maybe_placeholders and _has_placeholders(lark):
        return None
    try:
        return Machine(lark)
    except (AttributeError, KeyError, _Unsupported):  # another Lark version keeps these elsewhere
        return None


def _has_placeholders(lark: Lark) -> bool:
    """Whether some rule has ``[x]`` (its missing part a None child, which the loop does not add)."""
    return any(getattr(rule.options, "empty_indices", ()) for rule in lark.rules)


Reduction = Callable[[list], Any]

# A position as one int: line << 32 | column (1-based, as Lark counts them), so that a token
# carries its start and end in two ints and a span needs no search.
LINE = 32
COLUMN = (1 << LINE) - 1


def parse(machine: Machine, text: str, reductions: Sequence[Reduction]) -> Any:
    """The entry the start rule's reduction returns, or :class:`Refused`.

    ``reductions[i]`` builds rule ``machine.rules[i]``'s stack entry from its symbols'
    entries; a token's is ``(text, start, end, 0, terminal)``, start and end positions as
    ``line << LINE | column`` (the end is the column after the token's last character)."""
    actions, lexers = machine.actions, machine.lexers
    states: list[int] = [machine.start]
    values: list[Any] = []
    units = machine.units
    pos, length = 0, len(text)
    if length > COLUMN:  # a column might not fit its bits (no rule file is 4 GB): leave it to Lark
        raise Refused
    # the current line: where it starts, its "\n" (or the text's end), and position - offset
    line_start, line_end, base = 0, text.find("\n"), (1 << LINE) + 1
    if line_end < 0:
        line_end = length
    while pos < length:
        state = states[-1]
        regex, keywords, ignored = lexers[state]
        match = regex.match(text, pos)
        if match is None:
            raise Refused
        kind, start, pos = match.lastgroup, pos, match.end()
        if kind in ignored:
            continue
        while start > line_end:  # the token starts on a later line
            base += (1 << LINE) + line_start - line_end - 1
            line_start = line_end + 1
            line_end = text.find("\n", line_start)
            if line_end < 0:
                line_end = length
        if pos > line_end:  # a token across a line break: not one of this grammar's
            raise Refused
        value = match.group()
        if kind in keywords:
            kind = keywords[kind].get(value, kind)
        token = (value, base + start, base + pos, 0, kind)
        while True:  # reduce as the table says, then shift the token
            top = states[-1]
            action = actions[top].get(kind)
            if type(action) is int:
                states.append(action)
                values.append(token)
                break
            if action is None:
                raise Refused
            rule, size, origin = action
            if rule is None:  # `?rule`s of one child: the child goes up unchanged, only the state moves
                key = (states[-2], top, kind)
                moved = units.get(key)
                if moved is None:
                    moved = units[key] = _after_units(actions, states[-2], top, kind)
                states[-1] = moved
                continue
            if size:
                children = values[-size:]
                del states[-size:]
                del values[-size:]
            else:
                children = []
            values.append(reductions[rule](children))
            states.append(actions[states[-1]][origin])
    while True:  # the end of the text: reduce up to the end state
        action = actions[states[-1]].get("$END")
        if type(action) is not tuple:  # no action, or a shift of the end: Lark's error too
            raise Refused
        _reduce(actions, states, values, action, reductions)
        if states[-1] == machine.end:
            return values[-1]


def _after_units(actions: dict, below: int, top: int, kind: str) -> int:
    """The top state after every `?rule` reduction of one child that ``kind`` triggers in a
    row: each replaces the top by the goto of the state below, which they leave alone."""
    while True:
        action = actions[top].get(kind)
        if type(action) is not tuple or action[0] is not None:
            return top
        top = actions[below][action[2]]


def _reduce(actions: dict, states: list[int], values: list, action: tuple, reductions: Sequence[Reduction]) -> None:
    rule, size, origin = action
    if rule is None:  # a `?rule` with one child: Lark hands the child up unchanged
        states[-1] = actions[states[-2]][origin]
        return
    if size:
        children = values[-size:]
        del states[-size:]
        del values[-size:]
    else:
        children = []
    values.append(reductions[rule](children))
    states.append(actions[states[-1]][origin])
