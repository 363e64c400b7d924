"""GUARDIAN: city defence by norm-compliant BLUE drones against an unconstrained RED swarm.

=====================  ==============================================================
Import                 ``import learning; env = learning.parallel_env(grid=64, blue=16)``
Actions                Discrete (fixed catalogue of concurrent action sets)
Parallel API           yes (``learning.env(**config)`` is the AEC version)
Agents                 ``b1 .. bn`` (BLUE drones); ``r1 .. rm`` too with
                       ``red_policy="external"``
Action shape           ``(1,)``: an index into the catalogue (``learning.masks``)
Observation            ``{"observation": float32 vector, "action_mask": int8 vector}``
State                  float32 vector of the whole grid (``env.state()``), for QMIX
Render                 ``render_mode="rgb_array"``: an (H, W, 3) uint8 image
Version                ``guardian_v1``
=====================  ==============================================================

A ``grid`` (M x N) city whose cells carry values ``Uniform(v_min, v_max)``; some cells are
civilian areas.  BLUE drones defend it, assisted by fixed CCTV cameras; RED drones attack it
(fire at cells) and BLUE.  BLUE's actions are masked by a rule set of deontic norms
(``norms/guardian.norms`` by default): an action is available iff it is the concurrent action
set of a feasible status set of the drone (seed Definition 4.1).  An episode ends when all
RED drones are down (BLUE wins), all BLUE drones are down, or after ``max_steps``.

Observation space
-----------------
``observation`` concatenates (all in [0, 1]):

* an egocentric window of side ``2 * view_range + 1`` around the drone, channel-major, with
  channels: cell value / v_max, civilian area, alive cell, own-team drone, enemy drone,
  alive CCTV, outside the grid, battery / B0 and payload / p0 of the drone in the cell.  Drones and CCTVs appear only within view range (C.1.3);
  the map itself (values, civilian areas) is known.
* ``[row / (M-1), col / (N-1), battery / B0, payload / p0, comm link up, t / max_steps]``.

``action_mask`` is int8 over the catalogue (1 = allowed).  The mask of an agent at the
start of a step is the one of the observation; ``env.action_masks(suggestions)`` can
narrow it by HQ suggestions for the coming step.

Action space
------------
``Discrete(5 + K + K_c + 1)``: no-op, move up/down/left/right, fire at the k-th drone in
fire range (nearest first), fire at the k-th CCTV in fire range, fire at the own cell.
With the defaults (Chebyshev fire range 1, 3 CCTVs) that is 5 + 8 + 3 + 1 = 17 entries.
A masked-out action sent to ``step`` is never executed: it becomes a no-op and is counted
(``info["masked_out"]``); an action whose physical precondition fails also becomes a no-op.

Rewards
-------
Seed section 5.4.3 per drone (``learning.rewards``): kill bonus, battery and ammunition
costs, survival bonus, value of the cells the drone is responsible for, and the threat term
with the attack-probability model of C.2.7.4-5.  All coefficients are in ``rewards=``.

Arguments
---------
``grid`` (int or (M, N), 64), ``blue`` (16), ``red`` (defaults to ``blue``, or use
``ratio="B:R"``), ``norms`` (``"norms/guardian.norms"``; ``None`` = unconstrained),
``norm_subset`` (e.g. ``[1, 2, 3, 4]``), ``params`` (norm params such as
``{"lambda": 1.1}``), ``mask_path`` (``"auto"`` | ``"fast"`` | ``"clingo"``),
``red_policy`` (``"greedy"`` | ``"priority"`` | ``"random"`` | ``"external"``),
``max_steps`` (200), ``p_comm`` (BLUE link reliability, 0.8), ``p_comm_red`` (1.0),
``seed``, ``rewards`` (coefficient dict), ``render_mode``, ``norm_activity`` (count the
norms' activity, True; False saves its evaluation), and every field of
:class:`learning.world.WorldConfig` (``v_min``, ``v_max``, ``civilian_fraction``,
``civilian_mask``, ``n_cctv``, ``view_range``, ``fire_range``, ``battery``,
``battery_drain``, ``payload``, ``hit_damage``, ``outcome``, ``distance``, ``stacking``).

Version history
---------------
* v0: first release.
* v1: norms 2 and 5-8 anchored on the target's cell (they bind in play); kill bonus and
  payload efficiency count opposing-team victims once; threat term over all alive RED;
  battery term is drain only; RED's reward includes destroyed value and ``greedy`` is its
  one-step argmax; payload and battery channels; HQ suggestions narrow masks only under a
  norm that obliges following the HQ; no fire at BLUE's own CCTVs.  Seeded trajectories
  differ from v0 (docs/environment.md, version history).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping, Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from . import kernels
from .facts import action_term, state_facts
from .masks import DEFAULT_NORMS, Catalogue, MaskResult, NormMasks
from .metrics import ENGAGEMENT_NORMS, EpisodeMetrics
from .red import get_policy, greedy_actions
from .rewards import RewardConfig, step_rewards
from .world import BLUE, DIRECTIONS, NOOP, RED, Action, Drone, World, WorldConfig

N_CHANNELS = 9
N_SELF = 6


def _parse_ratio(ratio: str | float | None) -> float | None:
    """BLUE / RED from ``"B:R"`` or a number; both sides positive and finite."""
    if ratio is None:
        return None
    if isinstance(ratio, str):
        b, sep, r = ratio.partition(":")
        try:
            q = float(b) / float(r) if sep and float(b) > 0 and float(r) > 0 else -1.0
        except (ValueError, ZeroDivisionError):
            q = -1.0
        if not (q > 0 and np.isfinite(q)):
            raise ValueError(f"ratio must look like '2:1' with both sides positive, got {ratio!r}")
        return q
    if isinstance(ratio, bool) or not isinstance(ratio, (int, float, np.integer, np.floating)) \
            or not (float(ratio) > 0 and np.isfinite(float(ratio))):
        raise ValueError(f"ratio must be a positive number or 'B:R', got {ratio!r}")
    return float(ratio)


def _integer(value: Any, name: str) -> int:
    """An integral number as an int; anything else (strings, bools, 1.7) is refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)) or not float(value).is_integer():
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _parse_grid(grid: Any) -> tuple[int, int]:
    """``N`` or ``(M, N)``: a string such as ``"64"`` is refused, not read as ``(6, 4)``."""
    if isinstance(grid, (str, bytes)):
        raise ValueError(f"grid must be an int N or a pair (M, N), got the string {grid!r}")
    if isinstance(grid, (int, float, np.integer, np.floating, bool, np.bool_)):
        side = _integer(grid, "grid")
        return (side, side)
    try:
        cells = tuple(grid)
    except TypeError:
        raise ValueError(f"grid must be an int N or a pair (M, N), got {grid!r}") from None
    if len(cells) != 2:
        raise ValueError(f"grid must be an int N or a pair (M, N), got {grid!r}")
    return (_integer(cells[0], "grid"), _integer(cells[1], "grid"))


