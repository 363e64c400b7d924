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

from . import kernels
from .rewards import (RewardConfig, _offsets, _window, danger, danger_horizons, danger_sums,
                      kernel_geometry, responsible_values, team_owners)
from .world import BLUE, DIRECTIONS, NOOP, RED, Action, Drone, World, distance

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
    return greedy_actions(world, [d], rewards)[0]


def greedy_actions(world: World, drones: list[Drone], rewards: RewardConfig | None = None
                   ) -> list[Action]:
    """:func:`greedy_policy` of several drones of one state at once, vectorised: every
    candidate action of every drone is scored in one table (``_GreedyTable``) with the
    floats :func:`action_value` gives, and the first best of each row is taken; with
    numba, ``kernels.greedy_picks`` does the same in one compiled loop."""
    live = [d for d in drones if d.alive]
    if not live:
        return [NOOP for _ in drones]
    rc = rewards or RewardConfig()
    if kernels.ENABLED and rc.xi == 1.0:  # the kernel has no pow to match numpy's
        picks = _kernel_best(world, live, rc)
    else:
        picks = _GreedyTable(world, live, rc).best()
    chosen = dict(zip((d.id for d in live), picks))
    return [chosen.get(d.id, NOOP) for d in drones]


def _kernel_best(world: World, drones: list[Drone], rc: RewardConfig) -> list[Action]:
    """``_GreedyTable.best`` by ``kernels.greedy_picks`` (the same floats, one loop)."""
    kinds, targets, _ = kernel_scores(world, drones, rc)
    out = []
    for kind, target in zip(kinds.tolist(), targets.tolist()):
        if kind == 0:
            out.append(NOOP)
        elif kind <= len(DIRECTIONS):
            out.append(Action("move", DIRECTIONS[kind - 1]))
        elif kind == 5:
            out.append(Action("fire_drone", world.drones[target].id))
        elif kind == 6:
            out.append(Action("fire_cctv", world.cctvs[target].id))
        else:
            out.append(Action("fire_cell"))
    return out


