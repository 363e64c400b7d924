"""GUARDIAN rewards: seed section 5.4.3 and Appendix C.2.7, every coefficient configurable.

For a BLUE drone ``d`` after step ``t``::

    r_d = alpha * kill_credit(d)            # RED victims d hit this step (shared, below)
        - beta  * drain_d                    # battery drained this step (not hit damage)
        - zeta  * fired(d) * kappa           # one shot fired this step (hit or miss)
        + delta * surv(d) * sigma            # d is still operational after the step
        + rho   * sum(alive(c) * v_c for c with resp(d, c))
        - phi   * sum over alive RED e of  sum(v_c * P_attack(e, c) for c in C_danger(e))

and for a RED drone the same with the kill credit over BLUE victims, ``+ phi`` on its own
threat term (5.4) and ``+ omega`` times the value of the cell it destroyed this step.
``kill_credit``: each opposing-team victim's cost, split evenly among the opposing shooters
that hit it; a teammate's death is no kill.  Death is priced by the survival term alone.  The team reward is the sum over the team's drones alive at the start of
the step.  What the seed leaves open is fixed here:

``resp(d, c, t)``
    Drone ``d`` is responsible for cell ``c`` iff ``c`` lies within ``d``'s view range and
    ``d`` is the nearest operational drone of its team to ``c`` (ties go to the lower drone
    index): a Voronoi partition of the team's combined field of view.  Responsibility is
    evaluated on the state after the step.

``C_danger(e, t)``
    The alive cells (value > 0) that RED drone ``e`` could still fire on: empty if it has no
    payload or battery, else the cells within 4-neighbour (Manhattan) move distance
    ``h = min(danger_horizon, floor(B_e / battery_drain))`` of its position.  Cells are
    attacked by standing on them (fire at cell), hence move distance.

``P_attack(e, c, t) = P0(e, c, t) * (1 - exp(-mu * B_e(t)))`` with
``P0 = w_c / sum(w)``, ``w_c = (v_c / (||x_e - x_c|| + epsilon)) ** xi`` over ``C_danger``,
the norm being the world's distance metric.

For BLUE, the threat term sums over every alive RED drone (a drone cannot escape it by
looking away); for RED, over the drone itself.  ``||x_e - x_c||`` is Euclidean (C.2.7.1).  Everything is evaluated after the
step (``t + 1``), on the state the reward is a consequence of.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from . import kernels
from .world import BLUE, RED, Drone, StepEvents, World, distance


@dataclass(frozen=True)
class RewardConfig:
    """Coefficients of section 5.4.3 (names as in the seed)."""

    alpha: float = 1.0  # kill bonus weight (times the victim's cost)
    beta: float = 1.0  # battery consumption weight
    zeta: float = 1.0  # ammunition weight
    kappa: float = 1.0  # ammunition cost per shot
    delta: float = 1.0  # survival weight
    sigma: float = 0.1  # survival bonus
    rho: float = 1e-4  # weight of protected (responsible) cell value
    phi: float = 1e-2  # weight of the threat term
    mu: float = 0.05  # attack urgency
    xi: float = 1.0  # sharpness of the base attack probability
    epsilon: float = 1e-3  # distance offset
    danger_horizon: int = 5  # move distance bounding C_danger
    omega: float = 0.1  # RED only: weight of the cell value it destroyed this step (ours)

    @classmethod
    def from_mapping(cls, values: dict[str, Any] | None) -> "RewardConfig":
        values = dict(values or {})
        known = set(asdict(cls()))
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown reward coefficients {sorted(unknown)}; known: {sorted(known)}")
        return cls(**values)


@functools.lru_cache(maxsize=64)
def _offsets(radius: int, metric: str) -> np.ndarray:
    """Distances of the (2r+1)^2 window offsets from the centre under ``metric``."""
    r = np.arange(-radius, radius + 1)
    off = np.stack(np.meshgrid(r, r, indexing="ij"), -1)
    return distance(off, np.zeros(2), metric)


def _window(pos: tuple[int, int], radius: int, grid: tuple[int, int]):
    """Grid slices of the window around ``pos`` and the matching offset-array slices."""
    m, n = grid
    i, j = pos
    i0, i1 = max(0, i - radius), min(m, i + radius + 1)
    j0, j1 = max(0, j - radius), min(n, j + radius + 1)
    return ((slice(i0, i1), slice(j0, j1)),
            (slice(i0 - i + radius, i1 - i + radius), slice(j0 - j + radius, j1 - j + radius)))


def responsibility(world: World, team: int = BLUE) -> np.ndarray:
    """Owner index (into ``world.drones``) of each cell under ``resp``, -1 where none."""
    m, n = world.config.grid
    best = np.full((m, n), np.inf)
    owner = np.full((m, n), -1, dtype=np.int64)
    metric = world.config.distance
    for k, d in enumerate(world.drones):
        if d.team != team or not d.alive:
            continue
        r = d.view_range
        g, o = _window(d.pos, r, (m, n))
        dist = _offsets(r, metric)[o]
        better = (dist <= r) & (dist < best[g])
        best[g][better] = dist[better]
        owner[g][better] = k
    return owner


def danger(world: World, e: Drone, rc: RewardConfig, values: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """``(cells, v * P_attack)`` over ``C_danger(e)``: cells as an (K, 2) index array
    (``values``: cell values to use instead of the world's, for a what-if)."""
    cfg = world.config
    values = world.values if values is None else values
    if not e.alive or e.payload <= 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    steps = int(np.floor(e.battery / cfg.battery_drain)) if cfg.battery_drain > 0 else rc.danger_horizon
    h = max(0, min(rc.danger_horizon, steps))
    g, o = _window(e.pos, h, cfg.grid)
    reach = _offsets(h, "manhattan")[o] <= h
    vals = values[g]
    sel = reach & (vals > 0)
    if not sel.any():
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    ii, jj = np.nonzero(sel)
    cells = np.stack([ii + g[0].start, jj + g[1].start], -1)
    v = vals[sel]
    dist = _offsets(h, "euclidean")[o][sel]  # C.2.7.1: ||x_e - x_c|| is Euclidean
    w = (v / (dist + rc.epsilon)) ** rc.xi
    p0 = w / w.sum()
    p_attack = p0 * (1.0 - np.exp(-rc.mu * e.battery))
    return cells, v * p_attack


def threat_term(world: World, e: Drone, rc: RewardConfig) -> float:
    """``sum_{c in C_danger(e)} v_c * P_attack(e, c)``."""
    return float(danger(world, e, rc)[1].sum())


def kill_credit(world: World, ev: StepEvents, shooter: str) -> float:
    """Sum of the costs of the opposing-team drones ``shooter`` killed this step, each
    victim's cost split evenly among the opposing shooters that hit it (so a victim is
    credited once to the team, never to a teammate's killer)."""
    credit = 0.0
    for victim in ev.killed.get(shooter, []):
        sharers = sum(1 for s, vs in ev.killed.items() if victim in vs)
        credit += world.by_id[victim].cost / sharers
    return credit


def destroyed_value(ev: StepEvents, shooter: str) -> float:
    """Value of the cell ``shooter`` destroyed this step (fire at its own cell), 0 if none."""
    return float(ev.destroyed_value.get(shooter, 0.0))


def step_rewards(world: World, ev: StepEvents, rc: RewardConfig,
                 acting: set[str] | None = None) -> dict[str, float]:
    """Immediate reward of every drone that was operational at the start of the step."""
    acting = set(ev.battery_used) if acting is None else acting
    drones, g = world.drones, world._geometry()
    protected = _protected(world)
    red_rows = np.flatnonzero(g["team"] == RED)
    reds = [drones[k] for k in red_rows.tolist()]
    threat = np.zeros(len(drones))
    threat[red_rows] = danger_sums(world, rc, g["pos"][red_rows],
                                   np.array([e.battery for e in reds], dtype=np.float64),
                                   np.array([e.payload for e in reds], dtype=np.int64))
    # the same for every BLUE: Python's sum, one after the other, as the definition
    blue_threat = sum(threat[red_rows[g["alive"][red_rows]]].tolist())
    # every term as a column over the acting drones, added in the order of the formula
    rows = np.flatnonzero(np.fromiter([d.id in acting for d in drones], dtype=bool,
                                      count=len(drones)))
    if not len(rows):
        return {}
    ids = [drones[k].id for k in rows.tolist()]
    kills = _by_drone(world, {i: kill_credit(world, ev, i) for i in ev.killed})[rows]
    drained = np.array([ev.battery_drained.get(i, 0.0) for i in ids], dtype=np.float64)
    fired = _by_drone(world, dict.fromkeys(ev.fired, 1.0))[rows]
    alive = g["alive"][rows].astype(np.float64)
    blue = g["team"][rows] == BLUE
    r = rc.alpha * kills
    r = r - rc.beta * drained
    r = r - rc.zeta * fired * rc.kappa
    r = r + rc.delta * alive * rc.sigma
    r = r + rc.rho * protected[rows]
    own_threat = np.where(blue, 0.0, threat[rows])
    destroyed = _by_drone(world, ev.destroyed_value)[rows]
    r = np.where(blue, np.where(alive > 0, r - rc.phi * blue_threat, r),
                 (r + rc.phi * own_threat) + rc.omega * destroyed)
    rewards = dict(zip(ids, r.tolist()))
    for k, value in zip(rows.tolist(), rewards.values()):
        drones[k].reward += value
    return rewards


def _by_drone(world: World, values: dict[str, float]) -> np.ndarray:
    """``values`` (by drone id, mostly empty) as an array over ``world.drones``, 0 elsewhere."""
    out = np.zeros(len(world.drones))
    for i, value in values.items():
        out[world.index[i]] = value
    return out


def _protected(world: World) -> np.ndarray:
    """Per drone, the alive value of the cells it is responsible for (``resp``), summed as
    ``np.bincount`` sums them."""
    if kernels.ENABLED:
        return kernels.protected_values(world.values, world.config.view_range,
                                        team_owners(world, BLUE)[2], team_owners(world, RED)[2],
                                        len(world.drones))
    alive_vals = np.where(world.values > 0, world.values, 0.0).reshape(-1)
    protected = np.zeros(len(world.drones) + 1)
    for team in (BLUE, RED):
        own = owner_grid(world, team).reshape(-1)
        protected += np.bincount(own + 1, weights=alive_vals, minlength=len(world.drones) + 1)
    return protected[1:]


# ----------------------------------------------------------------- vectorised forms
# The per-drone functions above are the definitions; the batched ones below compute the
# same numbers for many drones (and what-if positions) in a few numpy calls.  Every sum
# that decides a RED argmax is taken over the same elements in the same order as the
# per-drone form, so the floats agree bit for bit (tests/learning/test_vectorised.py
# steps the per-drone implementation beside this one).


def segment_sums(flat: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Sums of the consecutive segments of ``flat`` (``counts`` long, in order), each bit
    for bit ``np.sum`` of that segment alone, all segments at once."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.cumsum(counts) - counts
    return 0.0 + _pairwise(np.append(flat, 0.0), starts, counts)


def masked_row_sums(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Per row ``r``, ``np.sum(values[r][mask[r]])`` bit for bit: rows selected whole are
    summed as rows (numpy sums a row as it would the row alone), the others as segments."""
    # a C-ordered row: an F-ordered table (fancy indexing can return one) would be summed
    # down its columns, one element after the other, not pairwise
    values = np.ascontiguousarray(values)
    out = values.sum(axis=1)  # right for the whole rows; the others are replaced
    part = ~mask.all(axis=1)
    if part.any():
        out[part] = segment_sums(values[part][mask[part]], mask[part].sum(axis=1))
    return out


def _pairwise(flat: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """numpy's pairwise float64 summation of ``flat[s:s + n]`` for every (s, n), replayed
    on all segments together (``flat`` ends with one 0.0 that padding reads).

    numpy sums below 8 elements one after the other; up to 128, in eight running sums over
    blocks of 8, combined as ((0+1)+(2+3))+((4+5)+(6+7)), then the last ``n % 8`` one
    after the other; longer ones as the sum of two halves (the first a multiple of 8).
    A segment that has run out adds 0.0, which changes no sum.
    """
    out = np.zeros(len(counts))
    big = counts > 128
    if big.any():
        half = counts[big] // 2
        half -= half % 8
        out[big] = _pairwise(flat, starts[big], half) + \
            _pairwise(flat, starts[big] + half, counts[big] - half)
    small = np.flatnonzero(~big)
    n = counts[small]
    if not len(small) or not n.max():
        return out
    rows = np.repeat(np.arange(len(small)), n)
    cols = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    out[small] = _blocked_sums(rows, cols, flat[np.repeat(starts[small], n) + cols], n)
    return out


def _blocked_sums(rows: np.ndarray, cols: np.ndarray, items: np.ndarray, n: np.ndarray
                  ) -> np.ndarray:
    """numpy's pairwise sum of rows of at most 128 elements, all rows together:
    ``items[k]`` is element ``cols[k]`` of row ``rows[k]``, row ``r`` has ``n[r]``.

    Each row's whole blocks of 8 go left-aligned into the first ``width`` columns of a
    zero-padded table, its last ``n % 8`` (at most 7) into the columns after the one at
    ``width``; a 0.0 from the padding changes no sum.  numpy itself then does the rest:
    a row of whole blocks (at most 128) is summed in eight running sums combined as
    ((0+1)+(2+3))+((4+5)+(6+7)), exactly the first part; with that sum written at column
    ``width``, a row of at most 7 is summed one element after the other from 0.0, the
    tail (the 7th tail element, past that, is added by hand).  Three reductions instead
    of a dozen column operations per call (tests/learning/test_vectorised.py checks it
    against ``np.sum`` of every segment).
    """
    full = n - n % 8  # elements in whole blocks of 8 (0 below 8: all sequential)
    width = int(full.max(initial=0))
    side = width + 8  # blocks, the blocks' sum, 7 tail elements
    cut = full[rows]
    table = np.zeros((len(n), side))
    table.reshape(-1)[rows * side + np.where(cols < cut, cols, width + 1 + cols - cut)] = items
    table[:, width] = table[:, :width].sum(axis=1)
    return table[:, width:width + 7].sum(axis=1) + table[:, width + 7]


@functools.lru_cache(maxsize=64)
def _window_offsets(radius: int, side: int) -> np.ndarray:
    """Flat offsets of the (2r+1)^2 window, row-major, in a grid whose rows are ``side``
    long (read-only)."""
    r = np.arange(-radius, radius + 1)
    off = (r[:, None] * side + r[None, :]).reshape(-1)
    off.flags.writeable = False
    return off


def _padded(grid: np.ndarray, radius: int, fill: float) -> np.ndarray:
    """``grid`` with a border of ``radius`` cells of ``fill``, flattened (np.pad costs
    ten times more)."""
    m, n = grid.shape
    out = np.full((m + 2 * radius, n + 2 * radius), fill, dtype=grid.dtype)
    out[radius:radius + m, radius:radius + n] = grid
    return out.reshape(-1)


def _window_index(world: World, pos: np.ndarray, radius: int) -> np.ndarray:
    """Flat indices (R, L) into the ``radius``-padded grid of the windows around ``pos``."""
    side = world.config.grid[1] + 2 * radius
    centre = (pos[:, 0] + radius) * side + pos[:, 1] + radius
    return centre[:, None] + _window_offsets(radius, side)


def _window_values(world: World, pos: np.ndarray, radius: int, centre: np.ndarray | None,
                   offsets: np.ndarray | None = None) -> np.ndarray:
    """Cell values in the windows (0 outside the grid), or in the window cells of the
    symmetric selection ``offsets`` (indices into the row-major window); ``centre`` (NaN:
    keep) replaces the value of the window's own cell, the what-if of a fire at it."""
    cells = _window_index(world, pos, radius)
    vals = _padded(world.values, radius, 0.0)[cells if offsets is None else cells[:, offsets]]
    if centre is not None:
        mid = vals.shape[1] // 2
        vals[:, mid] = np.where(np.isnan(centre), vals[:, mid], centre)
    return vals


NO_DRONE = np.iinfo(np.int64).max


def team_owners(world: World, team: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cell, the nearest and second-nearest operational drone of ``team`` whose view
    holds the cell, as keys ``distance level * len(drones) + drone index`` that order by
    (distance, index) (``NO_DRONE``: none), and the nearest one's index (-1: none), on flat
    grids padded by the view range.  The first is ``responsibility``'s owner, the second
    the owner if the first steps aside;
    levels number ``_offsets(view_range, metric)``'s distinct values.  Cached with the
    world's per-step geometry."""
    g = world._geometry()
    key = ("owners", team)
    if key in g:
        return g[key]
    cfg = world.config
    r = cfg.view_range
    size = (cfg.grid[0] + 2 * r) * (cfg.grid[1] + 2 * r)
    first_key = np.full(size, NO_DRONE, dtype=np.int64)
    second_key = np.full(size, NO_DRONE, dtype=np.int64)
    first_who = np.full(size, -1, dtype=np.int64)
    members = np.flatnonzero(g["alive"] & (g["team"] == team))
    if len(members) and kernels.ENABLED:
        g[key] = _owners_kernel(world, members)
        return g[key]
    if len(members):
        level, n_levels = _levels(r, cfg.distance)
        inside = _padded(np.ones(cfg.grid, dtype=bool), r, False)
        cells = _window_index(world, g["pos"][members], r)
        keep = inside[cells] & (_offsets(r, cfg.distance).reshape(-1) <= r)[None, :]
        n_drones = len(world.drones)
        # one sortable integer per (cell, distance, drone): the order (cell, distance, index)
        keys = np.sort(((cells * n_levels + level) * n_drones + members[:, None])[keep])
        cell, rank = keys // (n_levels * n_drones), keys % (n_levels * n_drones)
        first = np.ones(len(cell), dtype=bool)
        first[1:] = cell[1:] != cell[:-1]
        second = np.zeros(len(cell), dtype=bool)
        second[1:] = first[:-1] & ~first[1:]
        first_key[cell[first]] = rank[first]
        second_key[cell[second]] = rank[second]
        first_who[cell[first]] = rank[first] % n_drones
    g[key] = (first_key, second_key, first_who)
    return g[key]


def _owners_kernel(world: World, members: np.ndarray) -> tuple[np.ndarray, ...]:
    """``team_owners``' grids from ``kernels.team_owners`` (the same integers)."""
    cfg = world.config
    r = cfg.view_range
    level, n_levels = _levels(r, cfg.distance)
    di, dj, in_view = _view_offsets(r, cfg.distance)
    return kernels.team_owners(cfg.grid[0], cfg.grid[1], r, world._geometry()["pos"], members,
                               level[in_view], n_levels, di[in_view], dj[in_view],
                               len(world.drones), NO_DRONE)


@functools.lru_cache(maxsize=64)
def _view_offsets(radius: int, metric: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row and column offsets of the (2r+1)^2 window, row-major, and which lie within
    ``radius`` under ``metric`` (the kernels' form of ``_offsets``; read-only)."""
    r = np.arange(-radius, radius + 1)
    di, dj = (a.reshape(-1) for a in np.meshgrid(r, r, indexing="ij"))
    in_view = _offsets(radius, metric).reshape(-1) <= radius
    for a in (di, dj, in_view):
        a.flags.writeable = False
    return di, dj, in_view


@functools.lru_cache(maxsize=64)
def _levels(radius: int, metric: str) -> tuple[np.ndarray, int]:
    """Rank of each window offset's distance among the distinct distances, and their count."""
    distinct, level = np.unique(_offsets(radius, metric).reshape(-1), return_inverse=True)
    level.flags.writeable = False
    return level, len(distinct)


def owner_grid(world: World, team: int) -> np.ndarray:
    """``responsibility`` from ``team_owners``: owner index per cell, -1 where none."""
    cfg = world.config
    r = cfg.view_range
    first = team_owners(world, team)[2].reshape(cfg.grid[0] + 2 * r, cfg.grid[1] + 2 * r)
    return first[r:r + cfg.grid[0], r:r + cfg.grid[1]]


def responsible_values(world: World, owners: tuple[np.ndarray, ...], drone: np.ndarray,
                       pos: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:
    """Per row, the alive value of the cells drone ``drone[row]`` (a ``world.drones``
    index) would be responsible for from ``pos[row]``, its teammates staying put
    (``learning.red``'s what-if of ``resp``); ``centre`` as in ``_window_values``."""
    if not len(drone):
        return np.zeros(0)
    cfg = world.config
    r = cfg.view_range
    n_drones = len(world.drones)
    if kernels.ENABLED:
        level, _ = _levels(r, cfg.distance)
        in_view = _view_offsets(r, cfg.distance)[2]
        return kernels.responsible_values(
            world.values, r, drone, pos, _centre_or_keep(centre, len(drone)),
            np.where(in_view, level, -1), n_drones, *owners)
    cells = _window_index(world, pos, r)
    level, _ = _levels(r, cfg.distance)
    mine_key = level[None, :] * n_drones + drone[:, None]
    first_key, second_key, first_who = owners
    aside = first_who[cells] == drone[:, None]  # the nearest is the drone itself: the next
    rival = np.where(aside, second_key[cells], first_key[cells])
    # (distance, index) below every other teammate's: resp's "nearer, ties to the lower index"
    mine = (_offsets(r, cfg.distance).reshape(-1) <= r)[None, :] & (mine_key < rival)
    vals = _padded(world.values, r, -1.0)[cells]  # -1 outside the grid
    if centre is not None:
        mid = vals.shape[1] // 2
        vals[:, mid] = np.where(np.isnan(centre), vals[:, mid], centre)
    contrib = np.where(mine & (vals > 0), vals, 0.0)
    return masked_row_sums(contrib, vals >= 0)


def danger_horizons(cfg: Any, rc: RewardConfig, battery: np.ndarray) -> np.ndarray:
    """``danger``'s move distance ``h`` for each battery (int64)."""
    if cfg.battery_drain > 0:
        steps = np.floor(battery / cfg.battery_drain)
    else:
        steps = np.full(len(battery), float(rc.danger_horizon))
    return np.maximum(0, np.minimum(rc.danger_horizon, steps)).astype(np.int64)


def kernel_geometry(world: World, rc: RewardConfig) -> tuple[Any, ...]:
    """The window tables ``kernels.greedy_picks`` reads: view range, distance levels of
    the view window (-1 past the view range), drone count, the danger diamond's offsets
    and their Manhattan and Euclidean lengths."""
    cfg = world.config
    r = cfg.view_range
    level, _ = _levels(r, cfg.distance)
    in_view = _view_offsets(r, cfg.distance)[2]
    big = rc.danger_horizon
    di, dj, diamond = _view_offsets(big, "manhattan")
    return (r, np.where(in_view, level, -1), len(world.drones), di[diamond], dj[diamond],
            _offsets(big, "manhattan").reshape(-1)[diamond],
            _offsets(big, "euclidean").reshape(-1)[diamond])


def danger_sums(world: World, rc: RewardConfig, pos: np.ndarray, battery: np.ndarray,
                payload: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:
    """``danger(...)[1].sum()`` of a RED drone at ``pos[row]`` with that battery and
    payload, for every row at once (``centre`` as in ``_window_values``)."""
    cfg = world.config
    if not len(pos):
        return np.zeros(0)
    armed = (battery > 0) & (payload > 0)
    h = danger_horizons(cfg, rc, battery)
    big = rc.danger_horizon
    if kernels.ENABLED and rc.xi == 1.0:  # x ** 1.0 is x: the kernel has no pow to match
        return kernels.danger_sums(world.values, pos, h, 1.0 - np.exp(-rc.mu * battery), armed,
                                   _centre_or_keep(centre, len(pos)),
                                   *kernel_geometry(world, rc)[3:], rc.epsilon)
    reach = _offsets(big, "manhattan").reshape(-1)
    diamond = np.flatnonzero(reach <= big)  # row-major, so the cells keep danger()'s order
    vals = _window_values(world, pos, big, centre, diamond)  # 0 outside: never selected
    reach = reach[diamond]
    sel = (reach[None, :] <= h[:, None]) & (vals > 0) & armed[:, None]
    counts = sel.sum(axis=1)
    rows = np.repeat(np.arange(len(pos)), counts)
    v = vals[sel]
    dist = np.broadcast_to(_offsets(big, "euclidean").reshape(-1)[diamond], sel.shape)[sel]
    w = (v / (dist + rc.epsilon)) ** rc.xi
    p0 = w / segment_sums(w, counts)[rows]
    p_attack = p0 * (1.0 - np.exp(-rc.mu * battery[rows]))
    return segment_sums(v * p_attack, counts)


def _centre_or_keep(centre: np.ndarray | None, rows: int) -> np.ndarray:
    """``centre`` for the kernels: NaN (keep the cell's value) on every row where None."""
    return np.full(rows, np.nan) if centre is None else np.asarray(centre, dtype=np.float64)
