"""clingo: ground a compiled program with a state once, then answer per group.

One grounding serves every agent: the least status sets are facts after grounding (the
``lss`` part is stratified), and each agent's feasible status sets are enumerated by switching
on its ``_active`` external, with projection onto its ``Do`` atoms for CASs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable

import clingo

from engine.compiler import CONST_OP, JOINT, OP_CONST, Compiled, RuleInfo

StatusAtom = tuple[str, str]  # (op, action text)


@dataclass
class Grounded:
    """A ground control plus what the least-status-set part derived, per group."""

    control: clingo.Control
    groups: list[str]
    lss: dict[str, set[StatusAtom]] = field(default_factory=dict)
    bottom: dict[str, list[clingo.Symbol]] = field(default_factory=dict)
    fired: dict[str, list[clingo.Symbol]] = field(default_factory=dict)


def _silent(code, message):  # noqa: ANN001 - clingo logger signature
    pass


def make_control(program: str, *, project: bool, models: int = 0) -> clingo.Control:
    args = [f"{models}"]
    if project:
        args.append("--project=project")
    control = clingo.Control(args, logger=_silent)
    control.add("base", [], program)
    return control


def ground(meta: str, compiled: Compiled, state_text: str, parts: Iterable[str], wanted: Iterable[str] = (),
           project: bool = True) -> Grounded:
    parts = list(parts)
    want = "".join(f"_want({agent})." for agent in wanted)
    program = "\n".join([meta, compiled.program(["base", *[p for p in parts if p in compiled.parts]]),
                         "#program base.", state_text, want])
    control = make_control(program, project=project)
    control.ground([(name, []) for name in ["base", *parts]])
    grounded = Grounded(control, _groups(control, compiled.joint))
    if "lss" in parts:
        _read_lss(grounded)
    return grounded


def _groups(control: clingo.Control, joint: bool) -> list[str]:
    if joint:
        return [JOINT]
    return sorted({str(a.symbol.arguments[0]) for a in control.symbolic_atoms.by_signature("_grp", 1)})


def _read_lss(grounded: Grounded) -> None:
    atoms = grounded.control.symbolic_atoms
    if not all(a.is_fact for a in atoms.by_signature("_lss", 3)):
        raise RuntimeError("the least-status-set part did not ground to facts")  # a compiler bug
    for group in grounded.groups:
        grounded.lss[group] = set()
    for atom in atoms.by_signature("_lss", 3):
        op, group, action = atom.symbol.arguments
        grounded.lss.setdefault(str(group), set()).add((CONST_OP[op.name], str(action)))
    for atom in atoms.by_signature("_lss_bot", 2):
        group, reason = atom.symbol.arguments
        grounded.bottom.setdefault(str(group), []).append(reason)
    for name in ("_fire", "_lss_fire"):
        for atom in atoms.by_signature(name, 5):
            grounded.fired.setdefault(str(atom.symbol.arguments[1]), []).append(atom.symbol)


def enumerate_group(grounded: Grounded, group: str, *, limit: int | None) -> tuple[list[set[StatusAtom]], bool]:
    """Models of one group's part (projected as the ground parts say); ``complete`` is False
    when ``limit`` stopped the enumeration early."""
    control = grounded.control
    external = clingo.Function("_active", [_symbol(group)])
    control.assign_external(external, True)
    models: list[set[StatusAtom]] = []
    complete = True
    try:
        control.configuration.solve.models = 0 if limit is None else limit + 1
        with control.solve(yield_=True) as handle:
            for model in handle:
                models.append(_status_atoms(model.symbols(shown=True)))
                if limit is not None and len(models) > limit:
                    complete = False
                    models.pop()
                    break
    finally:
        control.assign_external(external, False)
    return models, complete


def _status_atoms(symbols: Iterable[clingo.Symbol]) -> set[StatusAtom]:
    out = set()
    for symbol in symbols:
        if symbol.name == "_st":
            op, _, action = symbol.arguments
            out.add((CONST_OP[op.name], str(action)))
    return out


def _symbol(text: str) -> clingo.Symbol:
    return clingo.parse_term(text)


def check_model(meta: str, compiled: Compiled, state_text: str, group: str,
                status_set: Iterable[StatusAtom]) -> list[clingo.Symbol]:
    """Ground the check part with the status set as facts and return the violation atoms."""
    facts = "".join(f"_in({OP_CONST[op]},{group},{action})." for op, action in status_set)
    program = "\n".join([meta, compiled.program(["base", "check"]), "#program base.", state_text,
                         f"_chk({group}). _want({group}).", facts])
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
