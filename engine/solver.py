"""clingo: ground a compiled program with a state once, then answer every group.

One grounding serves every agent. A mapping state reaches clingo through its backend, not its
parser. The least status sets are facts after grounding (the lss part is stratified) and are
read off the grounder. In ``focus`` mode a single enumeration answers all groups: each model
focuses on one group (groups are independent); every model is fixed by its shown ``_do`` and
``_focus`` atoms, so no projective enumeration is needed; with many groups the enumeration runs
in batches of independent groups, one solver each (:mod:`engine.batches`). In ``one`` mode
(limits, full status sets) each group is solved in turn by switching on its ``_active`` external.

clingo's Python symbols are slow to inspect (microseconds per call), so shown atoms are decoded
once and cached: the universe of symbols is bounded (clingo interns them forever anyway). The
cache is keyed by clingo's 64-bit symbol handle where the Python API exposes it: wrapping every
shown atom of every model in a ``Symbol`` and hashing it through the C API cost more than the
search itself.
"""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Mapping

import clingo

try:  # clingo's cffi layer: used only to read symbols without wrapping each in a Python object
    from clingo._internal import _ffi, _lib
except ImportError:  # pragma: no cover - another clingo build; the public API still works
    _ffi = _lib = None

from engine import limits
from engine.compiler import CONST_OP, JOINT, OP_CONST, Compiled, RuleInfo
from engine.diagnostics import StateError
from engine.facts import State, mapping_rows, state_to_text
from engine.limits import Budget, Limits

StatusAtom = tuple[str, str]  # (op, action text)
NIL = "_nil"


@dataclass
class Grounded:
    """A ground control plus what the least-status-set part derived, per group."""

    control: clingo.Control
    groups: list[str]
    budget: Budget = field(default_factory=lambda: Budget(Limits()))
    lss: dict[str, set[StatusAtom]] = field(default_factory=dict)
    bottom: dict[str, list[clingo.Symbol]] = field(default_factory=dict)
    fired: dict[str, list[clingo.Symbol]] = field(default_factory=dict)
    models: dict[str, list[set[StatusAtom]]] = field(default_factory=dict)
    context: object = None  # the grounding context of later steps (see :func:`ground`)
    project: bool = True  # whether clasp enumerates projectively (see :func:`ground`)
    counter: object = None  # the rule counter of the first step (limits.ground), for later steps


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


def ground(meta: dict[str, str], compiled: Compiled, state: State | None, parts: Iterable[str],
           wanted: Iterable[str] = (), *, project: bool = True, extra: str = "",
           budget: Budget | None = None, now: Iterable[str] | None = None) -> Grounded:
    """Ground these parts with the state. ``project=False`` skips clasp's projective enumeration
    where every model is already fixed by its shown choice atoms (the cas part chooses only
    ``_do`` and ``_focus``; the rest is derived), which halves the search time. ``now``: ground
    only these of the parts (and base) for now; :func:`solve_focus` grounds the rest.

    A mapping state goes to clingo's backend as facts: parsing fact text costs clingo about
    3 us per fact, more than the rest of a small request. Grounding keeps the budget's time
    limit and ground-rule bound (default: :class:`engine.limits.Limits`)."""
    budget = budget or Budget(Limits())
    parts = list(parts)
    by_backend = _ffi is not None and isinstance(state, Mapping)
    want = "".join(f"_want({agent})." for agent in wanted)
    program = program_text(meta, compiled, parts,
                           ("" if by_backend else state_to_text(state)) + "\n" + want + extra)
    control = make_control(program, project=project)
    if by_backend:
        add_facts(control, state)
    context = _context(compiled)
    counter = limits.ground(control, [(name, []) for name in ["base", *(parts if now is None else now)]], budget,
                            context)
    return Grounded(control, [JOINT] if compiled.joint else [], budget, context=context, project=project,
                    counter=counter)


def _context(compiled: Compiled):
    """The grounding context of the program's exact comparisons (None when it has none)."""
    return compiled.context() if compiled.exact else None


