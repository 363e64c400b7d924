"""RED baselines (seed section 5.4.5): non-learning, no norms, perfect communication.

``random``
    Uniform over the drone's physically valid actions (C.1.5), friendly targets excluded
    (C.4.2: drones do not attack their own team).
``greedy``
    The one-step argmax of the drone's own C.2.7.3 reward (``learning.rewards``, with the
    destroyed-value term ``omega``): every physically valid, non-friendly action is scored
    by the reward terms it changes, the others doing nothing, and the best is taken (ties:
    the first in ``World.valid_actions`` order, so no randomness).  The terms: the kill
    bonus of a shot that downs its target, the ammunition cost, ``omega`` times the value
    of the own cell fired at, the value of the cells the drone would be responsible for
    from its next cell, and its threat term from there with the payload and battery it
    would have.  A shot's gains are weighted by its success probability (1, or 0.5 under
    the uniform and normal outcome modes).  Battery drain and survival are the same for
    every action and drop out.  C.2.7 pays nothing for a CCTV, so the argmax never fires
    at one.
``priority``
    The earlier heuristic, kept as a named baseline, in this priority order:
    fire at the in-range BLUE drone with the highest cost (ties: nearest, then lowest index);
    fire at its own cell if the cell's value is at least ``greedy_fire_fraction`` of the best
    alive value within view (it sits on a target worth the shot); fire at an in-range CCTV;
    otherwise move one step toward the alive cell maximising ``v / (distance + epsilon)``
    within view range (the base attack probability of C.2.7.5), preferring moves that
    shorten the distance most; no-op if nothing applies.
"""

from __future__ import annotations

import functools
from dataclasses import replace
from typing import Callable

import numpy as np

from .rewards import RewardConfig, _offsets, _window, danger
from .world import BLUE, DIRECTIONS, NOOP, Action, Drone, World, distance

Policy = Callable[[World, Drone, np.random.Generator], Action]


def _hostile(world: World, d: Drone, acts: list[Action]) -> list[Action]:
    out = []
    for a in acts:
        if a.kind == "fire_drone" and world.by_id[a.arg or ""].team == d.team:
            continue
        if a.kind == "fire_cctv" and d.team == BLUE:
            continue
        out.append(a)
    return out


def random_policy(world: World, d: Drone, rng: np.random.Generator) -> Action:
    acts = _hostile(world, d, world.valid_actions(d))
    return acts[int(rng.integers(len(acts)))]


def _hit_probability(world: World) -> float:
    return 1.0 if world.config.outcome == "deterministic" else 0.5


def _rivals(world: World, d: Drone) -> tuple[np.ndarray, np.ndarray]:
    """Positions of the operational teammates that could be nearer than ``d`` to a cell in
    its view (within Chebyshev 2r + 1 of it, a bound for every metric), and whether each
    has a lower index (``resp`` ties go to the lower index)."""
    k = world.index[d.id]
    mates = [m for m in world.alive(d.team) if m is not d
             and max(abs(m.pos[0] - d.pos[0]), abs(m.pos[1] - d.pos[1])) <= 2 * d.view_range + 1]
    pos = np.array([m.pos for m in mates], dtype=np.int64).reshape(-1, 2)
    lower = np.array([world.index[m.id] < k for m in mates], dtype=bool)
    return pos, lower


def _responsible_value(world: World, d: Drone, pos: tuple[int, int], values: np.ndarray,
                       rivals: tuple[np.ndarray, np.ndarray]) -> float:
    """Alive value of the cells ``d`` would be responsible for from ``pos`` (``resp``:
    within view, nearer than every other operational teammate; ties to the lower index)."""
    r = d.view_range
    g, o = _window(pos, r, world.config.grid)
    own = _offsets(r, world.config.distance)[o]
    mine = own <= r
    mates, lower = rivals
    if len(mates):
        ii, jj = np.meshgrid(np.arange(g[0].start, g[0].stop),
                             np.arange(g[1].start, g[1].stop), indexing="ij")
        cells = np.stack([ii, jj], -1)
        dm = distance(cells[None], mates[:, None, None, :], world.config.distance)
        beaten = (dm < own) | ((dm == own) & lower[:, None, None])
        mine &= ~beaten.any(axis=0)
    vals = values[g]
    return float(np.where(mine & (vals > 0), vals, 0.0).sum())


