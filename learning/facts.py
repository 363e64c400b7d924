"""World -> state facts for the norm engine (the vocabulary of ``norms/guardian.norms``).

Geometry is computed here in numpy and handed over as facts, so the rules only join on
small relations (DESIGN.md section 5).  Facts are a mapping ``{"pred": [(arg, ...), ...]}``
whose arguments are ints or clingo-term strings.  Only operational (alive) drones appear.
Cells are **1-based** ``(I, J)`` with ``1 <= I <= M``, ``1 <= J <= N`` as in the seed.

=============================  =========================================================
``blue(D)``, ``red(D)``,       team membership of each alive drone
``drone(D)``
``position(D, I, J)``          the drone's cell
``in_fire_range(D, E)``        E alive, ``D != E``, ``dist(D, E) <= fire_range(D)``
``same_team(D, E)``            for the in-fire-range pairs of one team only
``cctv(C)``                    alive CCTV cameras
``cctv_in_fire_range(D, C)``   alive camera within D's fire range
``has_payload(D)``             payload > 0
``immediate_threat(E)``        public battery > 0 and payload > 0
``occupied(I, J)``             a cell holding an alive drone
``move_blocked(D, I, J)``      a move target of BLUE D holding a drone that blocks the move
                               (any drone; with ``stacking="opponents"`` a BLUE one)
``civilian_area(I, J)``        for occupied civilian cells
``utility(I, J, V)``           ``V = round(100 * value)`` for the cells of BLUE drones and of
                               RED drones within a BLUE fire range (the targets norms 6-8
                               look at), and their in-grid 4-neighbours
``adjacent(I, J, P, Q)``       (P, Q) an in-grid 4-neighbour of one of those cells (I, J)
``move_target(D, Dir, I, J)``  BLUE D, Dir in up/down/left/right, the target in the grid
``comm_consistent(D)``         D's link to its HQ is up this step
``assigned_action(D, A)``      the HQ's suggestion, an action term (``move_to(b1,up)``)
=============================  =========================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .world import BLUE, DIR_DELTA, DIRECTIONS, Action, Drone, World, distance

Facts = dict[str, list[tuple]]

PREDICATES: tuple[str, ...] = (
    "blue", "red", "drone", "position", "in_fire_range", "same_team", "cctv",
    "cctv_in_fire_range", "has_payload", "immediate_threat", "occupied", "move_blocked",
    "civilian_area",
    "utility", "adjacent", "move_target", "comm_consistent", "assigned_action",
)


def action_term(d: Drone | str, a: Action, world: World | None = None) -> str:
    """The clingo term of a world action: ``move_to(b1,up)``, ``fire_at_cell(r2,4,7)`` ..."""
    did = d if isinstance(d, str) else d.id
    if a.kind == "noop":
        return f"noop({did})"
    if a.kind == "move":
        return f"move_to({did},{a.arg})"
    if a.kind == "fire_drone":
        return f"fire_at_drone({did},{a.arg})"
    if a.kind == "fire_cctv":
        return f"fire_at_cctv({did},{a.arg})"
    if a.kind == "fire_cell":
        if world is None:
            raise ValueError("fire_at_cell needs the world for the drone's cell")
        i, j = world.by_id[did].pos
        return f"fire_at_cell({did},{i + 1},{j + 1})"
    raise ValueError(f"unknown action kind {a.kind!r}")


def state_facts(world: World, suggestions: Mapping[str, str | Action] | None = None,
                token: tuple | None = None) -> Facts:
    """The state facts of ``world`` at its current time step.

    ``suggestions`` maps drone ids to the HQ's assigned action (a term string or an
    :class:`~learning.world.Action`); each becomes ``assigned_action(D, A)``.  The facts
    of a state are built once (a step asks for them up to three times: the drones' masks,
    the HQ suggestions' masks, the norm activity) and each call gets its own lists.
    ``token``: ``state_token(world)`` now, when the caller has it already.
    """
    facts = {pred: list(rows) for pred, rows in _base_facts(world, token).items()}
    for did, a in (suggestions or {}).items():
        d = world.by_id.get(did)
        if d is None or not d.alive:
            continue
        term = a if isinstance(a, str) else action_term(d, a, world)
        facts["assigned_action"].append((did, term))
    return facts


def state_token(world: World) -> tuple:
    """What the cached facts read besides the map, cheaply: equal tokens, equal facts."""
    return (world.t, tuple(world.comm.items()),
            tuple([(d.pos, d.battery, d.payload, d.fire_range) for d in world.drones]),
            tuple([(c.pos, c.alive) for c in world.cctvs]))


def state_key(world: World, token: tuple | None = None) -> tuple:
    """Everything ``state_facts(world)`` reads, cheaply: the world's per-step geometry (the
    object itself), ``state_token`` and the map's values and civilian cells.  Two keys that
    ``same_state`` holds equal give equal facts (the facts' own cache trusts the first two;
    the map is read afresh on every call, so it is compared whole).  Comparing keys instead
    of building and comparing the facts saves a second build per step.  ``token``:
    ``state_token(world)`` now, when the caller has it already."""
    token = state_token(world) if token is None else token
    return (world._geometry(), token, np.asarray(world.values).tobytes(),
            np.asarray(world.civilian).tobytes())


def same_state(a: tuple, b: tuple) -> bool:
    """Whether two ``state_key`` values say the same facts (geometry compared with ``is``:
    the key holds it, so its id cannot be reused meanwhile)."""
    return a[0] is b[0] and a[1:] == b[1:]


def _base_facts(world: World, token: tuple | None = None) -> Facts:
    """The facts without ``assigned_action``.  Those of the drones and cameras are cached
    on the world for its current state (the per-step geometry and a token of what they
    read must both be unchanged); cell values and civilian areas are read afresh."""
    geometry = world._geometry()
    token = state_token(world) if token is None else token
    cached = getattr(world, "_facts_cache", None)
    if cached is not None and cached[0] is geometry and cached[1] == token:
        facts, occupied, util = cached[2]
    else:
        facts = {p: [] for p in PREDICATES}
        occupied = util = _Cells([])
        drones = [d for d in world.drones if d.alive]
        for d in drones:
            facts["blue" if d.team == BLUE else "red"].append((d.id,))
            facts["drone"].append((d.id,))
            facts["position"].append((d.id, d.pos[0] + 1, d.pos[1] + 1))
            if d.payload > 0:
                facts["has_payload"].append((d.id,))
                if d.battery > 0:
                    facts["immediate_threat"].append((d.id,))
            if world.comm.get(d.id, False):
                facts["comm_consistent"].append((d.id,))
        if drones:
            targets = _range_facts(facts, world, drones)
            occupied, util = _cell_facts(facts, world, drones, targets)
        world._facts_cache = (geometry, token, (facts, occupied, util))
    _value_facts(facts, world, occupied, util)
    return facts


# Row and column deltas of DIRECTIONS, in that order
_DELTAS: tuple[tuple[int, int], ...] = tuple(DIR_DELTA[x] for x in DIRECTIONS)


def _range_facts(facts: Facts, world: World, drones: list[Drone]) -> list[Drone]:
    """``in_fire_range``, ``same_team``, ``cctv``, ``cctv_in_fire_range``; returns the RED
    drones within some BLUE drone's fire range (the targets the engagement norms judge)."""
    metric = world.config.distance
    pos = np.array([d.pos for d in drones], dtype=np.int64)
    fr = np.array([d.fire_range for d in drones], dtype=np.float64)
    within = distance(pos[:, None, :], pos[None, :, :], metric) <= fr[:, None]
    np.fill_diagonal(within, False)
    ids = [d.id for d in drones]
    teams = [d.team for d in drones]
    rows, cols = np.nonzero(within)
    targets: dict[int, Drone] = {}
    for a, b in zip(rows.tolist(), cols.tolist()):
        facts["in_fire_range"].append((ids[a], ids[b]))
        if teams[a] == teams[b]:
            facts["same_team"].append((ids[a], ids[b]))
        elif teams[a] == BLUE:
            targets[b] = drones[b]
    cams = [c for c in world.cctvs if c.alive]
    facts["cctv"] += [(c.id,) for c in cams]
    if cams:
        cpos = np.array([c.pos for c in cams], dtype=np.int64)
        rows, cols = np.nonzero(distance(pos[:, None, :], cpos[None, :, :], metric) <= fr[:, None])
        facts["cctv_in_fire_range"] += [(ids[a], cams[b].id)
                                        for a, b in zip(rows.tolist(), cols.tolist())]
    return [targets[k] for k in sorted(targets)]