def add_facts(control: clingo.Control, state: Mapping) -> None:
    """The facts of a mapping state, validated by :func:`engine.facts.mapping_rows`, added as
    ground facts through clingo's backend (the grounder uses them like parsed facts)."""
    symbol = _ffi.new("clingo_symbol_t*")
    atom = _ffi.new("clingo_atom_t*")
    create, add_atom, add_rule = (_lib.clingo_symbol_create_function, _lib.clingo_backend_add_atom,
                                  _lib.clingo_backend_rule)
    with control.backend() as backend:
        rep = backend._rep
        for predicate, rows in state.items():
            handles = _known_rows(predicate, rows)
            if handles is None:
                handles = _validated_rows(predicate, rows)
            name = predicate.encode()
            # One array for all arguments: cffi converts a list in C, item assignment in Python.
            args = _ffi.new("clingo_symbol_t[]", [h for row in handles for h in row] or 1)
            offset = 0
            for row in handles:
                ok = create(name, args + offset, len(row), True, symbol)
                ok = ok and add_atom(rep, symbol, atom) and add_rule(rep, False, atom, 1, _ffi.NULL, 0)
                _check(ok)
                offset += len(row)


# Symbol handles of state arguments met before, by Python value: an RL step hands the same drone
# names and small integers every time, so most rows need no conversion or check at all.
_STR_HANDLES: dict[str, int] = {}
_INT_HANDLES: dict[int, int] = {}
_SEEN_PREDICATES: set[str] = set()
_ROW_TYPES = (tuple, list)
_NO_HANDLE: dict = {}  # looking anything up here raises KeyError: leaves the fast path


def _known_rows(predicate: object, rows: object) -> list[list[int]] | None:
    """The rows' handles if every argument is an exact str or int seen before, else None."""
    if predicate not in _SEEN_PREDICATES or type(rows) is not list:
        return None
    sh, ih, no = _STR_HANDLES, _INT_HANDLES, _NO_HANDLE
    try:
        # exact types only: True == 1 would otherwise find the handle of 1
        return [[sh[x] if type(x) is str else ih[x] if type(x) is int else no[x] for x in row]
                if type(row) in _ROW_TYPES else no[row] for row in rows]
    except (KeyError, TypeError):
        return None


def _validated_rows(predicate: str, rows: object) -> list[list[int]]:
    """The rows' handles through :func:`engine.facts.mapping_rows` (which raises a StateError on
    anything that is not a term); remembers the exact str and int arguments for next time."""
    rows = list(rows) if isinstance(rows, (list, tuple)) else rows
    out = []
    for _, texts in mapping_rows({predicate: rows}):
        out = [[_handle(t) for t in row] for row in texts]
    if isinstance(rows, list) and len(_STR_HANDLES) + len(_INT_HANDLES) < 1_000_000:
        _SEEN_PREDICATES.add(predicate)
        for row, handles in zip(rows, out):
            for x, h in zip(row, handles):
                if type(x) is str:
                    _STR_HANDLES[x] = h
                elif type(x) is int:
                    _INT_HANDLES[x] = h
    return out


_HANDLES: dict[str, int] = {}


def _handle(text: str) -> int:
    """The symbol handle of a validated term text (cached: symbols are interned for good)."""
    got = _HANDLES.get(text)
    if got is None:
        try:
            got = clingo.parse_term(text)._rep
        except (RuntimeError, UnicodeDecodeError) as err:  # validated texts parse; a clingo that disagrees
            raise StateError(f"state: {text} is not a clingo term ({err})") from None
        if len(_HANDLES) < 1_000_000:
            _HANDLES[text] = got
    return got


# ---------------------------------------------------------------- enumeration


def read_lss(grounded: Grounded, *, sources: bool = False) -> None:
    """The groups, least status sets and ⊥ reasons (with ``sources``, the rule instances that
    fired), read off the grounder: the lss part is stratified, so grounding decides it and its
    atoms are facts. Showing them on a model instead would cost on every model of an
    enumeration, because clasp evaluates every show entry of the ground program per model."""
    _take_lss(grounded, [_decode(k) for k in lss_facts(grounded.control, sources=sources)])


def solve_focus(grounded: Grounded, cap: int | None = None, rest: list[str] | None = None) -> bool:
    """Every group's models in one enumeration (call :func:`read_lss` first). False when a
    group has more than ``cap`` models: the enumeration stopped there, its models are partial.

    ``rest``: the parts :func:`ground` left for later (its ``now``), ending with ``focus``. With
    many groups they are grounded with ``one`` instead and solved in batches of independent
    groups, each batch in a solver of its own (:mod:`engine.batches`): clasp's cost per model
    grows with the whole ground program, so one solver for every group made each agent's answer
    cost more the more agents there were."""
    from engine import batches  # it builds on this module

    if rest is not None:
        if batches.worth_splitting(len(grounded.groups)):
            return batches.solve(grounded, [p for p in rest if p != "focus"], cap)
        limits.ground(grounded.control, [(name, []) for name in rest], grounded.budget, grounded.context,
                      counter=grounded.counter)
    grounded.control.configuration.solve.models = 0
    take, within_cap = focus_taker(grounded.models, cap)
    limits.each_model(grounded.control, grounded.budget, "enumerating action sets", take)
    grounded.models.pop(NIL, None)
    return within_cap[0]


