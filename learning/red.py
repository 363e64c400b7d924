"""RED baselines (seed section 5.4.5): non-learning, no norms, perfect communication.

``random``
    Uniform over the drone's physically valid actions (C.1.5), friendly targets excluded
    (C.4.2: drones do not attack their own team).
``greedy``
    A hard-coded one-step maximiser of RED's objective, in this priority order:
    fire at the in-range BLUE drone with the highest cost (ties: nearest, then lowest index);
    fire at its own cell if the cell's value is at least ``greedy_fire_fraction`` of the best
    alive value within view (it sits on a target worth the shot); fire at an in-range CCTV;
    otherwise move one step toward the alive cell maximising ``v / (distance + epsilon)``
    within view range (the base attack probability of C.2.7.5), preferring moves that
    shorten the distance most; no-op if nothing applies.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .rewards import _offsets, _window
from .world import BLUE, DIRECTIONS, NOOP, Action, Drone, World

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


def greedy_policy(world: World, d: Drone, rng: np.random.Generator,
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


POLICIES: dict[str, Policy] = {"random": random_policy, "greedy": greedy_policy}


def get_policy(name: str) -> Policy:
    try:
        return POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown red_policy {name!r}: use one of {sorted(POLICIES)} or "
                         f"'external'") from None
