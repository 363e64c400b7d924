"""clingo: ground a compiled program with a state once, then answer every group.

One grounding serves every agent. In ``focus`` mode a single enumeration answers all groups:
each model focuses on one group (groups are independent), and the model focused on ``_nil``
carries the least status sets. In ``one`` mode (limits, full status sets) each group is solved
in turn by switching on its ``_active`` external.

clingo's Python symbols are slow to inspect (microseconds per call), so shown atoms are decoded
once and cached: the universe of symbols is bounded (clingo interns them forever anyway).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import clingo

from engine.compiler import CONST_OP, JOINT, OP_CONST, Compiled, RuleInfo

StatusAtom = tuple[str, str]  # (op, action text)
NIL = "_nil"


@dataclass
class Grounded:
    """A ground control plus what the least-status-set part derived, per group."""

    control: clingo.Control
    groups: list[str]
    lss: dict[str, set[StatusAtom]] = field(default_factory=dict)
    bottom: dict[str, list[clingo.Symbol]] = field(default_factory=dict)
    fired: dict[str, list[clingo.Symbol]] = field(default_factory=dict)
    models: dict[str, list[set[StatusAtom]]] = field(default_factory=dict)


def _silent(code, message):  # noqa: ANN001 - clingo logger signature
    pass


def make_control(program: str, *, project: bool, models: int = 0) -> clingo.Control:
    args = [f"{models}"]
    if project:
        args.append("--project=project")
    control = clingo.Control(args, logger=_silent)
    control.add("base", [], program)
    return control


def program_text(meta: dict[str, str], compiled: Compiled, parts: list[str], extra: str) -> str:
    """The meta-encoding's and the compiled program's text of exactly these parts, plus facts."""
    chunks = []
    for name in ["base", *parts]:
        chunks.append(f"#program {name}.")
        chunks.append(meta.get(name, ""))
        chunks.extend(compiled.parts.get(name, []))
    chunks.append("#program base.")
    chunks.append(extra)
    return "\n".join(chunks)


def ground(meta: dict[str, str], compiled: Compiled, state_text: str, parts: Iterable[str],
           wanted: Iterable[str] = ()) -> Grounded:
    parts = list(parts)
    want = "".join(f"_want({agent})." for agent in wanted)
    program = program_text(meta, compiled, parts, state_text + "\n" + want)
    control = make_control(program, project=True)
    control.ground([(name, []) for name in ["base", *parts]])
    # Per-agent groups are read from the model focused on _nil (``show_lss``), where the
    # decoded symbols are cached: walking clingo's symbolic atoms from Python is slow.
    return Grounded(control, [JOINT] if compiled.joint else [])


# ---------------------------------------------------------------- enumeration


def solve_focus(grounded: Grounded) -> None:
    """Every group's models, and the least status sets, in one enumeration."""
    grounded.control.configuration.solve.models = 0
    with grounded.control.solve(yield_=True) as handle:
        for model in handle:
            _take(grounded, model.symbols(shown=True))


def solve_nil(grounded: Grounded) -> None:
    """The model with no group active: it carries the least status sets (``one`` mode)."""
    grounded.control.configuration.solve.models = 1
    with grounded.control.solve(yield_=True) as handle:
        for model in handle:
            _take(grounded, model.symbols(shown=True))
            break


def enumerate_group(grounded: Grounded, group: str, *, limit: int | None) -> tuple[list[set[StatusAtom]], bool]:
    """Models of one group (``one`` mode); ``complete`` is False when ``limit`` cut them short."""
    control = grounded.control
    external = clingo.Function("_active", [clingo.parse_term(group)])
    control.assign_external(external, True)
    models: list[set[StatusAtom]] = []
    complete = True
    try:
        control.configuration.solve.models = 0 if limit is None else limit + 1
        with control.solve(yield_=True) as handle:
            for model in handle:
                if limit is not None and len(models) == limit:
                    complete = False
                    break
                models.append(_status_atoms(model.symbols(shown=True)))
    finally:
        control.assign_external(external, False)
    return models, complete