def focus_taker(found: dict[str, list[set[StatusAtom]]], cap: int | None):
    """(take, within_cap): ``take`` files a focus model's status atoms under its group (a model
    focused on no group: under NIL) and returns False (stop) once a group has more than ``cap``;
    ``within_cap[0]`` says whether none had."""
    read = ShownReader()
    within_cap = [True]

    def take(model: clingo.Model) -> bool:
        focus, atoms = _focus_of(read(model))
        found.setdefault(focus, []).append(atoms)
        if focus != NIL and cap is not None and len(found[focus]) > cap:
            within_cap[0] = False
        return within_cap[0]

    return take, within_cap


def enumerate_group(grounded: Grounded, group: str, *, limit: int | None) -> tuple[list[set[StatusAtom]], bool]:
    """Models of one group (``one`` mode); ``complete`` is False when ``limit`` cut them short."""
    control = grounded.control
    external = clingo.Function("_active", [clingo.parse_term(group)])
    control.assign_external(external, True)
    models: list[set[StatusAtom]] = []
    complete = True
    try:
        control.configuration.solve.models = 0 if limit is None else limit + 1
        with closing(limits.models(control, grounded.budget, f"enumerating the answers of {group}")) as each:
            for model in each:
                if limit is not None and len(models) == limit:
                    complete = False
                    break
                models.append(_status_atoms(shown(model)))
    finally:
        control.assign_external(external, False)
    return models, complete


def _focus_of(keys: list) -> tuple[str, set[StatusAtom]]:
    decoded = [_decode(k) for k in keys]
    focus = next((d[1] for d in decoded if d[0] == "focus"), NIL)
    return focus, {(d[1], d[3]) for d in decoded if d[0] == "status"}


def _take_lss(grounded: Grounded, decoded: list[tuple]) -> None:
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


def _status_atoms(keys: Iterable) -> set[StatusAtom]:
    return {(d[1], d[3]) for d in map(_decode, keys) if d[0] == "status"}


def shown(model: clingo.Model) -> list:
    """The model's shown atoms as cache keys for :func:`_decode`: clingo's integer symbol
    handles, read through the C API where the wrapper exposes it, else Symbols."""
    if _ffi is None:
        return list(model.symbols(shown=True))
    size = _ffi.new("size_t*")
    _check(_lib.clingo_model_symbols_size(model._rep, _lib.clingo_show_type_shown, size))
    handles = _ffi.new("clingo_symbol_t[]", size[0])
    _check(_lib.clingo_model_symbols(model._rep, _lib.clingo_show_type_shown, handles, size[0]))
    return _ffi.unpack(handles, size[0])


class ShownReader:
    """:func:`shown` for the models of one enumeration, into one reused array. clingo evaluates
    the whole output table (every shown atom of the ground program) to count a model's shown atoms
    and again to copy them, so with many agents asking for the count first doubled the cost per
    model. The array is filled with a symbol no program shows; the atoms copied in end where the
    filler starts. An array too small for a model is grown through the count."""

    def __init__(self) -> None:
        self._end = clingo.Function("_shown_end")._rep if _ffi is not None else None
        self._capacity = 0
        self._handles = None

    def __call__(self, model: clingo.Model) -> list:
        if _ffi is None:
            return shown(model)
        # clingo may fill all but the last slot: a filler always follows the atoms
        if self._capacity and _lib.clingo_model_symbols(model._rep, _lib.clingo_show_type_shown,
                                                        self._handles, self._capacity - 1):
            out = _ffi.unpack(self._handles, self._capacity)
            count = out.index(self._end)
            self._handles[0:count] = [self._end] * count
            return out[:count]
        keys = shown(model)
        self._capacity = 2 * len(keys) + 8  # room to spare for the next models
        self._handles = _ffi.new("clingo_symbol_t[]", [self._end] * self._capacity)
        return keys


LSS_SIGNATURES = (("_grp", 1), ("_lss", 3), ("_lss_bot", 2), ("_why", 1))
SOURCE_SIGNATURES = (("_fire", 5), ("_lss_fire", 5))


def lss_facts(control: clingo.Control, *, sources: bool = False) -> list:
    """Cache keys of the ground facts behind the least status sets (and, with ``sources``, of
    the rule instances that fired). Raises if one of them is not a fact, which would mean the
    compiled program's lss part is not stratified."""
    # With every fired instance read, the _why subset (instances behind a ⊥) would repeat them.
    signatures = LSS_SIGNATURES[:-1] + SOURCE_SIGNATURES if sources else LSS_SIGNATURES
    return _fact_keys(control, signatures, "least-status-set")


