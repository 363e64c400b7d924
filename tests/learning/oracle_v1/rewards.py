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
    rewards: dict[str, float] = {}
    alive_vals = np.where(world.values > 0, world.values, 0.0).reshape(-1)
    protected = np.zeros(len(world.drones) + 1)
    for team in (BLUE, RED):
        own = responsibility(world, team).reshape(-1)
        protected += np.bincount(own + 1, weights=alive_vals, minlength=len(world.drones) + 1)
    threat_cache: dict[str, float] = {}

    def threat(e: Drone) -> float:
        if e.id not in threat_cache:
            threat_cache[e.id] = threat_term(world, e, rc)
        return threat_cache[e.id]

    red_alive = world.alive(RED)
    for k, d in enumerate(world.drones):
        if d.id not in acting:
            continue
        r = rc.alpha * kill_credit(world, ev, d.id)
        r -= rc.beta * ev.battery_drained.get(d.id, 0.0)
        r -= rc.zeta * (1.0 if d.id in ev.fired else 0.0) * rc.kappa
        r += rc.delta * (1.0 if d.alive else 0.0) * rc.sigma
        r += rc.rho * float(protected[k + 1])
        if d.team == BLUE:
            if d.alive:
                r -= rc.phi * sum(threat(e) for e in red_alive)
        else:
            r += rc.phi * threat(d)
            r += rc.omega * destroyed_value(ev, d.id)
        rewards[d.id] = float(r)
        d.reward += float(r)
    return rewards
