"""Many groups' focus enumeration as batches of independent groups, one clasp solver per batch.

clasp's cost per model grows with the whole ground program: in one solver for every group, each
change of focus assigns (and undoes) every other group's atoms, so a request's cost per agent
grew with the number of agents (benchmarks/fss_scaling.py). The state is still grounded once:

1. ``base`` and ``lss`` are grounded (the least status sets are read off the grounder), then the
   request's other parts with ``one`` (an ``_active`` external per solved group) instead of
   ``focus``, written out by clingo's aspif backend;
2. that step's ground program is split into connected components (two statements are linked when
   they share an atom), so groups whose ground rules meet stay together, and components are
   packed into batches of about :data:`BATCH_STATEMENTS` statements;
3. each batch is loaded into a solver of its own where its groups' externals become a choice of
   exactly one of them or ``_focus(_nil)``: the focus part's models, restricted to the batch.

A model of the whole program that focuses group g is a model of g's component with g active and
of every other component with none active (components share no atom). So a batch's models stand
for models of the whole program exactly when every other batch has its ``_nil`` model; a batch
without one holds a component that no model can leave inactive (:func:`solve` keeps only that
batch's models when it is the only one, none when there are more). Anything the split does not
understand (a body atom that the step does not define, a shown fact, a statement kind other than
rules, projections, outputs and externals) falls back to solving each group in turn on the
request's own control (the ``one`` mode: the same models).
"""

from __future__ import annotations

import os
import tempfile
from contextlib import closing
from dataclasses import dataclass, field

import clingo
import numpy as np

from engine import limits
from engine.solver import NIL, Grounded, StatusAtom, _silent, focus_taker

# From this many groups on a request is split: below it one solver costs less than the split
# (benchmarks/fss_scaling.py, CPU, contended: at 128 drones 689-733 us per drone in one solver
# against 816-859 split; at 256 about even; at 512 1057-1120 against 897-914).
SPLIT_GROUPS = 256
# Ground statements per batch: small enough that clasp's cost per model stays that of a small
# program, large enough that a solver's fixed cost is spread over many models (fss_scaling.py).
BATCH_STATEMENTS = 3000

_SHOW_FOCUS = "_batches_show"  # a part that declares _focus/1 shown: the step then shows no other atoms


def worth_splitting(groups: int) -> bool:
    return groups >= SPLIT_GROUPS


@dataclass
class Split:
    """One step's ground program in aspif, cut into batches of whole components."""

    batches: list[list[str]] = field(default_factory=list)  # statements (aspif lines)
    groups: list[list[tuple[str, int]]] = field(default_factory=list)  # (group, its _active atom)
    next_atom: int = 1  # an atom number no statement uses


def solve(grounded: Grounded, parts: list[str], cap: int | None) -> bool:
    """:func:`engine.solver.solve_focus` of the parts (``focus`` left out), batch by batch."""
    control, budget = grounded.control, grounded.budget
    control.add(_SHOW_FOCUS, [], "#show _focus/1.")
    with tempfile.TemporaryDirectory(prefix="guardian-batches-", ignore_cleanup_errors=True) as folder:
        step = os.path.join(folder, "step.aspif")
        # replace: the step goes to the file only; the request's own solver never builds it (nor
        # does the rule counter registered before: limits.ground registers one for this step)
        control.register_backend(clingo.BackendType.Aspif, step, True)
        limits.ground(control, [(name, []) for name in [*parts, "one", _SHOW_FOCUS]], budget, grounded.context)
        # clingo writes a step's last statements out when the step ends, which solving does
        # (every external is false: one model or none, after the preprocessing a solve needs anyway)
        control.configuration.solve.models = 1
        with closing(limits.models(control, budget, "enumerating action sets")) as each:
            next(each, None)
        with open(step, encoding="utf-8") as handle:
            text = handle.read()
        bottom = set(grounded.bottom)
        actives = {atom: group for group, atom in active_atoms(control) if group not in bottom}
        split = split_step(text, actives, project=grounded.project)
        if split is None:  # the caller answers one group at a time (its fallback past the cap)
            return False
        return _solve_batches(grounded, split, folder, cap)


def active_atoms(control: clingo.Control) -> list[tuple[str, int]]:
    """(group, program atom) of every ``_active`` external of the step (the groups solved)."""
    return [(str(atom.symbol.arguments[0]), atom.literal)
            for atom in control.symbolic_atoms.by_signature("_active", 1)]