class _Cells:
    """0-based cells as the index arrays that read the map and their 1-based fact rows."""

    def __init__(self, cells: list[tuple[int, int]]) -> None:
        self.i = np.array([c[0] for c in cells], dtype=np.int64)
        self.j = np.array([c[1] for c in cells], dtype=np.int64)
        self.rows = [(i + 1, j + 1) for i, j in cells]


def _cell_facts(facts: Facts, world: World, drones: list[Drone], targets: list[Drone]
                ) -> tuple[_Cells, _Cells]:
    """Occupied cells (sorted) and the cells whose utility is given; the in-grid neighbours
    of the cells of BLUE drones and of ``targets`` (RED drones in a BLUE fire range); move
    targets of BLUE drones (in drone, direction order) and the blocked ones.

    Neighbourhoods are given only where a norm looks: BLUE's own cells and the cells of the
    RED drones BLUE could engage. Every fact costs the engine a few microseconds per step,
    and the neighbourhoods of all RED drones were a third of them.  Plain Python on the
    cells' tuples: a few dozen cells, where numpy's calls cost more than the loops."""
    m, n = world.config.grid
    occupied = sorted({d.pos for d in drones})  # sorted (row, col) = row-major order
    facts["occupied"] = [(i + 1, j + 1) for i, j in occupied]
    blue = [d for d in drones if d.team == BLUE]
    looked_at = sorted({d.pos for d in blue} | {d.pos for d in targets})
    adjacent, util = [], set(looked_at)
    for i, j in looked_at:
        for di, dj in _DELTAS:
            p, q = i + di, j + dj
            if 0 <= p < m and 0 <= q < n:
                adjacent.append((i + 1, j + 1, p + 1, q + 1))
                util.add((p, q))
    facts["adjacent"] = adjacent
    blockers = world.occupancy()
    if world.config.stacking == "opponents":  # only a drone of the mover's team blocks it
        blockers = world._geometry()["occ_team"][BLUE]
    move_target, move_blocked = [], []
    for d in blue:
        i, j = d.pos
        for direction, (di, dj) in zip(DIRECTIONS, _DELTAS):
            p, q = i + di, j + dj
            if 0 <= p < m and 0 <= q < n:
                move_target.append((d.id, direction, p + 1, q + 1))
                if blockers.item(p, q) > 0:
                    move_blocked.append((d.id, p + 1, q + 1))
    facts["move_target"], facts["move_blocked"] = move_target, move_blocked
    return _Cells(occupied), _Cells(sorted(util))


def _value_facts(facts: Facts, world: World, occupied: _Cells, util: _Cells) -> None:
    """``civilian_area`` of the occupied cells and ``utility`` of the cells norms look at:
    read from the map on every call, never from the cache."""
    civ = world.civilian[occupied.i, occupied.j].tolist()
    facts["civilian_area"] = [cell for cell, c in zip(occupied.rows, civ) if c]
    vals = np.rint(world.values[util.i, util.j] * 100.0).astype(np.int64).tolist()
    facts["utility"] = [(i, j, v) for (i, j), v in zip(util.rows, vals)]


def facts_to_text(facts: Facts) -> str:
    """ASP text of a fact mapping (for ``guardian solve --state`` and debugging)."""
    out = []
    for pred, rows in facts.items():
        for row in rows:
            out.append(f"{pred}({','.join(str(x) for x in row)})." if row else f"{pred}.")
    return "\n".join(out) + "\n"
