"""BLUE policies under one interface, and one episode of play with any of them.

``policy.decide(env, obs, epsilon, rng)`` returns a :class:`Decision`: the catalogue index
of every alive BLUE drone, chosen inside the mask the environment enforces. The learners
(``LearnedPolicy`` over ``iql.IQL`` or ``qmix.QMIX``) and the baselines share it:

* ``RandomPolicy``: uniform over each drone's mask (the masked-random BLUE);
* ``GreedyPolicy``: engage the nearest immediate threat (an armed RED drone in fire range,
  else any RED drone in fire range), else move toward the most valuable threatened cell
  (the highest-valued alive cell next to an armed RED drone), else the no-op;
* the unconstrained variant is any of them on an environment made with ``norms=None``.

QMIX's HQ passes its greedy joint action to ``env.action_masks(suggestions)``; a drone runs
the suggestion when the returned mask allows it and chooses inside the returned mask
otherwise (rejected suggestion, or link down).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .iql import epsilon_greedy
from .world import BLUE, DIR_DELTA, RED, distance

POOLED_SIDE = 16  # the HQ state's grid is pooled to at most 16 x 16 cells per channel


@dataclass
class Decision:
    actions: dict[str, int]
    masks: dict[str, np.ndarray]  # the masks the actions were chosen under (enforced by step)
    q: np.ndarray | None = None  # the combined Q-values of the chosen actions (learners)
    suggestions: dict[str, int] = field(default_factory=dict)


def blue_agents(env) -> list[str]:
    return [a for a in env.possible_agents if env.world.by_id[a].team == BLUE]


def own_masks(env, obs: dict[str, Any], agents: list[str]) -> np.ndarray:
    """``(n, A)`` bool: each alive drone's mask from its observation; no-op only when down."""
    out = np.zeros((len(agents), len(env.catalogue)), dtype=bool)
    out[:, 0] = True
    for i, a in enumerate(agents):
        if a in obs:
            out[i] = obs[a]["action_mask"].astype(bool)
    return out


def obs_matrix(env, obs: dict[str, Any], agents: list[str]) -> np.ndarray:
    dim = env.observation_space(agents[0])["observation"].shape[0]
    out = np.zeros((len(agents), dim), dtype=np.float32)
    for i, a in enumerate(agents):
        if a in obs:
            out[i] = obs[a]["observation"]
    return out