def _take(grounded: Grounded, symbols: list[clingo.Symbol]) -> None:
    decoded = [_decode(s) for s in symbols]
    focus = next((d[1] for d in decoded if d[0] == "focus"), NIL)
    if focus != NIL:
        grounded.models.setdefault(focus, []).append({(d[1], d[3]) for d in decoded if d[0] == "status"})
        return
    groups = set(grounded.groups)
    for d in decoded:
        if d[0] == "grp":
            groups.add(d[1])
        elif d[0] == "lss":
            grounded.lss.setdefault(d[2], set()).add((d[1], d[3]))
        elif d[0] == "bot":
            grounded.bottom.setdefault(d[1], []).append(d[2])
        elif d[0] == "fire":
            grounded.fired.setdefault(d[1], []).append(d[2])
    grounded.groups = sorted(groups)


def _status_atoms(symbols: Iterable[clingo.Symbol]) -> set[StatusAtom]:
    return {(d[1], d[3]) for d in map(_decode, symbols) if d[0] == "status"}


_CACHE: dict[clingo.Symbol, tuple] = {}
_CACHE_LIMIT = 2_000_000


def _decode(symbol: clingo.Symbol) -> tuple:
    """Shown atom -> a plain tuple of strings (cached: inspecting a clingo symbol is slow, and
    one ``str`` call plus string slicing is the cheapest way in)."""
    hit = _CACHE.get(symbol)
    if hit is not None:
        return hit
    text = str(symbol)
    name, _, rest = text.partition("(")
    args = _split_args(rest[:-1]) if rest else []
    if name == "_focus":
        out: tuple = ("focus", args[0])
    elif name == "_grp":
        out = ("grp", args[0])
    elif name == "_do":
        out = ("status", "Do", args[0], args[1])
    elif name == "_st":
        out = ("status", CONST_OP[args[0]], args[1], args[2])
    elif name == "_lss":
        out = ("lss", CONST_OP[args[0]], args[1], args[2])
    elif name == "_lss_bot":
        out = ("bot", args[0], symbol.arguments[1])
    elif name in ("_fire", "_lss_fire"):
        out = ("fire", args[1], symbol)
    else:
        out = ("other", symbol)
    if len(_CACHE) >= _CACHE_LIMIT:
        _CACHE.clear()
    _CACHE[symbol] = out
    return out


def _split_args(text: str) -> list[str]:
    """Top-level comma split of clingo's text of an argument list (strings and nesting aware)."""
    if "(" not in text and '"' not in text:
        return text.split(",")
    out, depth, start, quoted, escaped = [], 0, 0, False, False
    for i, ch in enumerate(text):
        if quoted:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                quoted = False
        elif ch == '"':
            quoted = True
        elif ch == "(":
            depth += 1
        elif ch == ")":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(text[start:i])
            start = i + 1
    out.append(text[start:])
    return out


# ---------------------------------------------------------------- checking one status set


def check_model(meta: dict[str, str], compiled: Compiled, state_text: str, group: str,
                status_set: Iterable[StatusAtom]) -> list[clingo.Symbol]:
    """Ground the check part with the status set as facts and return the violation atoms."""
    facts = "".join(f"_in({OP_CONST[op]},{group},{action})." for op, action in status_set)
    program = program_text(meta, compiled, ["check"], "\n".join([state_text, f"_chk({group}). _want({group}).", facts]))
    control = make_control(program, project=False, models=1)
    control.ground([("base", []), ("check", [])])
    shown: list[clingo.Symbol] = []
    with control.solve(yield_=True) as handle:
        for model in handle:
            shown = list(model.symbols(shown=True))
            break
    return shown


def describe_binding(info: RuleInfo | None, values: clingo.Symbol) -> str:
    """``D=b1, E=r1`` for a rule's variables and the tuple of their values."""
    if info is None or not info.variables:
        return ""
    args = values.arguments if values.type == clingo.SymbolType.Function else [values]
    return ", ".join(f"{name}={value}" for name, value in zip(info.variables, args))