def _solve_batches(grounded: Grounded, split: Split, folder: str, cap: int | None) -> bool:
    project = grounded.project
    per_batch: list[dict[str, list[set[StatusAtom]]]] = []
    for k, (statements, groups) in enumerate(zip(split.batches, split.groups)):
        found: dict[str, list[set[StatusAtom]]] = {}
        take, within_cap = focus_taker(found, cap)
        path = os.path.join(folder, f"batch{k}.aspif")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(batch_program(statements, groups, split.next_atom, project=project))
        control = clingo.Control(["0", *(["--project=project"] if project else [])], logger=_silent)
        control.load_aspif([path])
        limits.each_model(control, grounded.budget, "enumerating action sets", take)
        per_batch.append(found)
        if not within_cap[0]:
            grounded.models.update(found)
            return False
    for found in consistent(per_batch):
        grounded.models.update({group: models for group, models in found.items() if group != NIL})
    return True


def consistent(per_batch: list[dict[str, list]]) -> list[dict[str, list]]:
    """The batches whose models are models of the whole program: all when every batch has its
    _nil model; else only the one batch without it (its focused group's component is the one no
    model can leave inactive), and none when two batches lack it."""
    without_nil = [found for found in per_batch if NIL not in found]
    if not without_nil:
        return per_batch
    return without_nil if len(without_nil) == 1 else []


def batch_program(statements: list[str], groups: list[tuple[str, int]], nil: int, *, project: bool) -> str:
    """A batch's aspif program: its statements, with its groups' externals replaced by a choice
    of exactly one of their atoms or a new atom ``nil``, shown as ``_focus(group)``."""
    choosable = [atom for _, atom in groups] + [nil]
    focus = [f"1 1 {len(choosable)} {' '.join(map(str, choosable))} 0 0",
             f"1 0 0 1 2 {len(choosable)} {' '.join(f'{a} 1' for a in choosable)}",  # at most one
             f"1 0 0 0 {len(choosable)} {' '.join(f'-{a}' for a in choosable)}"]  # at least one
    for group, atom in [*groups, (NIL, nil)]:
        name = f"_focus({group})"
        focus.append(f"4 {len(name.encode())} {name} 1 {atom}")
    if project:
        focus.append(f"3 {len(choosable)} {' '.join(map(str, choosable))}")
    return "\n".join(["asp 1 0 0", *statements, *focus, "0", ""])


def split_step(text: str, actives: dict[int, str], *, project: bool = False) -> Split | None:
    """The aspif statements of one step, cut into batches of connected components (None: a
    statement the split does not understand, a body atom the step does not define, or with
    ``project`` a projection the step declares). ``actives``: the choosable groups' externals.
    A request's step has tens of thousands of statements: they are read as one array of numbers
    (output statements, which carry names, one by one)."""
    lines = text.split("\n")
    numeric = [line for line in lines if line[:2] in ("1 ", "5 ", "3 ")]
    outputs = [line for line in lines if line[:2] == "4 "]
    if len(numeric) + len(outputs) + lines.count("0") + lines.count("") != len(lines):
        return None  # a statement kind the split does not read (minimize, heuristic, theory...)
    if project and any(line[:2] == "3 " for line in numeric):
        return None
    numeric = [line for line in numeric if line[:2] != "3 "]  # projections link nothing: dropped
    read = statement_atoms_of(numeric, outputs)
    if read is None:
        return None
    atoms, owner, defines = read
    size = int(atoms.max(initial=0)) + 1
    defined = np.zeros(size, dtype=bool)
    defined[atoms[defines]] = True
    if not defined[atoms[~defines]].all():
        return None  # an atom of an earlier step that is not a fact: the step is not self-contained
    first = np.full(len(numeric) + len(outputs), -1, dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]]) if len(owner) else owner
    first[owner[starts]] = atoms[starts]  # each statement's first atom (owners are in order)
    labels = components(first[owner], atoms, size)
    return _pack(numeric + outputs, np.where(first >= 0, labels[np.maximum(first, 0)], -1), actives, labels, size)


