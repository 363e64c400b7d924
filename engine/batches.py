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
from engine.solver import NIL, Grounded, StatusAtom, _check, _ffi, _lib, _silent, atom_iterator, focus_taker

# From this many groups on a request is split: below it one solver costs less than the split
# (benchmarks/fss_scaling.py's states, CPU, contended, the two alternating in one process: at 64
# drones 630-661 us per drone in one solver against 669-705 split; at 128 617-621 against
# 587-614; at 256 702-731 against 597-620). It was 256 while the split read the step in Python
# and the batches ran clasp's default heuristic (then 128 drones cost 689-733 against 816-859).
SPLIT_GROUPS = 128
# Ground statements per batch: small enough that clasp's cost per model stays that of a small
# program, large enough that a solver's fixed cost is spread over many models (fss_scaling.py).
BATCH_STATEMENTS = 3000

# clasp options of a batch's solver. A batch is many small independent components, and every
# model of it is enumerated: "None" (the first free atom) costs less per decision than clasp's
# default heuristic and changes no model, only their order (answers are sorted); "trans-ext=no"
# keeps the focus choice and its at-most-one weight rule native instead of translated. Batch
# solving at 512 drones: 105-109 -> 81-83 us per drone (fss_scaling.py, CPU, contended).
BATCH_SOLVER_OPTIONS = ("--heuristic=None", "--trans-ext=no")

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
    """(group, program atom) of every ``_active`` external of the step (the groups solved).
    Through clingo's C API where the wrapper exposes it: the wrapper builds a SymbolicAtom, a
    Symbol and its argument list per atom, 10 us per group at 512 groups (fss_scaling.py)."""
    if _ffi is None:
        return [(str(atom.symbol.arguments[0]), atom.literal)
                for atom in control.symbolic_atoms.by_signature("_active", 1)]
    rep, iterator, flag, symbol = atom_iterator(control, "_active", 1)
    literal = _ffi.new("clingo_literal_t*")
    valid, get_symbol, get_literal, advance = (_lib.clingo_symbolic_atoms_is_valid, _lib.clingo_symbolic_atoms_symbol,
                                               _lib.clingo_symbolic_atoms_literal, _lib.clingo_symbolic_atoms_next)
    out = []
    while _check(valid(rep, iterator[0], flag)) and flag[0]:
        at = iterator[0]
        _check(get_symbol(rep, at, symbol) and get_literal(rep, at, literal))
        out.append((_group_of_active(symbol[0]), literal[0]))
        _check(advance(rep, at, iterator))
    return out


_GROUPS: dict[int, str] = {}  # _active(G)'s symbol handle -> G's text (symbols are interned for good)


def _group_of_active(handle: int) -> str:
    group = _GROUPS.get(handle)
    if group is None:
        group = str(clingo.Symbol(handle))[len("_active("):-1]
        if len(_GROUPS) < 1_000_000:
            _GROUPS[handle] = group
    return group


