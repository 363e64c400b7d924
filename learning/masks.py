"""Action catalogue and norm-derived action masks (the adapter between world and engine).

**Catalogue.**  Every drone has the same fixed, ordered catalogue of concurrent action sets
(CASs), so that a learner sees one ``Discrete(n)`` space:

=================  ==============================================================
index              CAS
=================  ==============================================================
0                  no-op (the empty CAS, or ``{noop(D)}``)
1 .. 4             ``move_to(D, up|down|left|right)``
5 .. 5+K-1         ``fire_at_drone(D, E_k)``: the k-th alive drone in fire range,
                   nearest first, ties by drone index (``K`` = cells in fire range - 1)
then K_c entries   ``fire_at_cctv(D, C_k)``: the k-th alive CCTV in fire range
last               ``fire_at_cell(D, I, J)``: the drone's own cell
=================  ==============================================================

**Masks.**  Without norms, entry ``i`` is 1 iff the CAS is physically possible (C.1.5).  With
a rule set, entry ``i`` is 1 iff the CAS is the Do-projection of some feasible status set of
the drone (Definition 4.1, computed by the engine in ``cas`` mode, one grounding for all
BLUE drones), and physically possible.  ``execute_assigned_action(...)`` atoms are ignored
when a CAS is matched to a catalogue entry; CASs with several world actions are not in the
single-action catalogue and are ignored.  A drone with no feasible status set (or none
that is in the catalogue) gets the mask ``[1, 0, ..., 0]``: it does a no-op (section
5.3.3) and the event is counted as an *empty mask*.

**Mask paths.**  ``mask_path="clingo"`` asks the engine every step; ``"fast"`` evaluates the
rule file with numpy (the engine's vectorised backend, ``Program.vectorised()``) for rule sets in the stratified fragment with
no status atoms in rule bodies; ``"auto"`` (default) takes the fast path when it applies.

**HQ suggestions** (Algorithms 11-12, norm 3).  For a drone whose link is up, the suggested
entry is passed to the engine as ``assigned_action(D, A)``; the drone's mask narrows to the
catalogue CASs that contain ``A`` and are feasible under that program.  If there is none, the
suggestion is *rejected* (counted) and the drone keeps its own mask.  A drone whose link is
down ignores the HQ.  The HQ can therefore never widen a mask.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .facts import Facts, action_term, same_state, state_facts, state_key, state_token
from .world import BLUE, CCTV, DIR_DELTA, DIRECTIONS, NOOP, Action, Drone, World, distance

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_NORMS = "norms/guardian.norms"
HQ_ACTION = "execute_assigned_action"  # the action the HQ's order adds (norm dr3)
NOOP_ACTION = "noop"  # the action of catalogue entry 0 (facts.action_term)


def cells_in_range(radius: int, metric: str) -> int:
    """Number of cells within ``radius`` of a cell (the cell itself included)."""
    r = np.arange(-radius, radius + 1)
    off = np.stack(np.meshgrid(r, r, indexing="ij"), -1).reshape(-1, 2)
    return int((distance(off, np.zeros(2), metric) <= radius).sum())


_FIXED_ENTRIES: tuple[Action, ...] = (NOOP, *(Action("move", x) for x in DIRECTIONS))
# row and column deltas of the moves, in DIRECTIONS (= catalogue) order
_MOVE_DI = np.array([DIR_DELTA[x][0] for x in DIRECTIONS], dtype=np.int64)
_MOVE_DJ = np.array([DIR_DELTA[x][1] for x in DIRECTIONS], dtype=np.int64)
_FIRE_CELL = Action("fire_cell")


class Catalogue:
    """The fixed action catalogue of one team's drones."""

    def __init__(self, fire_range: int, n_cctv: int, metric: str, n_drones: int,
                 per_cell: int = 1) -> None:
        cells = cells_in_range(fire_range, metric)
        self.k_drones = max(0, min(cells * per_cell - 1, n_drones - 1))
        self.k_cctv = max(0, min(cells, n_cctv))
        self.names: list[str] = ["noop"] + [f"move_{d}" for d in DIRECTIONS]
        self.names += [f"fire_drone_{k}" for k in range(self.k_drones)]
        self.names += [f"fire_cctv_{k}" for k in range(self.k_cctv)]
        self.names.append("fire_cell")
        self.fire_drone0 = 1 + len(DIRECTIONS)
        self.fire_cctv0 = self.fire_drone0 + self.k_drones
        self.fire_cell = len(self.names) - 1
        self._term_cache: dict[tuple, str] = {}  # _cached_terms: (drone, action, cell) -> text
        # describe_all: the world's drone and camera lists, and (drone, cell, target slots)
        # -> (entries, terms) in that world; the answers share them: never edit them
        self._entries_cache: tuple[Any, Any, dict[tuple, tuple]] = (None, None, {})

    def __len__(self) -> int:
        return len(self.names)

    def actions(self, world: World, d: Drone) -> list[Action | None]:
        """The world action behind every entry in the current state (None: empty slot)."""
        return self._entries(world.drones_in_fire_range(d), world.cctvs_in_fire_range(d))

    def _entries(self, targets: list[Drone], cams: list[CCTV]) -> list[Action | None]:
        targets, cams = targets[: self.k_drones], cams[: self.k_cctv]
        out: list[Action | None] = list(_FIXED_ENTRIES)
        out += [Action("fire_drone", e.id) for e in targets]
        out += [None] * (self.k_drones - len(targets))
        out += [Action("fire_cctv", c.id) for c in cams]
        out += [None] * (self.k_cctv - len(cams))
        out.append(_FIRE_CELL)
        return out

    def resolve(self, world: World, d: Drone, index: int) -> Action | None:
        if not 0 <= int(index) < len(self):
            raise ValueError(f"action {index} outside the catalogue of {len(self)} entries")
        return self.actions(world, d)[int(index)]

    def physical_mask(self, world: World, d: Drone, occ: np.ndarray | None = None) -> np.ndarray:
        occ = world.occupancy() if occ is None else occ
        return self._physical(world, d, self.actions(world, d), occ)

    @staticmethod
    def _physical(world: World, d: Drone, acts: list[Action | None], occ: np.ndarray
                  ) -> np.ndarray:
        return np.array([a is not None and world.precondition(d, a, occ) for a in acts],
                        dtype=bool)

    def describe(self, world: World, d: Drone, occ: np.ndarray | None = None
                 ) -> tuple[list[Action | None], np.ndarray, dict[str, int]]:
        """``(actions, physical mask, term -> index)`` in one pass."""
        return self.describe_all(world, [d], occ)[d.id]

    def describe_all(self, world: World, drones: Sequence[Drone],
                     occ: np.ndarray | None = None,
                     slots: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> dict[str, tuple[list[Action | None], np.ndarray, dict[str, int]]]:
        """``describe`` of several drones, by drone id: the fire targets from
        ``World.target_slots`` and the physical masks on arrays (C.1.5, as
        ``World.precondition`` reads it), the terms from a cache (a step asks them for every
        BLUE drone, and per drone they were ~30 us of Python).  ``slots``: the
        ``World.target_slots`` of ``drones`` in this state at this catalogue's widths, when the
        caller has them already (the environment works them out for every drone)."""
        if not drones:
            return {}
        occ = world.occupancy() if occ is None else occ
        slots, cams = self._slots(world, drones) if slots is None else slots
        phys = self._physical_all(world, drones, slots, cams, occ)
        out = {}
        if self._entries_cache[0] is not world.drones or self._entries_cache[1] is not world.cctvs:
            self._entries_cache = (world.drones, world.cctvs, {})  # a new episode or world
        kept = self._entries_cache[2]
        # one tolist per array, not two per drone
        for k, (d, row, cam) in enumerate(zip(drones, slots.tolist(), cams.tolist())):
            # the entries and their terms depend on the drone, its cell and its targets only
            # (targets by index into the world's lists, which an episode keeps)
            key = (d.id, d.pos, tuple(row), tuple(cam))
            got = kept.get(key)
            if got is None:  # slots are filled from the first, -1 past the last
                acts = self._entries([world.drones[i] for i in key[2] if i >= 0],
                                     [world.cctvs[i] for i in key[3] if i >= 0])
                got = kept[key] = (acts, self._cached_terms(world, d, acts))
            out[d.id] = (got[0], phys[k], got[1])
        return out

    def _slots(self, world: World, drones: Sequence[Drone]) -> tuple[np.ndarray, np.ndarray]:
        """``World.target_slots`` of the catalogue's widths; from ``fire_targets`` and
        ``cctv_targets`` for a world without it (tests/learning/oracle_v1's, the reference
        the environment is checked against, runs this catalogue too)."""
        if hasattr(world, "target_slots"):
            return world.target_slots(drones, self.k_drones, self.k_cctv)
        slots = np.full((len(drones), self.k_drones), -1, dtype=np.int64)
        cams = np.full((len(drones), self.k_cctv), -1, dtype=np.int64)
        cctv_index = {c.id: k for k, c in enumerate(world.cctvs)}
        for row, (t, c) in enumerate(zip(world.fire_targets(drones), world.cctv_targets(drones))):
            t, c = t[: self.k_drones], c[: self.k_cctv]
            slots[row, : len(t)] = [world.index[e.id] for e in t]
            cams[row, : len(c)] = [cctv_index[x.id] for x in c]
        return slots, cams

    def _physical_all(self, world: World, drones: Sequence[Drone], slots: np.ndarray,
                      cams: np.ndarray, occ: np.ndarray) -> np.ndarray:
        """(drones, entries) physical masks: ``World.precondition`` of every entry, on arrays
        (a drone that is down may only do the no-op)."""
        m, n = world.config.grid
        pos = np.array([d.pos for d in drones], dtype=np.int64).reshape(-1, 2)
        alive = np.array([d.alive for d in drones], dtype=bool)
        armed = alive & np.array([d.payload > 0 for d in drones], dtype=bool)
        mask = np.zeros((len(drones), len(self)), dtype=bool)
        mask[:, 0] = True
        i, j = pos[:, :1] + _MOVE_DI, pos[:, 1:] + _MOVE_DJ  # (drones, directions)
        inside = (i >= 0) & (i < m) & (j >= 0) & (j < n)
        i, j = np.where(inside, i, 0), np.where(inside, j, 0)
        if world.config.stacking == "opponents":  # only a drone of the mover's team blocks
            teams = np.array([d.team for d in drones], dtype=np.int64)
            free = world._geometry()["occ_team"][teams[:, None], i, j] == 0
        else:
            free = occ[i, j] == 0
        mask[:, 1:1 + len(DIRECTIONS)] = alive[:, None] & inside & free
        mask[:, self.fire_drone0:self.fire_cctv0] = (slots >= 0) & armed[:, None]
        mask[:, self.fire_cctv0:self.fire_cell] = (cams >= 0) & armed[:, None]
        mask[:, self.fire_cell] = armed & (world.values[pos[:, 0], pos[:, 1]] > 0)
        return mask

    def _cached_terms(self, world: World, d: Drone, acts: list[Action | None]
                      ) -> dict[str, int]:
        """``{action_term(d, a): k}`` over the entries, the texts kept per (drone, action,
        cell): drone ids, targets and cells recur step after step."""
        cache = self._term_cache
        out: dict[str, int] = {}
        for k, a in enumerate(acts):
            if a is None:
                continue
            key = (d.id, a, d.pos if a.kind == "fire_cell" else None)
            term = cache.get(key)
            if term is None:
                term = cache[key] = action_term(d, a, world)
            out[term] = k
        return out

    def terms(self, world: World, d: Drone) -> dict[str, int]:
        """Action term -> catalogue index for this drone now (noop under its own term)."""
        out: dict[str, int] = {}
        for k, a in enumerate(self.actions(world, d)):
            if a is not None:
                out[action_term(d, a, world)] = k
        return out


def cas_mask(cas_list: Iterable[Iterable[str]], terms: Mapping[str, int], size: int) -> np.ndarray:
    """The catalogue entries of these CASs: the empty set is the no-op (entry 0), a single
    action its entry (``terms``: action term -> index); ``execute_assigned_action`` atoms only
    carry out the HQ's order and are ignored; other CASs are not in the catalogue."""
    mask = np.zeros(size, dtype=bool)
    for cas in cas_list:
        acts = [x for x in cas if not x.startswith("execute_assigned_action(")]
        if not acts:
            mask[0] = True
        elif len(acts) == 1 and acts[0] in terms:
            mask[terms[acts[0]]] = True
    return mask


# ---------------------------------------------------------------------- norm selection
_NORM_NUMBER = re.compile(r"(\d+)$")


def norm_names(known: Sequence[str], subset: Sequence[int | str]) -> list[str]:
    """The norms of ``known`` that ``subset`` selects: a number ``k`` every norm whose name
    ends in the digits of ``k`` (``4``: ``dr4`` and ``cctv_dr4``), a name that norm.  A number
    or name that selects nothing, or a subset given as one string, is a ValueError."""
    if isinstance(subset, (str, bytes)) or not isinstance(subset, Iterable):
        raise ValueError(f"norm_subset must be a list of norm numbers or names, not {subset!r}")
    chosen: list[str] = []
    for x in subset:
        if isinstance(x, bool) or not isinstance(x, (int, str)):
            raise ValueError(f"norm_subset: {x!r} is neither a norm number nor a name")
        hits = [n for n in known if n == x or (isinstance(x, int) and _number(n) == x)]
        if not hits:
            raise ValueError(f"norm_subset: no norm {'numbered' if isinstance(x, int) else 'named'} "
                             f"{x!r}; the norms are {', '.join(known) or '(none)'}")
        chosen += [n for n in hits if n not in chosen]
    return chosen


def _number(name: str) -> int | None:
    digits = _NORM_NUMBER.search(name)
    return int(digits.group(1)) if digits else None


def resolve_norms_path(norms: str | Path) -> Path:
    p = Path(norms)
    if p.exists():
        return p
    q = REPO_ROOT / p
    if q.exists():
        return q
    if p.parts and p.parts[0] == "norms":  # installed package data
        try:
            from importlib.resources import files

            r = Path(str(files("norms").joinpath(*p.parts[1:])))
            if r.exists():
                return r
        except (ModuleNotFoundError, TypeError):
            pass
    raise FileNotFoundError(f"norm file {norms!r} not found (looked in . and {REPO_ROOT})")


# -------------------------------------------------------------------------- adapter
@dataclass
class _OwnAnswer:
    """The fast path's answer for the drones' own masks in one state: its facts, the single
    actions asked per drone, the answer, and the engine's evaluation of the state (from which
    the HQ's suggestions and the norm activity are read too)."""

    facts: Facts
    singles: dict[str, Mapping[str, int]]  # per drone, the terms asked (as keys)
    got: dict[str, set[str] | None]
    evaluation: Any  # engine.vectorised.Evaluation
    key: tuple | None = None  # facts.state_key of the world the facts were built from


@dataclass
class MaskResult:
    masks: dict[str, np.ndarray]  # drone id -> bool mask over the catalogue
    empty: set[str] = field(default_factory=set)  # drones with no feasible catalogue CAS
    rejected: set[str] = field(default_factory=set)  # drones whose suggestion was rejected
    followed: set[str] = field(default_factory=set)  # drones whose mask the HQ narrowed
    advised: set[str] = field(default_factory=set)  # suggestions taken as advice (no DR3)
    seconds: float = 0.0  # time spent in the engine


class NormMasks:
    """Masks of BLUE drones under a rule set (``norms=None``: physical masks only)."""

    def __init__(self, norms: str | Path | None = DEFAULT_NORMS,
                 norm_subset: Sequence[int | str] | None = None,
                 params: Mapping[str, Any] | None = None,
                 mask_path: str = "auto") -> None:
        if mask_path not in ("auto", "fast", "clingo"):
            raise ValueError(f"mask_path must be 'auto', 'fast' or 'clingo', got {mask_path!r}")
        self.mask_path = mask_path
        self.fast: Any = None
        self.fast_reason: str | None = None
        self.norms = norms
        self.norm_subset = None if norm_subset is None or isinstance(norm_subset, (str, bytes)) \
            else list(norm_subset)
        self.params = dict(params or {})
        self.program: Any = None
        self.obliges_hq = False  # does the rule set oblige following the HQ (norm 3)?
        self.activity: NormActivity | None = None
        self._which_cas_session: Any = None  # the engine's session, made on the first clingo call
        self.hq_norms: tuple[str, ...] | None = None  # separable_hq_norms of the rule set
        self._own_answers: _OwnAnswer | None = None  # the fast path's last answer without orders
        self._described: tuple[tuple, tuple, dict] | None = None  # _describe's last answer
        if norms is not None:
            import engine  # the engine is only needed for norm-derived masks

            path = resolve_norms_path(norms)
            only = None
            if norm_subset is not None:  # the norms on the syntax tree, then the program of those
                only = norm_names([n.name for n in engine.load(path).norms()], norm_subset)
            self.program = engine.load(path, params=self.params or None, only=only)
            if mask_path != "clingo":
                try:
                    self.fast = self.program.vectorised()
                    self.fast.use_compiled_joins()  # a mask per step: numba's joins pay
                except engine.OutsideFragment as exc:
                    if mask_path == "fast":
                        raise ValueError(f"no fast mask path for this rule set: {exc}") from None
                    self.fast_reason = str(exc)
            self.obliges_hq = obliges_hq(self.program)
            self.hq_norms = separable_hq_norms(self.program)
            self.activity = NormActivity.build(self.program, self.fast)
            if self.activity is not None:
                self.activity.reuse = self._derived_norm_heads

    @property
    def unconstrained(self) -> bool:
        return self.program is None

    # ----------------------------------------------------------------- engine
    def _engine_masks(self, world: World, cat: Catalogue, drones: list[Drone],
                      suggestions: Mapping[str, str] | None,
                      phys: dict[str, np.ndarray],
                      terms_of: dict[str, dict[str, int]],
                      token: tuple | None = None) -> dict[str, np.ndarray | None]:
        """Catalogue entries that are CASs of feasible status sets; None if infeasible.
        ``token``: ``state_token(world)`` now, if known."""
        token = state_token(world) if token is None else token
        key = None if suggestions else state_key(world, token)  # the world the facts are from
        facts = state_facts(world, suggestions, token)
        if self.fast is not None:
            import engine

            try:
                return self._fast_masks(facts, cat, drones, phys, terms_of, keep=key)
            except engine.OutsideFragment as exc:  # met at run time: stay on clingo from now on
                if self.mask_path == "fast":
                    raise ValueError(f"no fast mask path for this rule set: {exc}") from None
                self.fast, self.fast_reason = None, str(exc)
                self._own_answers = None
        if suggestions:
            # The HQ's order adds execute_assigned_action(D, A) to the Do-set (norm dr3 and the
            # follow_* constraints): the suggested entry's CAS is {A} plus that action.
            candidates = {}
            for d in drones:
                term = suggestions[d.id]
                plain = [[term]] + ([[]] if terms_of[d.id].get(term) == 0 else [])
                wrapped = [c + [f"{HQ_ACTION}({d.id},{term})"] for c in plain]
                candidates[d.id] = plain + wrapped
            found = self._session().which_cas(facts, candidates=candidates)
        else:
            found = self._session().which_cas(facts, agents=[d.id for d in drones])
        out: dict[str, np.ndarray | None] = {}
        for d in drones:
            mask = cas_mask(found.get(d.id, ()), terms_of[d.id], len(cat)) & phys[d.id]
            out[d.id] = mask if mask.any() else None
        return out

    def _session(self) -> Any:
        """The engine's which_cas session (engine.session): one per rule set, kept across steps
        so that each state grounds less than a fresh request. No bound on ground rules: the
        states come from the simulator, whose size the world config bounds, and counting the
        rules of every step costs about a third of the grounding."""
        if self._which_cas_session is None:
            import engine

            self._which_cas_session = self.program.session(engine.Limits(max_ground_rules=None))
        return self._which_cas_session

    def _fast_masks(self, facts: Any, cat: Catalogue, drones: list[Drone],
                    phys: dict[str, np.ndarray], terms_of: dict[str, dict[str, int]],
                    keep: tuple | None = None) -> dict[str, np.ndarray | None]:
        """``keep`` (the world's ``facts.state_key``): remember the answer with its facts (the
        drones' own masks), from which ``_derived_suggestion_masks`` reads the HQ's
        suggestions."""
        singles = {d.id: terms_of[d.id] for d in drones}  # term -> entry: its keys are asked
        evaluation = self.fast.evaluate(facts)  # the one evaluation of this state's rules
        got = evaluation.single_cas(singles, ignore=(HQ_ACTION,))
        if keep is not None:
            self._own_answers = _OwnAnswer(facts, singles, got, evaluation, keep)
        # all drones' masks as the rows of one array: per-drone numpy calls (zeros, &=, any)
        # were ~0.1 ms of a 16-BLUE step
        size = len(cat)
        entries: list[int] = []
        for row, d in enumerate(drones):
            terms = terms_of[d.id]
            entries += [row * size + (0 if term == "" else terms[term])
                        for term in got.get(d.id) or ()]
        masks = np.zeros((len(drones), size), dtype=bool)
        masks.reshape(-1)[entries] = True
        masks &= np.array([phys[d.id] for d in drones], dtype=bool).reshape(masks.shape)
        feasible = masks.any(axis=1).tolist()
        return {d.id: masks[row] if feasible[row] else None for row, d in enumerate(drones)}

    def _derived_suggestion_masks(self, world: World, cat: Catalogue, terms: Mapping[str, str],
                                  sugg: Mapping[str, int], token: tuple | None = None
                                  ) -> dict[str, np.ndarray | None] | None:
        """The engine's answer for the HQ's orders ``terms`` (drone -> action term of the
        physically possible entry ``sugg[drone]``, link up), read from the drones' own answer
        in this state without a second evaluation; None where that is not exact: a rule set
        whose HQ norms are not separable (``separable_hq_norms``), or no own answer from the
        fast path for these very facts.  Per drone: None if it has no feasible status set,
        else the one-hot of its entry if the own answer allows the action, else no entry."""
        own = self._own_answers
        if self.hq_norms is None or own is None:
            return None
        singles, got = own.singles, own.got
        if any(did not in got or term not in singles[did] for did, term in terms.items()) \
                or own.key is None or not same_state(state_key(world, token), own.key):
            return None
        out: dict[str, np.ndarray | None] = {}
        for did, term in terms.items():
            allowed = got[did]
            if allowed is None:
                out[did] = None
                continue
            if term not in allowed:
                out[did] = None  # the one-hot would be empty
                continue
            mask = np.zeros(len(cat), dtype=bool)
            mask[sugg[did]] = True
            out[did] = mask
        return out

    def _derived_norm_heads(self, facts: Facts) -> dict[str, dict[str, set[str]]] | None:
        """``Vectorised.norm_heads(facts)`` read from the drones' own evaluation of this state
        (``_fast_masks``) when ``facts`` are its facts plus the HQ's orders
        (``assigned_action``), without a second evaluation; None where that is not exact: a
        rule set whose HQ norms are not separable (``separable_hq_norms``) or other facts.

        With separable HQ norms nothing but those norms reads ``assigned_action``, so every
        other norm has the heads it has without orders, and an HQ norm's instances are the
        orders ``(D, A)`` of linked BLUE drones (its body is ``blue(D), comm_consistent(D),
        assigned_action(D, A)``), with the head ``execute_assigned_action(D, A)`` as the facts
        spell ``A`` (``NormActivity`` reads only whether an obligation has a head)."""
        own = self._own_answers
        if self.hq_norms is None or own is None or own.facts["assigned_action"] \
                or len(facts) != len(own.facts) \
                or any(rows != facts.get(pred) for pred, rows in own.facts.items()
                       if pred != "assigned_action"):
            return None
        heads = own.evaluation.norm_heads()
        blue = {row[0] for row in facts["blue"]}
        linked = {row[0] for row in facts["comm_consistent"]}
        orders: dict[str, set[str]] = {}
        for did, term in facts.get("assigned_action", ()):
            if did in blue and did in linked:
                orders.setdefault(did, set()).add(f"{HQ_ACTION}({did},{term})")
        for name in self.hq_norms:
            heads[name] = {did: set(acts) for did, acts in orders.items()}
        return heads

    def _describe(self, world: World, cat: Catalogue, drones: list[Drone],
                  slots: tuple[np.ndarray, np.ndarray] | None = None,
                  token: tuple | None = None) -> dict:
        """``cat.describe_all`` of ``drones`` now, kept for the next call in the same state
        (the HQ's suggestions are masked in the state of the drones' own masks): the state is
        the same while the world's per-step geometry (``World._geometry``, which
        ``World.invalidate`` drops after edits by hand) and the drones' batteries, payloads,
        ranges and links (``facts.state_token``) are."""
        # the objects themselves, compared with `is`: an id may be reused once they are gone
        objects = (world, world._geometry(), cat)
        key = (tuple([d.id for d in drones]), state_token(world) if token is None else token)
        kept = self._described
        if kept is not None and all(a is b for a, b in zip(kept[0], objects)) and kept[1] == key:
            return kept[2]
        described = cat.describe_all(world, drones, world.occupancy(), slots)
        self._described = (objects, key, described)
        return described

    def masks(self, world: World, cat: Catalogue, drones: list[Drone] | None = None,
              suggestions: Mapping[str, int] | None = None,
              own: dict[str, np.ndarray] | None = None,
              slots: tuple[np.ndarray, np.ndarray] | None = None) -> MaskResult:
        """Masks of ``drones`` (default: alive BLUE drones) in the current state.

        ``own`` are the drones' masks without suggestions when already known (saves the
        first solve); ``suggestions`` maps drone ids to catalogue indices; ``slots`` the
        drones' ``World.target_slots`` now, if known (``Catalogue.describe_all``).
        """
        import time

        t0 = time.perf_counter()
        drones = drones if drones is not None else world.alive(BLUE)
        res = MaskResult(masks={})
        if own is not None and not self.obliges_hq:
            # suggestions are advice only: nothing here reads the catalogue's description
            res.masks = {k: v.copy() for k, v in own.items()}
            asked = {d.id for d in drones}
            res.advised = {did for did in suggestions or {} if _hears_hq(world, did, asked)}
            res.seconds = time.perf_counter() - t0
            return res
        token = state_token(world)  # the world is not edited meanwhile: one token per call
        described = self._describe(world, cat, drones, slots, token)
        phys = {k: v[1] for k, v in described.items()}
        terms_of = {k: v[2] for k, v in described.items()}
        fresh = own is None  # masks made here are no one else's: no copies of them
        if own is None:
            if self.program is None:
                own_m: dict[str, np.ndarray | None] = {k: v.copy() for k, v in phys.items()}
            else:
                own_m = self._engine_masks(world, cat, drones, None, phys, terms_of, token)
            own = {}
            for d in drones:
                m = own_m[d.id]
                if m is None or not (m[0] or m.any()):  # m[0]: the no-op, mostly allowed
                    res.empty.add(d.id)
                    m = np.zeros(len(cat), dtype=bool)
                    m[0] = True
                own[d.id] = m
        res.masks = dict(own) if fresh else {k: v.copy() for k, v in own.items()}
        sugg: dict[str, int] = {}
        for did, idx in (suggestions or {}).items():
            if not _hears_hq(world, did, phys):
                continue  # link down: the drone ignores the HQ
            if not self.obliges_hq:  # no norm obliges following the HQ: advice only
                res.advised.add(did)
                continue
            sugg[did] = int(idx)
        if sugg:
            terms: dict[str, str] = {}
            for did, idx in sugg.items():
                a = described[did][0][idx] if 0 <= idx < len(cat) else None
                if a is None or not phys[did][idx]:
                    res.rejected.add(did)
                else:
                    terms[did] = action_term(did, a, world)
            if terms:
                allowed = self._derived_suggestion_masks(world, cat, terms, sugg, token)
                if allowed is None:
                    sub = [world.by_id[did] for did in terms]
                    allowed = self._engine_masks(world, cat, sub, terms, phys, terms_of, token)
                for did in terms:
                    m = allowed.get(did)
                    idx = sugg[did]
                    if m is not None and m[idx] and did not in res.empty:
                        narrowed = np.zeros(len(cat), dtype=bool)
                        narrowed[idx] = True
                        res.masks[did] = narrowed
                        res.followed.add(did)
                    else:
                        res.rejected.add(did)
        res.seconds = time.perf_counter() - t0
        return res


def _hears_hq(world: World, did: str, asked: Collection[str]) -> bool:
    """Whether drone ``did`` is one of ``asked``, operational, and its link to the HQ is up
    (else it ignores the HQ's suggestion)."""
    d = world.by_id.get(did)
    return d is not None and d.alive and did in asked and bool(world.comm.get(did, False))


# ------------------------------------------------------------------- norm activity
def obliges_hq(program: Any) -> bool:
    """Whether some norm of the rule set obliges ``execute_assigned_action`` (the seed's
    norm 3): only then does an HQ suggestion narrow a drone's mask (section 5.5.4 removes
    norm 3 to see what following the HQ costs)."""
    return any(n.op == "O" and n.action == HQ_ACTION for n in program.norms())


def separable_hq_norms(program: Any) -> tuple[str, ...] | None:
    """The names of the norms that read the HQ's orders when the rule set uses them only as
    the seed's norm 3 does, else None.

    "As norm 3 does" means: ``assigned_action`` is read by nothing but the domain of
    ``action execute_assigned_action(D, A) for blue(D), assigned_action(D, A)`` (no
    precondition, not closed) and the bodies of norms ``oblige execute_assigned_action(D, A)
    when blue(D), comm_consistent(D), assigned_action(D, A)`` (no overrides, none
    overridden); ``execute_assigned_action`` is the head of no other norm and appears in
    constraints only as ``do X when do execute_assigned_action(D, X)``, one of them for
    ``noop``; no invariant.  Then an order for a linked drone adds exactly ``O``/``Do
    execute_assigned_action(D, A)`` to its least status set and that constraint ties it to
    ``A``, while every other constraint sees the drone's own candidate: the suggested entry is
    allowed iff the drone's own answer allows ``A`` (``NormMasks._derived_suggestion_masks``).
    Anything else (None) is left to the engine."""
    from engine import syntax as ast

    hq_norms: list[str] = []
    overridden = {o for n in program.normfile.of_type(ast.Norm) for o in n.overrides}
    hq_actions = 0
    follows: set[str] = set()
    for item in program.normfile.items:
        if isinstance(item, ast.Action) and item.head.name == HQ_ACTION:
            if not _is_hq_action(ast, item):
                return None
            hq_actions += 1
        elif isinstance(item, ast.Norm) and (_mentions(ast, item, HQ_ACTION)
                                             or _mentions(ast, item, "assigned_action")):
            if not _is_hq_norm(ast, item) or item.name in overridden:
                return None
            hq_norms.append(item.name)
        elif isinstance(item, ast.Constraint) and _mentions(ast, item, HQ_ACTION):
            if not _is_follow_constraint(ast, item):
                return None
            follows.add(item.head.name)
        elif _mentions(ast, item, "assigned_action") or isinstance(item, ast.Invariant):
            return None
    # without a follow constraint on the no-op, an order to do nothing would also let the
    # empty CAS through (entry 0 twice over): left to the engine
    return tuple(hq_norms) if hq_actions == 1 and NOOP_ACTION in follows else None


def _state(ast: Any, name: str, *args: Any) -> Any:
    return ast.StateLiteral(ast.Atom(name, tuple(args)))


def _two_vars(ast: Any, atom: Any) -> tuple[Any, Any] | None:
    args = atom.args
    if len(args) == 2 and all(isinstance(x, ast.Var) for x in args) and args[0] != args[1]:
        return args[0], args[1]
    return None


def _is_hq_action(ast: Any, item: Any) -> bool:
    vs = _two_vars(ast, item.head)
    return (vs is not None and not item.requires and not item.closed
            and Counter(item.domain) == Counter((
                _state(ast, "blue", vs[0]), _state(ast, "assigned_action", *vs))))


def _is_hq_norm(ast: Any, item: Any) -> bool:
    vs = _two_vars(ast, item.action) if item.action.name == HQ_ACTION else None
    return (vs is not None and item.op == "O" and not item.overrides
            and Counter(item.body) == Counter((
                _state(ast, "blue", vs[0]), _state(ast, "comm_consistent", vs[0]),
                _state(ast, "assigned_action", *vs))))


def _is_follow_constraint(ast: Any, item: Any) -> bool:
    """``do X when do execute_assigned_action(D, X)`` with X an action of D."""
    if item.head is None or len(item.body) != 1:
        return False
    lit = item.body[0]
    if not (isinstance(lit, ast.StatusLiteral) and lit.op == "Do" and lit.atom.name == HQ_ACTION
            and len(lit.atom.args) == 2):
        return False
    agent, order = lit.atom.args
    head = item.head
    return (isinstance(agent, ast.Var) and isinstance(order, ast.Func)
            and order.name == head.name and tuple(order.args) == tuple(head.args)
            and bool(head.args) and head.args[0] == agent and head.name != HQ_ACTION)


def _atoms(ast: Any, body: Any) -> list[Any]:
    return [lit.atom for lit in body if isinstance(lit, (ast.StateLiteral, ast.StatusLiteral))]


def _mentions(ast: Any, item: Any, name: str) -> bool:
    """Whether ``name`` is a predicate of any atom of the item (heads, bodies, effects)."""
    atoms: list[Any] = []
    for attr in ("head", "action"):
        x = getattr(item, attr, None)
        if isinstance(x, ast.Atom):
            atoms.append(x)
    for attr in ("body", "domain", "requires"):
        atoms += _atoms(ast, getattr(item, attr, ()) or ())
    for group in getattr(item, "effects", ()) or ():
        atoms += [*group.adds, *group.deletes, *_atoms(ast, group.when)]
    return any(a.name == name for a in atoms)


class NormActivity:
    """Which norms bind which BLUE drones in a state.

    A norm is *active* for a drone at a step when one of its ground instances for that drone
    matters to the drone's mask: a ``forbid`` whose action is physically possible (it removes
    it from the physical mask), an ``oblige`` (it forces the action, or empties the mask
    when the action cannot be done) and a ``permit`` whose action is physically possible (it
    grants it; with norm 2 this is the exception norm 5 makes).  Worked out by the engine's
    vectorised backend (``Program.vectorised().norm_heads``), also when the masks themselves
    come from clingo; None for rule sets outside its fragment.
    """

    def __init__(self, program: Any, fast: Any) -> None:
        self.fast = fast
        self.ops = {n.name: n.op for n in program.norms()}
        self.names = list(self.ops)
        # facts -> their norm heads from an evaluation already made, or None (then the
        # backend evaluates them): NormMasks offers its own masks' evaluation of the step
        self.reuse: Callable[[Facts], dict[str, dict[str, set[str]]] | None] | None = None

    @classmethod
    def build(cls, program: Any, fast: Any) -> "NormActivity | None":
        if fast is None:
            import engine

            try:
                fast = program.vectorised()
            except engine.OutsideFragment:
                return None
        return cls(program, fast)

    def active(self, facts: Any, possible: Mapping[str, Iterable[str]]) -> dict[str, set[str]]:
        """Norm name -> the drones of ``possible`` (drone -> its physically possible action
        terms) for which the norm is active in the state ``facts``."""
        heads = self.reuse(facts) if self.reuse is not None else None
        if heads is None:
            heads = self.fast.norm_heads(facts)
        out: dict[str, set[str]] = {name: set() for name in self.names}
        for name, by_agent in heads.items():
            for drone, terms in possible.items():
                acts = by_agent.get(drone)
                if acts and (self.ops[name] == "O" or not acts.isdisjoint(terms)):
                    out[name].add(drone)
        return out