def action_value(world: World, d: Drone, a: Action, rc: RewardConfig,
                 rivals: tuple[np.ndarray, np.ndarray] | None = None) -> float:
    """The part of ``d``'s C.2.7.3 reward that action ``a`` changes, the others idle."""
    rivals = _rivals(world, d) if rivals is None else rivals
    cfg = world.config
    p_hit = _hit_probability(world)
    value = 0.0
    pos, payload, values = d.pos, d.payload, world.values
    if a.kind.startswith("fire"):
        value -= rc.zeta * rc.kappa
        payload -= 1
    if a.kind == "fire_drone":
        e = world.by_id[a.arg or ""]
        if e.battery - cfg.hit_damage - cfg.battery_drain <= 0:
            value += p_hit * rc.alpha * e.cost
    elif a.kind == "fire_cell":
        value += p_hit * rc.omega * float(world.values[pos])
        values = world.values.copy()
        values[pos] = values[pos] * (1.0 - p_hit)
    elif a.kind == "move":
        pos = world.move_target(d, a.arg or "") or pos
    value += rc.rho * _responsible_value(world, d, pos, values, rivals)
    after = replace(d, pos=pos, payload=payload, battery=max(d.battery - cfg.battery_drain, 0.0))
    value += rc.phi * float(danger(world, after, rc, values)[1].sum())
    return value


def greedy_policy(world: World, d: Drone, rng: np.random.Generator,
                  rewards: RewardConfig | None = None) -> Action:
    """Argmax of :func:`action_value` over the valid non-friendly actions (see above)."""
    if not d.alive:
        return NOOP
    rc = rewards or RewardConfig()
    acts = _hostile(world, d, world.valid_actions(d))
    rivals = _rivals(world, d)
    scores = [action_value(world, d, a, rc, rivals) for a in acts]
    return acts[int(np.argmax(scores))]


def priority_policy(world: World, d: Drone, rng: np.random.Generator,
                    fire_fraction: float = 0.8, epsilon: float = 1e-3) -> Action:
    if not d.alive:
        return NOOP
    acts = _hostile(world, d, world.valid_actions(d))
    fire_d = [a for a in acts if a.kind == "fire_drone"]
    if fire_d:
        dd = world.pairwise()[world.index[d.id]]
        return min(fire_d, key=lambda a: (-world.by_id[a.arg or ""].cost,
                                          dd[world.index[a.arg or ""]],
                                          world.index[a.arg or ""]))
    r = d.view_range
    g, o = _window(d.pos, r, world.config.grid)
    vals = world.values[g]
    best_val = float(vals.max()) if vals.size else 0.0
    here = float(world.values[d.pos])
    if Action("fire_cell") in acts and here > 0 and here >= fire_fraction * best_val:
        return Action("fire_cell")
    fire_c = [a for a in acts if a.kind == "fire_cctv"]
    if fire_c:
        return fire_c[0]
    dist = _offsets(r, world.config.distance)[o]
    score = np.where((vals > 0) & (dist <= r), vals / (dist + epsilon), -np.inf)
    score[d.pos[0] - g[0].start, d.pos[1] - g[1].start] = -np.inf  # not worth the shot
    k = int(np.argmax(score))
    if not np.isfinite(score.flat[k]):
        return NOOP
    gi, gj = np.unravel_index(k, score.shape)
    goal = (int(gi) + g[0].start, int(gj) + g[1].start)
    moves = [a for a in acts if a.kind == "move"]
    if not moves:
        return NOOP

    def gain(a: Action) -> tuple[int, int]:
        tgt = world.move_target(d, a.arg or "")
        assert tgt is not None
        return (abs(goal[0] - tgt[0]) + abs(goal[1] - tgt[1]), DIRECTIONS.index(a.arg or "up"))

    return min(moves, key=gain)


POLICIES: dict[str, Policy] = {"random": random_policy, "greedy": greedy_policy,
                               "priority": priority_policy}


def get_policy(name: str, rewards: RewardConfig | None = None) -> Policy:
    """The named RED policy; ``greedy`` maximises the reward with these coefficients."""
    try:
        policy = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown red_policy {name!r}: use one of {sorted(POLICIES)} or "
                         f"'external'") from None
    if policy is greedy_policy and rewards is not None:
        return functools.partial(greedy_policy, rewards=rewards)
    return policy