def kernel_scores(world: World, drones: list[Drone], rc: RewardConfig
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``kernels.greedy_picks`` of the operational ``drones``: per drone the kind of the
    best action, its target and its score (the maximum of ``_GreedyTable``'s row)."""
    cfg, g = world.config, world._geometry()
    k = np.array([world.index[d.id] for d in drones], dtype=np.int64)
    payload = np.array([d.payload for d in drones], dtype=np.int64)
    after = np.maximum(np.array([d.battery for d in drones], dtype=np.float64)
                       - cfg.battery_drain, 0.0)
    teams = g["team"][k]
    owners = {team: team_owners(world, team) for team in set(teams.tolist())}
    blue_owners = owners.get(BLUE) or next(iter(owners.values()))
    world_arrays = (world.values, g["occ"], g["occ_team"], cfg.stacking == "opponents", g["dd"],
                    g["dc"].reshape(len(world.drones), -1), g["alive"], g["team"],
                    np.array([d.battery for d in world.drones], dtype=np.float64),
                    np.array([d.cost for d in world.drones], dtype=np.float64), g["calive"])
    rows = (k, g["pos"][k], teams, payload, after, danger_horizons(cfg, rc, after),
            1.0 - np.exp(-rc.mu * after),
            np.array([d.fire_range for d in drones], dtype=np.float64))
    coefficients = (_hit_probability(world), rc.alpha, rc.zeta * rc.kappa, rc.omega, rc.rho,
                    rc.phi, rc.epsilon, float(cfg.hit_damage), float(cfg.battery_drain))
    return kernels.greedy_picks(world_arrays, rows, coefficients, blue_owners,
                                owners.get(RED, blue_owners), kernel_geometry(world, rc))


class _GreedyTable:
    """Scores of the columns noop, up, down, left, right, fire at the k-th hostile drone
    in range (nearest first), fire at the nearest CCTV in range, fire at the own cell, for
    each drone (a row); -inf where the action is not valid.  The column order is
    ``World.valid_actions``' order, so the first maximum is the per-drone argmax's."""

    def __init__(self, world: World, drones: list[Drone], rc: RewardConfig) -> None:
        self.world, self.drones, self.rc = world, drones, rc
        cfg, g = world.config, world._geometry()
        self.k = np.array([world.index[d.id] for d in drones], dtype=np.int64)
        self.pos = g["pos"][self.k]
        self.battery = np.array([d.battery for d in drones], dtype=np.float64)
        self.payload = np.array([d.payload for d in drones], dtype=np.int64)
        self.armed = self.payload > 0
        self.after = np.maximum(self.battery - cfg.battery_drain, 0.0)
        self.p_hit = _hit_probability(world)
        self.teams = np.array([d.team for d in drones], dtype=np.int64)
        self.owners = {team: team_owners(world, team) for team in set(self.teams.tolist())}

    def _parts(self, rows: np.ndarray, pos: np.ndarray, payload: np.ndarray,
               centre: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``rho * resp`` and ``phi * threat`` of drones ``rows`` (indices into the table)
        from ``pos`` with ``payload``; ``centre``: their own cell's value instead."""
        rc = self.rc
        resp = np.zeros(len(rows))
        for team, owners in self.owners.items():
            sub = np.flatnonzero(self.teams[rows] == team)
            resp[sub] = responsible_values(self.world, owners, self.k[rows[sub]], pos[sub],
                                           None if centre is None else centre[sub])
        threat = danger_sums(self.world, rc, pos, self.after[rows], payload, centre)
        return rc.rho * resp, rc.phi * threat

    def best(self) -> list[Action]:
        table, victims, cams = self.scores()
        world = self.world
        pick = np.argmax(table, axis=1).tolist()
        out = []
        for row, col in enumerate(pick):
            if col == 0:
                out.append(NOOP)
            elif col <= len(DIRECTIONS):
                out.append(Action("move", DIRECTIONS[col - 1]))
            elif col == table.shape[1] - 1:
                out.append(Action("fire_cell"))
            elif col == table.shape[1] - 2:
                out.append(Action("fire_cctv", world.cctvs[cams[row]].id))
            else:
                victim = victims[row, col - 1 - len(DIRECTIONS)]
                out.append(Action("fire_drone", world.drones[victim].id))
        return out

    def scores(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The table, the drone targeted by each fire-at-drone column and the CCTV of
        each row (-1: none)."""
        world, rc = self.world, self.rc
        n = len(self.drones)
        everyone = np.arange(n)
        zero = np.zeros(n)
        shot = zero - rc.zeta * rc.kappa
        targets, legal = zip(*world.move_targets(self.pos, self.teams))
        here = world.values[self.pos[:, 0], self.pos[:, 1]]
        fires = np.flatnonzero(self.armed & (here > 0))
        moving = [np.flatnonzero(ok) for ok in legal]
        # one batch of what-ifs: stay, each legal move, fire at the own cell
        rows = np.concatenate([everyone, *moving, fires])
        pos = np.concatenate([self.pos, *(t[m] for t, m in zip(targets, moving)), self.pos[fires]])
        payload = np.concatenate([self.payload[rows[:len(rows) - len(fires)]],
                                  self.payload[fires] - 1])
        centre = np.full(len(rows), np.nan)
        centre[len(rows) - len(fires):] = here[fires] * (1.0 - self.p_hit)
        resp_all, threat_all = self._parts(rows, pos, payload, centre)
        bounds = np.cumsum([n, *(len(m) for m in moving)])
        resp_parts, threat_parts = np.split(resp_all, bounds), np.split(threat_all, bounds)
        stay_resp, stay_threat = resp_parts[0], threat_parts[0]
        # a shot changes only the payload: the threat goes once the last one is spent
        spent_threat = np.where(self.payload - 1 > 0, stay_threat, 0.0)
        columns = [zero + stay_resp + stay_threat]
        for m, resp, threat in zip(moving, resp_parts[1:5], threat_parts[1:5]):
            col = np.full(n, -np.inf)
            col[m] = zero[m] + resp + threat
            columns.append(col)
        fire_d, victims = self._fire_drone_columns(stay_resp, spent_threat)
        cams = self._nearest_cctv()
        spent = shot + stay_resp + spent_threat
        cell = np.full(n, -np.inf)
        cell[fires] = shot[fires] + self.p_hit * rc.omega * here[fires] + resp_parts[5] \
            + threat_parts[5]
        cctv = np.where(self.armed & (cams >= 0) & (self.teams != BLUE), spent, -np.inf)
        table = np.column_stack(columns + [fire_d, cctv, cell])  # BLUE spares its own CCTVs
        return table, victims, cams

    def _fire_drone_columns(self, resp: np.ndarray, threat: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
        """Scores of the shots at hostile drones in range, nearest first (ties by index),
        and the target of each column (``world.drones`` index); ``resp`` and ``threat``
        are the drone's parts after a shot."""
        world, rc, cfg = self.world, self.rc, self.world.config
        g = world._geometry()
        teams = np.array([d.team for d in self.drones])
        fr = np.array([d.fire_range for d in self.drones], dtype=np.float64)
        dist = g["dd"][self.k]
        hostile = g["alive"][None, :] & (g["team"][None, :] != teams[:, None])
        within = hostile & (dist <= fr[:, None]) & self.armed[:, None]
        width = int(within.sum(axis=1).max(initial=0))
        if not width:
            return np.zeros((len(self.k), 0)), np.zeros((len(self.k), 0), dtype=np.int64)
        order = np.argsort(np.where(within, dist, np.inf), axis=1, kind="stable")[:, :width]
        valid = np.take_along_axis(within, order, axis=1)
        battery = np.array([d.battery for d in world.drones], dtype=np.float64)
        cost = np.array([d.cost for d in world.drones], dtype=np.float64)
        killed = battery[order] - cfg.hit_damage - cfg.battery_drain <= 0
        start = (np.zeros(len(self.k)) - rc.zeta * rc.kappa)[:, None]
        gain = np.where(killed, start + self.p_hit * rc.alpha * cost[order], start)
        scores = gain + resp[:, None] + threat[:, None]
        return np.where(valid, scores, -np.inf), order

    def _nearest_cctv(self) -> np.ndarray:
        """Index of the nearest alive CCTV within fire range per row (-1: none)."""
        world = self.world
        g = world._geometry()
        if not world.cctvs:
            return np.full(len(self.k), -1)
        fr = np.array([d.fire_range for d in self.drones], dtype=np.float64)
        dist = np.where(g["calive"][None, :], g["dc"][self.k], np.inf)
        near = np.argmin(dist, axis=1)  # first of equals: the lowest index, as nearest-first
        ok = dist[np.arange(len(near)), near] <= fr
        return np.where(ok, near, -1)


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