def _solve_batches(grounded: Grounded, split: Split, folder: str, cap: int | None) -> bool:
    project = grounded.project
    per_batch: list[dict[str, list[set[StatusAtom]]]] = []
    for k, (statements, groups) in enumerate(zip(split.batches, split.groups)):
        found: dict[str, list[set[StatusAtom]]] = {}
        take, within_cap = focus_taker(found, cap)
        path = os.path.join(folder, f"batch{k}.aspif")
        with open(path, "w", encoding="utf-8") as handle:
            handle.write(batch_program(statements, groups, split.next_atom, project=project))
        control = clingo.Control(["0", *(["--project=project"] if project else []), *BATCH_SOLVER_OPTIONS],
                                 logger=_silent)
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
    A request's step has tens of thousands of statements: they are read as arrays of bytes and
    numbers, with no Python work per statement (:func:`read_step`)."""
    step = read_step(text)
    if step is None:
        return None
    if project and (step.kinds == 3).any():
        return None
    step = step.without(step.kinds == 3)  # projections link nothing: dropped
    atoms, owner, defines = statement_atoms_of(step.values, step)
    size = max(int(atoms.max(initial=0)), max(actives, default=0)) + 1
    defined = np.zeros(size, dtype=bool)
    defined[atoms[defines]] = True
    if not defined[atoms[~defines]].all():
        return None  # an atom of an earlier step that is not a fact: the step is not self-contained
    first = np.full(len(step.kinds), -1, dtype=np.int64)
    starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]]) if len(owner) else owner
    first[owner[starts]] = atoms[starts]  # each statement's first atom (owners are in order)
    labels = components(first[owner], atoms, size)
    label_of = np.where(first >= 0, labels[np.maximum(first, 0)], -1)
    return _pack(step, label_of, actives, labels, size)


@dataclass
class Step:
    """One step's statements (in the order written, projections included, the step's end left
    out) as arrays: ``kinds`` (1 rule, 3 projection, 4 output, 5 external); the numbers of each
    statement, ``values[start:start + count]``: the whole statement but for an output, whose
    numbers are its condition (its length, literals); ``line``: its line in ``lines``."""

    lines: list[str]
    kinds: np.ndarray
    values: np.ndarray
    start: np.ndarray
    count: np.ndarray
    line: np.ndarray

    def without(self, drop: np.ndarray) -> Step:
        keep = ~drop
        return Step(self.lines, self.kinds[keep], self.values, self.start[keep], self.count[keep], self.line[keep])


_KINDS = np.frombuffer(b"1345", dtype=np.uint8)
_SPACE, _NEWLINE, _ZERO = ord(" "), ord("\n"), ord("0")


def read_step(text: str) -> Step | None:
    """The statements of an aspif step (None: a statement kind the split does not read, such as
    minimize, heuristic or theory statements; a name that is not ASCII, since aspif counts a
    name's length in bytes; a shown fact, which no batch's models would show; or a malformed
    number). Lines are found, and numbers read, on the text's bytes as arrays."""
    if not text.isascii():
        return None
    raw = text if text.endswith("\n") else text + "\n"
    buf = np.frombuffer(raw.encode() + b"\0\0", dtype=np.uint8)  # two bytes more: a line's 2nd byte
    ends = np.flatnonzero(buf == _NEWLINE)
    begins = np.r_[0, ends[:-1] + 1]
    length = ends - begins
    head, second = buf[begins], buf[begins + 1]
    statement = (length >= 3) & np.isin(head, _KINDS) & (second == _SPACE)
    step_end = ((length == 1) & (head == _ZERO)) | (length == 0)
    if not (statement | step_end).all():
        return None
    line = np.flatnonzero(statement)
    kinds, begin, end = (head[line] - _ZERO).astype(np.int64), begins[line], ends[line]
    output = kinds == 4
    condition = _output_conditions(buf, begin[output], end[output])
    if condition is None:
        return None
    begin = begin.copy()
    begin[output] = condition
    # the numeric parts read as one array: the rest (outputs' names, the step's end) blanked
    numeric = buf[:-2].copy()
    blank = np.r_[begins[step_end & (length == 1)], _ranges(begins[line[output]], condition)]
    numeric[blank] = _SPACE
    numeric[numeric == _NEWLINE] = _SPACE
    try:
        values = np.fromstring(numeric.tobytes(), dtype=np.int64, sep=" ") if len(line) else np.zeros(0, np.int64)
    except ValueError:
        return None
    spaces = np.flatnonzero(buf == _SPACE)
    count = np.searchsorted(spaces, end) - np.searchsorted(spaces, begin) + 1
    if len(values) != count.sum():
        return None
    start = np.zeros(len(count), dtype=np.int64)
    np.cumsum(count[:-1], out=start[1:])
    if (values[start[output]] == 0).any():
        return None  # a shown fact: which batch's models would show it?
    return Step(raw.split("\n"), kinds, values, start, count, line)


def _ranges(begin: np.ndarray, end: np.ndarray) -> np.ndarray:
    """The positions begin[k] <= p < end[k] of every range, as one array."""
    length = end - begin
    offset = np.zeros(len(length), dtype=np.int64)
    np.cumsum(length[:-1], out=offset[1:])
    return np.arange(int(length.sum())) + np.repeat(begin - offset, length)


def _output_conditions(buf: np.ndarray, begin: np.ndarray, end: np.ndarray) -> np.ndarray | None:
    """Where each output statement's condition begins: ``4 <name's length> <name> <condition>``
    (a name may hold spaces, so its length is read, digit by digit for all lines at once)."""
    spaces = np.flatnonzero(buf == _SPACE)
    field = begin + 2
    after = spaces[np.minimum(np.searchsorted(spaces, field), len(spaces) - 1)] if len(spaces) else field
    digits = after - field
    if len(begin) and ((digits < 1) | (digits > 9) | (after >= end)).any():
        return None
    size = np.zeros(len(begin), dtype=np.int64)
    for k in range(int(digits.max(initial=0))):
        digit = buf[np.minimum(field + k, len(buf) - 1)].astype(np.int64) - _ZERO
        here = k < digits
        if ((digit < 0) | (digit > 9))[here].any():
            return None
        size = np.where(here, 10 * size + digit, size)
    condition = after + size + 2
    if len(begin) and ((condition >= end) | (buf[np.minimum(condition - 1, len(buf) - 1)] != _SPACE)).any():
        return None
    return condition