def pooled_state(env) -> np.ndarray:
    """``env.state()`` with each grid channel block-averaged to at most 16 x 16 (so the
    mixer's hypernetworks stay small at 64 x 64 and 128 x 128), then ``t / T``."""
    state = env.state()
    m, n = env.config.grid
    channels = state[:-1].reshape(-1, m, n)
    bm, bn = -(-m // POOLED_SIDE), -(-n // POOLED_SIDE)
    padded = np.zeros((channels.shape[0], -(-m // bm) * bm, -(-n // bn) * bn), np.float32)
    padded[:, :m, :n] = channels
    c, pm, pn = padded.shape
    pooled = padded.reshape(c, pm // bm, bm, pn // bn, bn).mean(axis=(2, 4))
    return np.concatenate([pooled.reshape(-1), state[-1:]]).astype(np.float32)


def pooled_state_dim(grid: tuple[int, int], channels: int = 5) -> int:
    m, n = grid
    bm, bn = -(-m // POOLED_SIDE), -(-n // POOLED_SIDE)
    return channels * (-(-m // bm)) * (-(-n // bn)) + 1


# ---------------------------------------------------------------------- learners
class LearnedPolicy:
    """An IQL or QMIX learner acting in the environment (QMIX through HQ suggestions)."""

    def __init__(self, learner) -> None:
        self.learner = learner
        self.hq = learner.algo == "qmix"

    def decide(self, env, obs, epsilon: float, rng: np.random.Generator) -> Decision:
        agents = blue_agents(env)
        own = own_masks(env, obs, agents)
        choice, q = self.learner.act(obs_matrix(env, obs, agents), own, epsilon, rng)
        alive = [i for i, a in enumerate(agents) if a in env.agents]
        if not self.hq:
            masks = {agents[i]: own[i] for i in alive}
            actions = {agents[i]: int(choice[i]) for i in alive}
            return Decision(actions, masks, _chosen_q(q, actions, agents))
        suggestions = {agents[i]: int(choice[i]) for i in alive}
        final = {k: v.astype(bool) for k, v in env.action_masks(suggestions).items()}
        actions = {}
        for i in alive:
            a = agents[i]
            mask = final.get(a, own[i])
            pick = suggestions[a] if mask[suggestions[a]] else \
                int(epsilon_greedy(q[i:i + 1], mask[None], epsilon, rng)[0])
            actions[a] = pick
        masks = {agents[i]: final.get(agents[i], own[i]) for i in alive}
        return Decision(actions, masks, _chosen_q(q, actions, agents), suggestions)


def _chosen_q(q: np.ndarray, actions: dict[str, int], agents: list[str]) -> np.ndarray:
    index = {a: i for i, a in enumerate(agents)}
    return np.array([q[index[a], k] for a, k in actions.items()], dtype=np.float64)


# --------------------------------------------------------------------- baselines
class RandomPolicy:
    """Masked-random BLUE: uniform over each drone's own mask."""

    def decide(self, env, obs, epsilon: float, rng: np.random.Generator) -> Decision:
        agents = [a for a in blue_agents(env) if a in env.agents]
        masks = {a: obs[a]["action_mask"].astype(bool) for a in agents}
        actions = {a: int(rng.choice(np.flatnonzero(masks[a]))) for a in agents}
        return Decision(actions, masks)


class GreedyPolicy:
    """The greedy heuristic BLUE (module docstring); it reads the world's public state."""

    def decide(self, env, obs, epsilon: float, rng: np.random.Generator) -> Decision:
        w, cat = env.world, env.catalogue
        agents = [a for a in blue_agents(env) if a in env.agents]
        masks = {a: obs[a]["action_mask"].astype(bool) for a in agents}
        goal = threatened_cell(w)
        actions = {}
        for a in agents:
            d, mask = w.by_id[a], masks[a]
            entries = cat.actions(w, d)
            engage = engage_index(w, d, entries, mask)
            actions[a] = engage if engage is not None else move_toward(w, d, goal, mask)
        return Decision(actions, masks)


def engage_index(world, drone, entries, mask) -> int | None:
    """The allowed fire-at-drone entry at the nearest RED target, armed ones first."""
    best, best_key = None, None
    for k, act in enumerate(entries):
        if act is None or act.kind != "fire_drone" or not mask[k]:
            continue
        target = world.by_id[act.arg]
        if target.team != RED or not target.alive:
            continue
        key = (target.payload <= 0,
               float(distance(np.array(target.pos), np.array(drone.pos), world.config.distance)))
        if best_key is None or key < best_key:
            best, best_key = k, key
    return best


def threatened_cell(world) -> tuple[int, int] | None:
    """The highest-valued alive cell within fire range of an armed RED drone."""
    values = world.values
    m, n = world.config.grid
    best, best_value = None, 0.0
    reach = world.config.fire_range
    for r in world.alive(RED):
        if r.payload <= 0:
            continue
        i0, j0 = r.pos
        for i in range(max(0, i0 - reach), min(m, i0 + reach + 1)):
            for j in range(max(0, j0 - reach), min(n, j0 + reach + 1)):
                if values[i, j] > best_value:
                    best, best_value = (i, j), float(values[i, j])
    return best


def move_toward(world, drone, goal, mask) -> int:
    """The allowed move that brings the drone closest to ``goal`` (no-op if none helps)."""
    if goal is None:
        return 0
    metric = world.config.distance
    here = float(distance(np.array(drone.pos), np.array(goal), metric))
    best, best_dist = 0, here
    for k, direction in enumerate(DIR_DELTA, start=1):
        if not mask[k]:
            continue
        di, dj = DIR_DELTA[direction]
        cell = np.array([drone.pos[0] + di, drone.pos[1] + dj])
        dist = float(distance(cell, np.array(goal), metric))
        if dist < best_dist:
            best, best_dist = k, dist
    return best


BASELINES = {"random": RandomPolicy, "greedy": GreedyPolicy}


# ------------------------------------------------------------------- one episode
@dataclass
class EpisodeResult:
    metrics: dict[str, Any]
    steps: int
    seconds: float
    mask_s: float
    action_entropy: float
    mean_q: float | None
    episode: dict[str, np.ndarray] | None  # the replay-buffer record (when recorded)


def play_episode(env, policy, seed: int, epsilon: float, rng: np.random.Generator,
                 record: bool = False, on_step=None) -> EpisodeResult:
    """One episode from ``env.reset(seed=seed)``; with ``record`` the arrays of
    ``learning.replay`` for the learners. ``on_step(env, decision)`` runs before each step
    (the audit of ``guardian evaluate --audit``)."""
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    agents = blue_agents(env)
    rec = _Recorder(env, agents) if record else None
    counts = np.zeros(len(env.catalogue), dtype=np.int64)
    qs: list[np.ndarray] = []
    if rec:
        rec.observe(env, obs)
    while env.agents:
        decision = policy.decide(env, obs, epsilon, rng)
        if on_step is not None:
            on_step(env, decision)
        rejected_before = env.metrics.rejected_suggestions
        obs, rewards, terms, truncs, infos = env.step(decision.actions)
        for k in decision.actions.values():
            counts[k] += 1
        if decision.q is not None and len(decision.q):
            qs.append(decision.q)
        if rec:
            rec.step(env, obs, decision, rewards, terms, truncs, infos,
                     env.metrics.rejected_suggestions - rejected_before)
    seconds = time.perf_counter() - t0
    freq = counts[counts > 0] / max(counts.sum(), 1)
    return EpisodeResult(env.episode_metrics(), env.metrics.steps, seconds,
                         env.timings["mask_s"], float(-(freq * np.log(freq)).sum()),
                         float(np.concatenate(qs).mean()) if qs else None,
                         rec.arrays() if rec else None)


class _Recorder:
    """Collects one episode in the replay buffer's layout."""

    def __init__(self, env, agents: list[str]) -> None:
        self.agents = agents
        self.lists: dict[str, list] = {k: [] for k in ("obs", "state", "avail", "acted",
                                                       "actions", "reward", "comply", "alive",
                                                       "done", "team_comply", "terminated")}

    def observe(self, env, obs) -> None:
        self.lists["obs"].append(obs_matrix(env, obs, self.agents).astype(np.float16))
        self.lists["state"].append(pooled_state(env).astype(np.float16))
        self.lists["avail"].append(own_masks(env, obs, self.agents))

    def step(self, env, obs, decision: Decision, rewards, terms, truncs, infos,
             rejected: int) -> None:
        n, n_actions = len(self.agents), len(env.catalogue)
        acted = np.zeros((n, n_actions), dtype=bool)
        acted[:, 0] = True
        actions = np.zeros(n, dtype=np.int64)
        reward, comply = np.zeros(n, np.float32), np.zeros(n, np.float32)
        alive, done = np.zeros(n, bool), np.zeros(n, bool)
        for i, a in enumerate(self.agents):
            if a not in decision.actions:
                continue
            acted[i], actions[i], alive[i] = decision.masks[a], decision.actions[a], True
            reward[i] = rewards.get(a, 0.0)
            comply[i] = -float(infos[a]["masked_out"]) - float(infos[a]["forced_noop"])
            done[i] = bool(terms.get(a, False))
        terminated = bool(terms) and all(terms.values()) and not any(truncs.values())
        for key, value in (("acted", acted), ("actions", actions), ("reward", reward),
                           ("comply", comply), ("alive", alive), ("done", done),
                           ("team_comply", np.float32(comply.sum() - rejected)),
                           ("terminated", terminated)):
            self.lists[key].append(value)
        self.observe(env, obs)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.stack(v) if isinstance(v[0], np.ndarray) else np.array(v)
                for k, v in self.lists.items()}