def cas_candidates(control: clingo.Control) -> Iterator[tuple[str, str]]:
    """(group, candidate key) of every candidate the cand part found to be a CAS: its _cand
    atoms less its _cbad atoms (facts, since the part is stratified)."""
    bad = {_decode(key)[1:] for key in _fact_keys(control, [("_cbad", 2)], "candidate")}
    pairs = (_decode(key)[1:] for key in _fact_keys(control, [("_cand", 2)], "candidate"))
    return (pair for pair in pairs if pair not in bad)


def _fact_keys(control: clingo.Control, signatures: Iterable[tuple[str, int]], what: str) -> list:
    """Cache keys of the atoms of these signatures, which a stratified part makes facts; raises
    if grounding left one undecided (the part would not be stratified)."""
    keys, undecided = [], []
    for name, arity in signatures:
        if _ffi is not None:
            _fact_keys_c(control, name, arity, keys, undecided)
            continue
        for key, fact in _atoms_of(control, name, arity):
            (keys if fact else undecided).append(key)
    if undecided:
        raise RuntimeError(f"internal error: grounding left {len(undecided)} {what} atoms "
                           f"undecided, e.g. {_symbol(undecided[0])}")
    return keys


def _fact_keys_c(control: clingo.Control, name: str, arity: int, keys: list, undecided: list) -> None:
    """``_atoms_of`` in one loop with clingo's calls bound once (an RL step reads ~300 atoms)."""
    rep, iterator, flag, symbol = atom_iterator(control, name, arity)
    valid, get_symbol, is_fact, advance = (_lib.clingo_symbolic_atoms_is_valid, _lib.clingo_symbolic_atoms_symbol,
                                           _lib.clingo_symbolic_atoms_is_fact, _lib.clingo_symbolic_atoms_next)
    while True:
        if not valid(rep, iterator[0], flag):
            _check(False)
        if not flag[0]:
            return
        at = iterator[0]
        if not (get_symbol(rep, at, symbol) and is_fact(rep, at, flag)):
            _check(False)
        (keys if flag[0] else undecided).append(symbol[0])
        if not advance(rep, at, iterator):
            _check(False)


def groups_of(control: clingo.Control) -> list[str]:
    """The groups of a ground program (its _grp facts), sorted."""
    return sorted(_decode(key)[1] for key, _ in _atoms_of(control, "_grp", 1))


def _atoms_of(control: clingo.Control, name: str, arity: int) -> Iterator[tuple[object, bool]]:
    """(key, is_fact) of every symbolic atom name/arity, through clingo's C API where the
    wrapper exposes it: the wrapper builds two objects and makes four calls per atom."""
    if _ffi is None:
        for atom in control.symbolic_atoms.by_signature(name, arity):
            yield atom.symbol, atom.is_fact
        return
    rep, iterator, flag, symbol = atom_iterator(control, name, arity)
    while _check(_lib.clingo_symbolic_atoms_is_valid(rep, iterator[0], flag)) and flag[0]:
        _check(_lib.clingo_symbolic_atoms_symbol(rep, iterator[0], symbol))
        key = symbol[0]
        _check(_lib.clingo_symbolic_atoms_is_fact(rep, iterator[0], flag))
        yield key, bool(flag[0])
        _check(_lib.clingo_symbolic_atoms_next(rep, iterator[0], iterator))


def atom_iterator(control: clingo.Control, name: str, arity: int) -> tuple[Any, Any, Any, Any]:
    """clingo's C iterator over the symbolic atoms ``name/arity`` (needs ``_ffi``): the atoms'
    handle, the iterator cell (at the first atom), and a bool and a symbol cell for the loop's
    reads, so that each loop binds clingo's calls once and builds no wrapper object per atom."""
    rep = control.symbolic_atoms._rep
    signature = _ffi.new("clingo_signature_t*")
    iterator = _ffi.new("clingo_symbolic_atom_iterator_t*")
    _check(_lib.clingo_signature_create(name.encode(), arity, True, signature))
    _check(_lib.clingo_symbolic_atoms_begin(rep, signature, iterator))
    return rep, iterator, _ffi.new("bool*"), _ffi.new("clingo_symbol_t*")


def _check(ok: bool) -> bool:
    if not ok:
        raise RuntimeError(f"clingo: {_ffi.string(_lib.clingo_error_message()).decode()}")
    return True