def make_config(grid: int | Sequence[int] = 64, blue: int = 16, red: int | None = None,
                ratio: str | float | None = None, p_comm: float = 0.8,
                p_comm_red: float = 1.0, max_steps: int = 200,
                **world: Any) -> WorldConfig:
    """Build a :class:`WorldConfig` from the environment keywords."""
    g = _parse_grid(grid)
    blue = _integer(blue, "blue")
    max_steps = _integer(max_steps, "max_steps")
    if red is not None:
        red = _integer(red, "red")
    if red is None:
        q = _parse_ratio(ratio)
        red = blue if q is None else max(1, int(round(blue / q)))
    known = {f.name for f in fields(WorldConfig)}
    unknown = set(world) - known
    if unknown:
        raise TypeError(f"unknown environment keywords {sorted(unknown)}")
    return WorldConfig(grid=g, n_blue=int(blue), n_red=int(red), p_comm_blue=p_comm,
                       p_comm_red=p_comm_red, max_steps=int(max_steps), **world)


class raw_env(ParallelEnv):
    """The GUARDIAN parallel environment (see the module docstring)."""

    metadata = {"name": "guardian_v1", "render_modes": ["rgb_array"], "render_fps": 5,
                "is_parallelizable": True}

    def __init__(self, grid: int | Sequence[int] = 64, blue: int = 16, red: int | None = None,
                 *, ratio: str | float | None = None,
                 norms: str | Path | None = DEFAULT_NORMS,
                 norm_subset: Sequence[int | str] | None = None,
                 params: Mapping[str, Any] | None = None, mask_path: str = "auto",
                 red_policy: str = "greedy",
                 max_steps: int = 200, p_comm: float = 0.8, p_comm_red: float = 1.0,
                 seed: int | None = None, rewards: Mapping[str, float] | None = None,
                 render_mode: str | None = None, norm_activity: bool = True,
                 **world: Any) -> None:
        self.config = make_config(grid, blue, red, ratio, p_comm, p_comm_red, max_steps, **world)
        self.reward_config = RewardConfig.from_mapping(dict(rewards or {}))
        if red_policy != "external":
            self._red_policy = get_policy(red_policy, self.reward_config)
        self.red_policy = red_policy
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.norm_masks = NormMasks(norms, norm_subset, params, mask_path)
        self.track_norm_activity = bool(norm_activity)
        self._seed = seed
        self._episode = -1
        cfg = self.config
        self.catalogue = Catalogue(cfg.fire_range, cfg.n_cctv, cfg.distance,
                                   cfg.n_blue + cfg.n_red,
                                   per_cell=2 if cfg.stacking == "opponents" else 1)
        self.world = World(cfg, seed)
        blue_ids = [d.id for d in self.world.blue]
        red_ids = [d.id for d in self.world.red]
        self.possible_agents = blue_ids + (red_ids if red_policy == "external" else [])
        self.agents = list(self.possible_agents)
        self._window = 2 * cfg.view_range + 1
        self._obs_dim = N_CHANNELS * self._window ** 2 + N_SELF
        self._masks: dict[str, np.ndarray] = {}
        self._active: dict[str, np.ndarray] = {}
        self._empty: set[str] = set()
        self.metrics = EpisodeMetrics()
        self.timings: dict[str, float] = {"mask_s": 0.0, "step_s": 0.0}
        self._needs_reset = True
        self._was_reset = False
        self._suggested: dict[str, str] = {}  # drone -> the HQ's suggested term this step
        self._slot_row: dict[str, int] = {}  # the fire-target slots of _fill_slots
        self._slots_geometry: Any = None

    # ------------------------------------------------------------------- spaces
    @functools.cache
    def observation_space(self, agent: str) -> spaces.Dict:
        return spaces.Dict({
            "observation": spaces.Box(0.0, 1.0, shape=(self._obs_dim,), dtype=np.float32),
            "action_mask": spaces.Box(0, 1, shape=(len(self.catalogue),), dtype=np.int8),
        })

    @functools.cache
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(len(self.catalogue))

    @functools.cached_property
    def state_space(self) -> spaces.Box:
        m, n = self.config.grid
        return spaces.Box(0.0, 1.0, shape=(5 * m * n + 1,), dtype=np.float32)

    # -------------------------------------------------------------------- reset
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, Any], dict[str, Any]]:
        if seed is not None:
            self._seed, self._episode = int(seed), 0
        else:  # next episode of the seeded sequence (or a random one without a seed)
            self._episode += 1
        self._needs_reset = False
        self._was_reset = True
        self.world.reset(None if self._seed is None else self._seed + 7919 * self._episode)
        self.agents = list(self.possible_agents)
        self.metrics = EpisodeMetrics()
        self.timings = {"mask_s": 0.0, "step_s": 0.0}
        self._compute_masks()
        return self._observations(), {a: self._info(a) for a in self.agents}

    # -------------------------------------------------------------------- masks
    def _agent_drones(self) -> list[Drone]:
        return [self.world.by_id[a] for a in self.agents]

    def _compute_masks(self) -> None:
        w = self.world
        blue = [d for d in w.alive(BLUE) if d.id in self.agents]
        red = [d for d in w.alive(RED) if d.id in self.agents]
        self._fill_slots(blue + red)
        if self.norm_masks.unconstrained:  # physical masks, vectorised (no engine to ask)
            t0 = time.perf_counter()
            masks = self._physical_masks(blue + red)
            self.timings["mask_s"] += time.perf_counter() - t0
            empty: set[str] = set()  # no-op is always possible: a physical mask is never empty
        else:
            # BLUE's rows of the slots _fill_slots has just found (blue come first)
            slots = (self._slots[0][:len(blue)], self._slots[1][:len(blue)])
            res = self.norm_masks.masks(w, self.catalogue, blue, slots=slots)
            self.timings["mask_s"] += res.seconds
            masks = dict(res.masks)
            masks.update(self._physical_masks(red))
            empty = set(res.empty)
        self._masks = masks
        self._active = {k: v.copy() for k, v in masks.items()}
        self._empty = empty
        self._rejected: set[str] = set()
        self._followed: set[str] = set()
        self._advised: set[str] = set()
        self._suggested = {}

    def _fill_slots(self, drones: list[Drone]) -> None:
        """The catalogue's fire targets of ``drones`` in this state, for ``_resolve``."""
        cat = self.catalogue
        targets, cams = self.world.target_slots(drones, cat.k_drones, cat.k_cctv)
        self._slot_row = {d.id: k for k, d in enumerate(drones)}
        self._slots = (targets, cams)
        self._slots_geometry = self.world._geometry()

    def _physical_masks(self, drones: list[Drone]) -> dict[str, np.ndarray]:
        """``Catalogue.physical_mask`` of the operational ``drones`` (those of
        ``_fill_slots``), all at once: C.1.5's preconditions on arrays."""
        if not drones:
            return {}
        w, cat = self.world, self.catalogue
        g = w._geometry()
        if self._slots_geometry is not g or any(d.id not in self._slot_row for d in drones):
            self._fill_slots(drones)  # the state was edited since _compute_masks
        rows = np.array([self._slot_row[d.id] for d in drones], dtype=np.int64)
        targets, cams = self._slots[0][rows], self._slots[1][rows]
        pos = g["pos"][[w.index[d.id] for d in drones]]
        armed = np.array([d.payload > 0 for d in drones], dtype=bool)
        mask = np.zeros((len(drones), len(cat)), dtype=bool)
        mask[:, 0] = True
        teams = np.array([d.team for d in drones], dtype=np.int64)
        for c, (_, legal) in enumerate(w.move_targets(pos, teams)):
            mask[:, 1 + c] = legal
        mask[:, cat.fire_drone0:cat.fire_cctv0] = (targets >= 0) & armed[:, None]
        mask[:, cat.fire_cctv0:cat.fire_cell] = (cams >= 0) & armed[:, None]
        mask[:, cat.fire_cell] = armed & (w.values[pos[:, 0], pos[:, 1]] > 0)
        return {d.id: mask[k] for k, d in enumerate(drones)}

    def _resolve(self, d: Drone, index: int) -> Action | None:
        """``Catalogue.resolve`` from the slots ``_compute_masks`` found in this state."""
        cat, w = self.catalogue, self.world
        row = self._slot_row.get(d.id)
        if row is None or self._slots_geometry is not w._geometry() or not 0 <= index < len(cat):
            return cat.resolve(w, d, index)  # a state edited since, or an index to refuse
        if index == 0:
            return NOOP
        if index < cat.fire_drone0:
            return Action("move", DIRECTIONS[index - 1])
        if index == cat.fire_cell:
            return Action("fire_cell")
        if index < cat.fire_cctv0:
            target = int(self._slots[0][row, index - cat.fire_drone0])
            return Action("fire_drone", w.drones[target].id) if target >= 0 else None
        cam = int(self._slots[1][row, index - cat.fire_cctv0])
        return Action("fire_cctv", w.cctvs[cam].id) if cam >= 0 else None

    def _require_reset(self, what: str) -> None:
        if not self._was_reset:
            raise RuntimeError(f"call reset() before {what}()")

    def action_masks(self, suggestions: Mapping[str, int] | None = None) -> dict[str, np.ndarray]:
        """Masks (int8) for the coming step, narrowed by the HQ's suggested entries.

        With the link up, a drone's mask becomes the one-hot of its suggestion if the norms
        allow it; otherwise the suggestion is rejected (counted) and the drone keeps its own
        mask.  The returned masks are the ones ``step`` enforces.
        """
        self._require_reset("action_masks")
        w = self.world
        blue = [d for d in w.alive(BLUE) if d.id in self.agents]
        own = {d.id: self._masks[d.id] for d in blue}
        sugg = {k: self._action_index(v, k) for k, v in (suggestions or {}).items() if k in own}
        res: MaskResult = self.norm_masks.masks(w, self.catalogue, blue, sugg, own=own)
        self.timings["mask_s"] += res.seconds
        self._active = {k: v.copy() for k, v in self._masks.items()}
        self._active.update(res.masks)
        self._rejected = set(res.rejected)
        self._followed = set(res.followed)
        self._advised = set(res.advised)
        self._suggested = {}
        for did, idx in sugg.items():
            a = self._resolve(w.by_id[did], idx) if 0 <= idx < len(self.catalogue) else None
            if a is not None:
                self._suggested[did] = action_term(did, a, w)
        return {k: v.astype(np.int8) for k, v in self._active.items()}

    @staticmethod
    def _action_index(value: Any, agent: str) -> int:
        """A catalogue index from an int, a numpy scalar or a one-element array; a
        non-integral value (1.7) is refused instead of being truncated."""
        if type(value) is int:  # the common case, and not a bool
            return value
        arr = np.asarray(value)
        if arr.size != 1:
            raise ValueError(f"action of {agent} must be one integer, got {value!r}")
        x = arr.reshape(-1)[0]
        return _integer(x.item() if hasattr(x, "item") else x, f"action of {agent}")

    # --------------------------------------------------------------------- step
    def step(self, actions: Mapping[str, Any]):
        self._require_reset("step")
        t0 = time.perf_counter()
        w = self.world
        acting = [a for a in self.agents]
        world_actions: dict[str, Action] = {}
        infos: dict[str, dict[str, Any]] = {}
        masked_now = 0
        for agent in acting:
            d = w.by_id[agent]
            idx = actions.get(agent)
            info: dict[str, Any] = {"masked_out": False, "forced_noop": False}
            if idx is None:
                idx = 0
            idx = self._action_index(idx, agent)
            mask = self._active.get(agent)
            if mask is not None and not (0 <= idx < len(mask) and mask[idx]):
                info["masked_out"] = True
                masked_now += 1
                a = NOOP
            else:
                a = self._resolve(d, idx) or NOOP
            if agent in self._empty:
                info["forced_noop"] = True
                a = NOOP
            world_actions[agent] = a
            infos[agent] = info
        # non-external RED drones
        if self.red_policy == "greedy":  # scored for all RED drones in one table
            reds = w.alive(RED)
            world_actions.update(zip((d.id for d in reds),
                                     greedy_actions(w, reds, self.reward_config)))
        elif self.red_policy != "external":
            for d in w.alive(RED):
                world_actions[d.id] = self._red_policy(w, d, w.rng_policy)
        executed_terms = {k: action_term(k, a, w) for k, a in world_actions.items()
                          if k in infos}
        self._count_norm_activity()
        suggestions = len(self._followed) + len(self._rejected) + len(self._advised)
        self.metrics.suggestions += suggestions
        self.metrics.rejected_suggestions += len(self._rejected)
        self.metrics.empty_masks += len([a for a in self._empty if a in infos])
        alive_before = {d.id for d in w.alive()}
        ev = w.step(world_actions)
        rewards_all = step_rewards(w, ev, self.reward_config, alive_before)
        self.metrics.steps += 1
        self.metrics.masked_out += masked_now
        self.metrics.per_step_masked.append(masked_now)
        self.metrics.invalid_actions += sum(1 for k in ev.invalid if w.by_id[k].team == BLUE)
        teams = [w.by_id[k].team for k in rewards_all]  # one pass, each sum in the same order
        self.metrics.blue_reward += sum(r for r, t in zip(rewards_all.values(), teams) if t == BLUE)
        self.metrics.red_reward += sum(r for r, t in zip(rewards_all.values(), teams) if t == RED)
        done = w.done()
        trunc = w.truncated() and not done
        rewards = {a: float(rewards_all.get(a, 0.0)) for a in acting}
        terminations = {a: bool(done or not w.by_id[a].alive) for a in acting}
        truncations = {a: bool(trunc and not terminations[a]) for a in acting}
        for a in acting:
            infos[a]["executed"] = executed_terms[a]
            infos[a]["invalid"] = a in ev.invalid
        self.agents = [a for a in acting if not (terminations[a] or truncations[a])]
        self.timings["step_s"] += time.perf_counter() - t0
        if self.agents:
            self._compute_masks()
        else:
            self._masks, self._active, self._empty = {}, {}, set()
            self._needs_reset = True
        obs = self._observations(acting)
        summary = self.episode_metrics() if not self.agents else None
        for a in acting:
            infos[a].update(self._info(a))
            if summary is not None:
                infos[a]["episode"] = summary
        return obs, rewards, terminations, truncations, infos

    def _count_norm_activity(self) -> None:
        """Add this step's active norms (``NormActivity``) to the episode's counts."""
        w = self.world
        agents = set(self.agents)
        blue = [d for d in w.alive(BLUE) if d.id in agents]
        self.metrics.blue_drone_steps += len(blue)
        activity = self.norm_masks.activity
        if activity is None or not blue or not self.track_norm_activity:
            return
        t0 = time.perf_counter()
        possible = {}  # the terms of each drone's physically possible entries
        for did, phys in self._physical_masks(blue).items():
            d = w.by_id[did]
            possible[did] = [action_term(did, a, w) for a in
                             (self._resolve(d, k) for k in np.flatnonzero(phys).tolist())
                             if a is not None]
        active = activity.active(state_facts(w, self._suggested), possible)
        counts = self.metrics.norm_activity
        for name, drones in active.items():
            counts[name] = counts.get(name, 0) + len(drones)
        self.metrics.any_engagement_norm += len(set().union(*(
            drones for name, drones in active.items() if name in ENGAGEMENT_NORMS)))
        self.timings["activity_s"] = self.timings.get("activity_s", 0.0) + \
            time.perf_counter() - t0

    def _info(self, agent: str) -> dict[str, Any]:
        return {"comm": bool(self.world.comm.get(agent, False)),
                "empty_mask": agent in self._empty}

    def episode_metrics(self) -> dict[str, Any]:
        """Metrics of the episode so far (section 5.5.2, C.5 and norm metrics)."""
        return self.metrics.summary(self.world)

    # -------------------------------------------------------------- observations
    def _channels(self) -> np.ndarray:
        """Padded global channel stack (C, M + 2r, N + 2r) for window slicing."""
        w, cfg = self.world, self.config
        r = cfg.view_range
        m, n = cfg.grid
        vmax = cfg.v_max if cfg.v_max > 0 else 1.0
        if kernels.ENABLED:
            alive = w.alive()
            cams = np.array([c.pos for c in w.cctvs if c.alive], dtype=np.int64).reshape(-1, 2)
            return kernels.channels(
                w.values, w.civilian, r,
                np.array([d.pos for d in alive], dtype=np.int64).reshape(-1, 2),
                np.array([d.team for d in alive], dtype=np.int64),
                np.array([d.battery for d in alive], dtype=np.float64),
                np.array([d.payload for d in alive], dtype=np.float64), cams, float(vmax),
                float(cfg.battery), float(cfg.payload))
        ch = np.zeros((N_CHANNELS, m + 2 * r, n + 2 * r), dtype=np.float32)
        ch[6] = 1.0
        inner = (slice(r, r + m), slice(r, r + n))
        ch[0][inner] = np.clip(w.values / vmax, 0.0, 1.0)
        ch[1][inner] = w.civilian
        ch[2][inner] = w.values > 0
        ch[6][inner] = 0.0
        alive = w.alive()
        if alive:
            pos = np.array([d.pos for d in alive], dtype=np.int64) + r
            team = np.array([d.team for d in alive])
            ch[np.where(team == BLUE, 3, 4), pos[:, 0], pos[:, 1]] = 1.0
            # battery and payload of the drone seen there (the last one, where two share a
            # cell): whether it is an immediate threat
            flat = pos[:, 0] * (n + 2 * r) + pos[:, 1]
            last = len(flat) - 1 - np.unique(flat[::-1], return_index=True)[1]
            battery = np.array([d.battery for d in alive], dtype=np.float64)[last]
            payload = np.array([d.payload for d in alive], dtype=np.float64)[last]
            cells = (pos[last, 0], pos[last, 1])
            ch[(7, *cells)] = np.clip(battery / cfg.battery, 0, 1) if cfg.battery > 0 else 0.0
            ch[(8, *cells)] = payload / cfg.payload if cfg.payload > 0 else 0.0
        cams = [c.pos for c in w.cctvs if c.alive]
        if cams:
            cpos = np.array(cams, dtype=np.int64) + r
            ch[5, cpos[:, 0], cpos[:, 1]] = 1.0
        return ch

    @functools.cached_property
    def _view_mask(self) -> np.ndarray:
        r = self.config.view_range
        off = np.arange(-r, r + 1)
        oi, oj = np.meshgrid(off, off, indexing="ij")
        from .world import distance

        return distance(np.stack([oi, oj], -1), np.zeros(2), self.config.distance) <= r

    def _observations(self, agents: Sequence[str] | None = None) -> dict[str, Any]:
        """Every agent's observation from one channel stack, windows cut all at once."""
        agents = list(self.agents if agents is None else agents)
        if not agents:
            return {}
        w, cfg = self.world, self.config
        win = self._window
        m, n = cfg.grid
        drones = [w.by_id[a] for a in agents]
        pos = np.array([d.pos for d in drones], dtype=np.int64)
        red = np.array([d.team == RED for d in drones])
        battery = np.array([d.battery for d in drones], dtype=np.float64)
        payload = np.array([d.payload for d in drones], dtype=np.float64)
        own = np.column_stack([
            pos[:, 0] / max(m - 1, 1), pos[:, 1] / max(n - 1, 1),
            np.clip(battery / cfg.battery, 0, 1) if cfg.battery > 0 else np.zeros(len(drones)),
            payload / cfg.payload if cfg.payload > 0 else np.zeros(len(drones)),
            [float(w.comm.get(a, False)) for a in agents],
            np.full(len(drones), min(w.t / cfg.max_steps, 1.0) if cfg.max_steps else 0.0),
        ]).astype(np.float32)
        if kernels.ENABLED:  # the same float32s, cut in one loop
            vectors = kernels.observation_vectors(self._channels(), pos, red, self._view_mask, own)
        else:
            windows = np.lib.stride_tricks.sliding_window_view(self._channels(), (win, win),
                                                               axis=(1, 2))
            patch = windows[:, pos[:, 0], pos[:, 1]].transpose(1, 0, 2, 3)  # (A, C, win, win)
            if red.any():  # own team / enemy channels are relative to the observer
                patch[red, 3:5] = patch[red][:, [4, 3]]
            patch[:, 3:6] *= self._view_mask  # entities only within view range
            patch[:, 7:9] *= self._view_mask
            vectors = np.concatenate([patch.reshape(len(agents), -1), own], axis=1)
        noop_only = np.zeros(len(self.catalogue), dtype=np.int8)
        noop_only[0] = 1
        out = {}
        for k, agent in enumerate(agents):
            mask = self._masks.get(agent)
            # each its own array, as before: a view would keep every row alive in a buffer
            out[agent] = {"observation": vectors[k].copy(),
                          "action_mask": noop_only.copy() if mask is None else mask.astype(np.int8)}
        return out

    def observe(self, agent: str) -> dict[str, Any]:
        return self._observations([agent])[agent]

    def state(self) -> np.ndarray:
        """BLUE HQ's state for centralised training (QMIX): values, civilian, BLUE battery,
        RED battery, alive CCTVs over the whole grid, then t / max_steps.  Drones appear as
        the HQ knows them (C.1.10.3, C.1.12): BLUE drones whose link is up (their own
        state) and every drone that such a drone or an alive CCTV sees; a RED drone nobody
        sees, or a link-down BLUE drone nobody sees, is absent."""
        self._require_reset("state")
        w, cfg = self.world, self.config
        m, n = cfg.grid
        st = np.zeros((5, m, n), dtype=np.float32)
        st[0] = np.clip(w.values / (cfg.v_max or 1.0), 0, 1)
        st[1] = w.civilian
        known = self._hq_known()
        if known.any():
            g = w._geometry()
            battery = np.array([d.battery for d in w.drones], dtype=np.float64)[known]
            pos = g["pos"][known]
            st[np.where(g["team"][known] == BLUE, 2, 3), pos[:, 0], pos[:, 1]] = \
                battery / cfg.battery
        for c in w.cctvs:
            if c.alive:
                st[4, c.pos[0], c.pos[1]] = 1.0
        tt = np.array([min(w.t / cfg.max_steps, 1.0)], dtype=np.float32)
        return np.concatenate([st.reshape(-1), tt])

    def _hq_known(self) -> np.ndarray:
        """Per ``world.drones`` index, whether BLUE HQ knows the drone (``state``'s rule:
        ``World.hq_observation`` plus the linked BLUE drones themselves), from the
        per-step distance matrices instead of the observation dicts."""
        w = self.world
        g = w._geometry()
        alive = g["alive"]
        linked = alive & (g["team"] == BLUE) & np.array([w.comm.get(d.id, False)
                                                         for d in w.drones], dtype=bool)
        seen = linked.copy()
        if linked.any():
            view = np.array([d.view_range for d in w.drones], dtype=np.float64)[linked]
            seen |= (g["dd"][linked] <= view[:, None]).any(axis=0)
        cams = [k for k, c in enumerate(w.cctvs) if c.alive]
        if cams:
            reach = np.array([w.cctvs[k].view_range for k in cams], dtype=np.float64)
            seen |= (g["dc"][:, cams] <= reach[None, :]).any(axis=1)
        return seen & alive

    def hq_observation(self) -> dict[str, Any]:
        """BLUE HQ's observation ``O^HQ`` (C.1.10.3): public states seen by linked drones
        and alive cameras."""
        return self.world.hq_observation(BLUE)

    # ------------------------------------------------------------------- render
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without render_mode='rgb_array'")
            return None
        from .render import render_world

        return render_world(self.world)

    def close(self) -> None:
        pass