def statement_atoms_of(values: np.ndarray, step: Step) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(atom, statement index, whether the statement defines it) of every atom the statements
    mention, in statement order: rules (head atoms define; a weight body's weights are no atoms),
    externals (their atom defines) and outputs (their condition's atoms)."""
    start, count, kinds = step.start, step.count, step.kinds
    owner = np.repeat(np.arange(len(count)), count)
    first = np.zeros(len(count), dtype=np.int64)  # each statement's first number among these
    np.cumsum(count[:-1], out=first[1:])
    pos = np.arange(len(owner)) - first[owner]  # a number's place in its statement
    last = max(len(values) - 1, 0)
    rule = kinds == 1
    heads = np.where(rule, values[np.minimum(start + 2, last)], 0)  # number of head atoms
    weighted = np.where(rule, values[np.minimum(start + 3 + heads, last)], 0) == 1
    h, w, r, k = heads[owner], weighted[owner], rule[owner], kinds[owner]
    is_head = r & (pos >= 3) & (pos < 3 + h)
    in_body = r & np.where(w, (pos >= 6 + h) & ((pos - 6 - h) % 2 == 0), pos >= 5 + h)
    external = (k == 5) & (pos == 1)
    condition = (k == 4) & (pos >= 1)
    mention = is_head | in_body | external | condition
    return np.abs(values[start[owner] + pos][mention]), owner[mention], (is_head | external)[mention]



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


def _pack(step: Step, label_of: np.ndarray, actives: dict[int, str], labels: np.ndarray, size: int) -> Split:
    """Components in order of first appearance, packed into batches; statements linked to no
    group (and those with no atom) go to the first batch, where the _nil logic accounts for them.
    The choosable groups' externals are left out (each batch defines them by its focus choice)."""
    groups_of: dict[int, list[tuple[str, int]]] = {}
    for atom, group in sorted(actives.items(), key=lambda item: item[1]):
        groups_of.setdefault(int(labels[atom]), []).append((group, atom))
    has_group = np.zeros(size, dtype=bool)
    has_group[list(groups_of)] = True
    grouped = (label_of >= 0) & has_group[np.maximum(label_of, 0)]
    seen, first_seen = np.unique(label_of[grouped], return_index=True)
    order = [int(label) for label in seen[np.argsort(first_seen)]]  # by first appearance
    with_statements = set(order)
    order += [label for label in groups_of if label not in with_statements]  # components of no statement
    rank = np.full(size, -1, dtype=np.int64)
    rank[order] = np.arange(len(order))
    component = np.where(grouped, rank[np.maximum(label_of, 0)], -1)  # -1: shared
    is_active = np.zeros(size, dtype=bool)
    is_active[list(actives)] = True
    atom = step.values[np.minimum(step.start + 1, max(len(step.values) - 1, 0))]
    keep = ~((step.kinds == 5) & is_active[np.clip(atom, 0, size - 1)])
    sizes = np.bincount(component[keep] + 1, minlength=len(order) + 1)  # [0]: shared
    batch_of = np.zeros(len(order) + 1, dtype=np.int64)  # per component (+1), its batch
    split, batch, filled, groups = Split(next_atom=size), 0, int(sizes[0]), []
    for k, label in enumerate(order):
        if groups and filled + sizes[k + 1] > BATCH_STATEMENTS:
            split.groups.append(groups)
            batch, filled, groups = batch + 1, 0, []
        batch_of[k + 1] = batch
        filled += int(sizes[k + 1])
        groups.extend(groups_of[label])
    split.groups.append(groups)
    index = np.flatnonzero(keep)
    in_batch = batch_of[component[index] + 1]
    index = index[np.lexsort((index, component[index], in_batch))]  # batch, component, order written
    bounds = np.r_[0, np.cumsum(np.bincount(in_batch, minlength=batch + 1))]
    lines = step.lines
    written = [lines[k] for k in step.line[index].tolist()]
    split.batches = [written[bounds[b]:bounds[b + 1]] for b in range(batch + 1)]
    return split