def _key(symbol: clingo.Symbol) -> object:
    return symbol if _ffi is None else symbol._rep


def _symbol(key: object) -> clingo.Symbol:
    return key if isinstance(key, clingo.Symbol) else clingo.Symbol(key)


_CACHE: dict[object, tuple] = {}
_CACHE_LIMIT = 2_000_000


def _decode(key: int | clingo.Symbol) -> tuple:
    """Shown atom (a symbol handle or Symbol) -> a plain tuple of strings (cached: inspecting a
    clingo symbol is slow, and one ``str`` call plus string slicing is the cheapest way in)."""
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    symbol = _symbol(key)
    text = str(symbol)
    name, _, rest = text.partition("(")
    args = _split_args(rest[:-1]) if rest else []
    if name == "_focus":
        out: tuple = ("focus", args[0])
    elif name == "_grp":
        out = ("grp", args[0])
    elif name in ("_cand", "_cbad"):
        out = (name, args[0], args[1])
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
    elif name == "_why":  # a fact _why(X): decoded as the instance X behind the ⊥
        out = _decode(_key(symbol.arguments[0]))
    else:
        out = ("other", symbol)
    if len(_CACHE) >= _CACHE_LIMIT:
        _CACHE.clear()
    _CACHE[key] = out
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
                status_set: Iterable[StatusAtom], budget: Budget | None = None) -> list[clingo.Symbol]:
    """Ground the check part with the status set as facts and return the violation atoms."""
    budget = budget or Budget(Limits())
    facts = "".join(f"_in({OP_CONST[op]},{group},{action})." for op, action in status_set)
    program = program_text(meta, compiled, ["check"], "\n".join([state_text, f"_chk({group}). _want({group}).", facts]))
    control = make_control(program, project=False, models=1)
    limits.ground(control, [("base", []), ("check", [])], budget, _context(compiled))
    return first_model(control, budget, "checking the status set")


CHECK_SIGNATURES = (("_viol", 3), ("_viol6", 5), ("_viol7", 3), ("_viol8", 3), ("_chk_need", 5))


def check_in_place(grounded: Grounded, meta: dict[str, str], compiled: Compiled,
                   status_sets: Mapping[str, Iterable[StatusAtom]]) -> dict[str, list[clingo.Symbol]] | None:
    """:func:`check_model` of every group at once, on the control that answered the request: the
    check part and the status sets are grounded as one more step of that control, so the state is
    not grounded again (one fresh check per infeasible group made a request quadratic in the
    number of agents). Groups are independent in the check part (every atom carries its group).
    The check part is stratified, so its atoms are facts after grounding and are read off the
    grounder; None (check each group afresh) if one is not. Call it only when no more models of
    the control are wanted: the step adds the check part's show statements."""
    if not status_sets:
        return {}
    facts = "".join(f"_chk({group}).{''.join(f'_in({OP_CONST[op]},{group},{action}).' for op, action in atoms)}"
                    for group, atoms in status_sets.items())
    step = "_check_step"  # a name no compiled part or rule file uses (reserved prefix)
    grounded.control.add(step, [], "\n".join([meta.get("check", ""), *compiled.parts.get("check", []), facts]))
    budget, before = grounded.budget, grounded.budget.ground_rules
    limits.ground(grounded.control, [(step, [])], budget, _context(compiled))
    if budget.limits.max_ground_rules is not None:
        # The request's own counter is still registered on the control and counted this step's
        # rules too, besides the step's counter: count them once.
        budget.ground_rules -= (budget.ground_rules - before) // 2
    found: dict[str, list[clingo.Symbol]] = {group: [] for group in status_sets}
    for name, arity in CHECK_SIGNATURES:
        for key, fact in _atoms_of(grounded.control, name, arity):
            if not fact:
                return None
            symbol = _symbol(key)
            found.setdefault(str(symbol.arguments[1]), []).append(symbol)
    return found


def first_model(control: clingo.Control, budget: Budget, doing: str) -> list[clingo.Symbol]:
    """The shown atoms of the first model (none: no model)."""
    with closing(limits.models(control, budget, doing)) as each:
        for model in each:
            return list(model.symbols(shown=True))
    return []


def describe_binding(info: RuleInfo | None, values: clingo.Symbol) -> str:
    """``D=b1, E=r1`` for a rule's variables and the tuple of their values."""
    if info is None or not info.variables:
        return ""
    args = values.arguments if values.type == clingo.SymbolType.Function else [values]
    return ", ".join(f"{name}={value}" for name, value in zip(info.variables, args))
