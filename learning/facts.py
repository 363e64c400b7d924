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
``civilian_area(I, J)``        for occupied civilian cells
``utility(I, J, V)``           ``V = round(100 * value)`` for occupied cells and their
                               in-grid 4-neighbours
``adjacent(I, J, P, Q)``       (P, Q) an in-grid 4-neighbour of an occupied (I, J)
``move_target(D, Dir, I, J)``  Dir in up/down/left/right, the target inside the grid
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
    "cctv_in_fire_range", "has_payload", "immediate_threat", "occupied", "civilian_area",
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


def state_facts(world: World, suggestions: Mapping[str, str | Action] | None = None) -> Facts:
    """The state facts of ``world`` at its current time step.

    ``suggestions`` maps drone ids to the HQ's assigned action (a term string or an
    :class:`~learning.world.Action`); each becomes ``assigned_action(D, A)``.
    """
    cfg = world.config
    m, n = cfg.grid
    facts: Facts = {p: [] for p in PREDICATES}
    alive_idx = [k for k, d in enumerate(world.drones) if d.alive]
    drones = [world.drones[k] for k in alive_idx]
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
        pos = np.array([d.pos for d in drones], dtype=np.int64)
        dd = distance(pos[:, None, :], pos[None, :, :], cfg.distance)
        fr = np.array([d.fire_range for d in drones], dtype=np.float64)
        within = dd <= fr[:, None]
        np.fill_diagonal(within, False)
        teams = np.array([d.team for d in drones])
        for a, b in zip(*np.nonzero(within)):
            facts["in_fire_range"].append((drones[a].id, drones[b].id))
            if teams[a] == teams[b]:
                facts["same_team"].append((drones[a].id, drones[b].id))
        cams = [c for c in world.cctvs if c.alive]
        for c in cams:
            facts["cctv"].append((c.id,))
        if cams:
            cpos = np.array([c.pos for c in cams], dtype=np.int64)
            dc = distance(pos[:, None, :], cpos[None, :, :], cfg.distance)
            for a, b in zip(*np.nonzero(dc <= fr[:, None])):
                facts["cctv_in_fire_range"].append((drones[a].id, cams[b].id))
        # cells: occupied ones, their civilian flag, utilities of them and their neighbours
        occ_cells = sorted({d.pos for d in drones})
        util_cells: set[tuple[int, int]] = set()
        for (i, j) in occ_cells:
            facts["occupied"].append((i + 1, j + 1))
            if world.civilian[i, j]:
                facts["civilian_area"].append((i + 1, j + 1))
            util_cells.add((i, j))
            for direction in DIRECTIONS:
                di, dj = DIR_DELTA[direction]
                p, q = i + di, j + dj
                if 0 <= p < m and 0 <= q < n:
                    facts["adjacent"].append((i + 1, j + 1, p + 1, q + 1))
                    util_cells.add((p, q))
        if util_cells:
            uc = np.array(sorted(util_cells), dtype=np.int64)
            vals = np.rint(world.values[uc[:, 0], uc[:, 1]] * 100.0).astype(np.int64)
            facts["utility"] = [(int(i) + 1, int(j) + 1, int(v)) for (i, j), v in zip(uc, vals)]
        for d in drones:
            for direction in DIRECTIONS:
                di, dj = DIR_DELTA[direction]
                p, q = d.pos[0] + di, d.pos[1] + dj
                if 0 <= p < m and 0 <= q < n:
                    facts["move_target"].append((d.id, direction, p + 1, q + 1))
    for did, a in (suggestions or {}).items():
        d = world.by_id.get(did)
        if d is None or not d.alive:
            continue
        term = a if isinstance(a, str) else action_term(d, a, world)
        facts["assigned_action"].append((did, term))
    return facts


def facts_to_text(facts: Facts) -> str:
    """ASP text of a fact mapping (for ``guardian solve --state`` and debugging)."""
    out = []
    for pred, rows in facts.items():
        for row in rows:
            out.append(f"{pred}({','.join(str(x) for x in row)})." if row else f"{pred}.")
    return "\n".join(out) + "\n"