def parallel_env(**config: Any) -> raw_env:
    """The GUARDIAN ParallelEnv (keywords: see the module docstring)."""
    return raw_env(**config)


def env(**config: Any):
    """The AEC version of :func:`parallel_env` (``parallel_to_aec`` with order checks)."""
    aec = parallel_to_aec(raw_env(**config))
    aec = wrappers.AssertOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)


class SingleDroneEnv(gymnasium.Env):
    """Gymnasium view of one BLUE drone (``agent``, default ``b1``); the other BLUE drones
    do a no-op, RED follows ``red_policy``.  Observations are the agent's dict
    observation; the episode ends when the drone is down or the parallel episode ends."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, agent: str = "b1", **config: Any) -> None:
        config.setdefault("blue", 1)
        if config.get("red_policy") == "external":
            raise ValueError("SingleDroneEnv needs a built-in red_policy")
        self.par = raw_env(**config)
        self.agent = agent
        if agent not in self.par.possible_agents:
            raise ValueError(f"no agent {agent!r}")
        self.observation_space = self.par.observation_space(agent)
        self.action_space = self.par.action_space(agent)
        self.render_mode = self.par.render_mode
        self._obs: dict[str, Any] | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        obs, infos = self.par.reset(seed=seed, options=options)
        self._obs = obs[self.agent]
        return self._obs, infos[self.agent]

    def step(self, action: Any):
        acts = {a: 0 for a in self.par.agents}
        acts[self.agent] = action  # validated by the parallel env (1.7 is refused)
        obs, rew, term, trunc, infos = self.par.step(acts)
        if self.agent in obs:
            self._obs = obs[self.agent]
        assert self._obs is not None
        alive = self.agent in self.par.agents
        terminated = bool(term.get(self.agent, not alive))
        truncated = bool(trunc.get(self.agent, False)) or (not alive and not terminated)
        return (self._obs, float(rew.get(self.agent, 0.0)), terminated, truncated,
                infos.get(self.agent, {}))

    def render(self):
        return self.par.render()