def statement_atoms_of(numeric: list[str], outputs: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(atom, statement index, whether the statement defines it) of every atom the statements
    mention: rules (head atoms define; a weight body's weights are no atoms), externals (their
    atom defines), then outputs (their condition), indexed after the numeric statements."""
    counts = np.fromiter((line.count(" ") + 1 for line in numeric), dtype=np.int64, count=len(numeric))
    flat = np.fromstring(" ".join(numeric), dtype=np.int64, sep=" ") if numeric else np.zeros(0, np.int64)
    if len(flat) != counts.sum():
        return None
    start = np.zeros(len(numeric), dtype=np.int64)
    np.cumsum(counts[:-1], out=start[1:])
    owner = np.repeat(np.arange(len(numeric)), counts)
    pos = np.arange(len(flat)) - start[owner]
    rule = flat[start] == 1
    last = len(flat) - 1
    heads = np.where(rule, flat[np.minimum(start + 2, last)], 0)  # number of head atoms
    weighted = np.where(rule, flat[np.minimum(start + 3 + heads, last)], 0) == 1
    h, w, r = heads[owner], weighted[owner], rule[owner]
    is_head = r & (pos >= 3) & (pos < 3 + h)
    in_body = r & np.where(w, (pos >= 6 + h) & ((pos - 6 - h) % 2 == 0), pos >= 5 + h)
    external = ~r & (pos == 1)
    mention = is_head | in_body | external
    out_atoms, out_owner = [], []
    for k, line in enumerate(outputs, start=len(numeric)):
        read = statement_atoms(line)
        if read is None:
            return None
        out_atoms.extend(int(a) for a in read[2])
        out_owner.extend([k] * len(read[2]))
    atoms = np.concatenate([np.abs(flat[mention]), np.array(out_atoms, dtype=np.int64)])
    owners = np.concatenate([owner[mention], np.array(out_owner, dtype=np.int64)])
    defines = np.concatenate([(is_head | external)[mention], np.zeros(len(out_atoms), dtype=bool)])
    return atoms, owners, defines


def components(u: np.ndarray, v: np.ndarray, size: int) -> np.ndarray:
    """A label per atom, equal for atoms connected by the edges (u, v): the least atom number
    of its component (minimum labels pushed along edges and to roots, then pointer jumping)."""
    labels = np.arange(size)
    while True:
        lu, lv = labels[u], labels[v]
        if (lu == lv).all():
            return labels
        low = np.minimum(lu, lv)
        for ends in (u, v, lu, lv):
            np.minimum.at(labels, ends, low)
        while True:
            jumped = labels[labels]
            if (jumped == labels).all():
                break
            labels = jumped


def statement_atoms(line: str) -> tuple[str, list[str], list[str]] | None:
    """(kind, atoms it defines, the other atoms it mentions) of one aspif statement, atoms as
    written; None for a statement the split does not understand. Kinds: 1 rule, 3 projection
    (atoms not read), 4 output, 5 external, 0 the end of a step (and an empty line)."""
    t = line.split(" ")
    kind = t[0]
    if kind == "1":  # rule: head type, head atoms, body type, body (weight body: bound, pairs)
        m = int(t[2])
        body = t[5 + m:] if t[3 + m] == "0" else t[6 + m::2]
        return kind, t[3:3 + m], [a[1:] if a[0] == "-" else a for a in body]
    if kind == "4":  # output: length (in bytes), name, condition literals
        if not line.isascii():
            return None  # a name's length counts bytes: leave such steps to the fallback
        size = t[1]
        condition = line[4 + len(size) + int(size):].split(" ")
        if condition[0] == "0":
            return None  # a shown fact: which batch's models would show it?
        return kind, [], [a[1:] if a[0] == "-" else a for a in condition[1:]]
    if kind == "5":
        return kind, [t[1]], []
    if kind in ("0", "", "3"):
        return "0" if kind == "" else kind, [], []
    return None


def _pack(statements: list[str], label_of: np.ndarray, actives: dict[int, str], labels: np.ndarray,
          size: int) -> Split:
    """Components in order of first appearance, packed into batches; statements linked to no
    group (and those with no atom) go to the first batch, where the _nil logic accounts for them.
    The choosable groups' externals are left out (each batch defines them by its focus choice)."""
    groups_of: dict[int, list[tuple[str, int]]] = {}
    for atom, group in sorted(actives.items(), key=lambda item: item[1]):
        groups_of.setdefault(int(labels[atom]), []).append((group, atom))
    components: dict[int, list[str]] = {}
    shared: list[str] = []
    for line, label in zip(statements, label_of.tolist()):
        if label < 0 or label not in groups_of:
            shared.append(line)
        else:
            components.setdefault(label, []).append(line)
    active = {f"5 {atom} " for atom in actives}
    split = Split(next_atom=size)
    batch, groups = [line for line in shared if line[:2] != "5 " or line[:line.rindex(" ") + 1] not in active], []
    for label in list(components) + [label for label in groups_of if label not in components]:
        lines = [line for line in components.get(label, []) if line[:2] != "5 " or line[:line.rindex(" ") + 1] not in active]
        if groups and len(batch) + len(lines) > BATCH_STATEMENTS:
            split.batches.append(batch)
            split.groups.append(groups)
            batch, groups = [], []
        batch.extend(lines)
        groups.extend(groups_of[label])
    split.batches.append(batch)
    split.groups.append(groups)
    return split
