"""The GUARDIAN simulation: city grid, drones, CCTV cameras and their transitions.

Everything here follows the seed's Appendix C.1 (structure) and C.4 (assumptions); the
places where the seed is silent or inconsistent are decided below and listed in
``docs/environment.md``:

* Coordinates are 0-based ``(row, col)`` inside the world; the facts handed to the norm
  engine are 1-based (``learning.facts``), as in the seed (``1 <= i <= M``).
* Moves are 4-neighbour and blocked by any alive drone at time ``t`` (C.1.5); with
  ``stacking="opponents"`` only by a drone of the mover's own team, so a drone can share a
  cell with an enemy (the seed's Figure 5.1, which norms 2 and 5-8 are about).  Two drones
  moving into the same cell in the same step both stay where they are (order independent).
* Firing (at a drone, a CCTV or the drone's own cell) costs one payload unit whether or not
  it hits; moving costs none (the seed's list of transitions misplaces that line).
* A hit on a drone lowers its battery by ``hit_damage``. The seed says 1, which with a
  battery of 100 makes drones practically unkillable, so the default is 100 (one hit downs a
  drone); ``hit_damage=1`` is the literal seed.  A hit on a CCTV destroys it.
* A drone is *down* (neutralised) when its battery reaches 0, by damage or by the
  ``battery_drain`` per step.  Down drones leave the grid (they occupy nothing).
* Fire at cell zeroes the value of the drone's own cell and destroys a CCTV in it; a dead
  cell (value 0) cannot be fired at again.
* All actions of a step are checked against the state at ``t`` and take effect together at
  ``t + 1``.

Randomness comes from independent streams spawned from one seed (layout, communication,
action outcomes, RED policy), so two runs with the same seed and actions are identical, and
changing BLUE's actions never changes the communication draws.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, NamedTuple

import numpy as np

from . import kernels

BLUE = 1
RED = 2
TEAM_NAMES = {BLUE: "blue", RED: "red"}
DIRECTIONS: tuple[str, ...] = ("up", "down", "left", "right")
DIR_DELTA: dict[str, tuple[int, int]] = {
    "up": (-1, 0),
    "down": (1, 0),
    "left": (0, -1),
    "right": (0, 1),
}

Distance = Literal["chebyshev", "manhattan", "euclidean"]
Outcome = Literal["deterministic", "uniform", "normal"]


class Action(NamedTuple):
    """One ground action of one drone.

    ``kind`` is one of ``"noop"``, ``"move"`` (``arg`` a direction), ``"fire_drone"``
    (``arg`` a drone id), ``"fire_cctv"`` (``arg`` a CCTV id), ``"fire_cell"``.
    """

    kind: str
    arg: str | None = None


NOOP = Action("noop")


def distance(a: np.ndarray, b: np.ndarray, metric: str = "chebyshev") -> np.ndarray:
    """Distance between positions ``a[..., 2]`` and ``b[..., 2]`` (broadcasting)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    # per coordinate: a reduction over a trailing axis of length 2 is ~20x slower in numpy
    d0 = np.abs(a[..., 0] - b[..., 0])
    d1 = np.abs(a[..., 1] - b[..., 1])
    if metric == "chebyshev":
        return np.maximum(d0, d1)
    if metric == "manhattan":
        return d0 + d1
    if metric == "euclidean":
        return np.sqrt(d0 * d0 + d1 * d1)
    raise ValueError(f"unknown distance {metric!r}: use chebyshev, manhattan or euclidean")


MAX_GRID_SIDE = 4096  # 16.7M cells: far past the seed's 128x128, still fits in memory


@dataclass(frozen=True)
class WorldConfig:
    """Static configuration of a GUARDIAN world (defaults: seed section 5.5.1)."""

    grid: tuple[int, int] = (64, 64)
    n_blue: int = 16
    n_red: int = 16
    v_min: float = 0.0
    v_max: float = 100.0
    civilian_fraction: float = 0.2
    civilian_mask: np.ndarray | None = field(default=None, compare=False)
    n_cctv: int = 3
    cctv_view_range: int = 10
    cctv_cost: float = 5.0
    view_range: int = 5
    fire_range: int = 1
    blue_cost: float = 10.0
    red_cost: float = 10.0
    battery: float = 100.0
    battery_drain: float = 0.5
    payload: int = 3
    hit_damage: float = 100.0
    p_comm_blue: float = 0.8
    p_comm_red: float = 1.0
    outcome: Outcome = "deterministic"
    distance: Distance = "chebyshev"
    max_steps: int = 200
    stacking: Literal["none", "opponents"] = "none"

    def __post_init__(self) -> None:
        m, n = self.grid
        if m < 1 or n < 1:
            raise ValueError(f"grid must be positive, got {self.grid}")
        if m > MAX_GRID_SIDE or n > MAX_GRID_SIDE:  # numpy's own overflow message names no option
            raise ValueError(f"grid sides are at most {MAX_GRID_SIDE}, got {m}x{n}")
        if self.n_blue < 1 or self.n_red < 0:
            raise ValueError("need at least one BLUE drone and a non-negative RED count")
        if self.n_blue + self.n_red > m * n:
            raise ValueError(f"{self.n_blue + self.n_red} drones do not fit on a {m}x{n} grid")
        if self.v_min < 0 or self.v_max < self.v_min:
            raise ValueError("cell values need 0 <= v_min <= v_max")
        if not 0.0 <= self.civilian_fraction <= 1.0:
            raise ValueError("civilian_fraction must lie in [0, 1]")
        if self.civilian_mask is not None and np.shape(self.civilian_mask) != (m, n):
            raise ValueError(f"civilian_mask must have shape {(m, n)}")
        if self.outcome not in ("deterministic", "uniform", "normal"):
            raise ValueError(f"unknown outcome mode {self.outcome!r}")
        if self.distance not in ("chebyshev", "manhattan", "euclidean"):
            raise ValueError(f"unknown distance {self.distance!r}")
        for name in ("p_comm_blue", "p_comm_red"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1]")
        if self.stacking not in ("none", "opponents"):
            raise ValueError(f"stacking must be 'none' or 'opponents', got {self.stacking!r}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {self.max_steps}")
        if self.view_range < 1 or self.fire_range < 1 or self.cctv_view_range < 1:
            raise ValueError("view and fire ranges are positive integers")


@dataclass
class Drone:
    """A drone's actual state ``S_d(t)`` (C.1.2)."""

    id: str
    team: int
    view_range: int
    fire_range: int
    cost: float
    pos: tuple[int, int]
    battery: float
    payload: int
    reward: float = 0.0

    @property
    def alive(self) -> bool:
        return self.battery > 0

    def public(self) -> dict[str, Any]:
        """The public state ``S_d^public(t)``: no ranges, no reward."""
        return {
            "id": self.id,
            "team": self.team,
            "cost": self.cost,
            "battery": self.battery,
            "payload": self.payload,
            "pos": self.pos,
        }


@dataclass
class CCTV:
    """A BLUE camera ``S_c(t)`` (C.1.8); alive iff its cell is alive and it was not hit."""

    id: str
    pos: tuple[int, int]
    view_range: int
    cost: float
    alive: bool = True
    team: int = BLUE

    def public(self) -> dict[str, Any]:
        return {"id": self.id, "team": self.team, "pos": self.pos, "cost": self.cost,
                "alive": self.alive}


@dataclass
class StepEvents:
    """What happened in one step: used by rewards, metrics and rendering."""

    executed: dict[str, Action] = field(default_factory=dict)
    invalid: dict[str, Action] = field(default_factory=dict)  # failed preconditions -> no-op
    moved: dict[str, tuple[tuple[int, int], tuple[int, int]]] = field(default_factory=dict)
    blocked: list[str] = field(default_factory=list)  # move collisions
    fired: dict[str, Action] = field(default_factory=dict)
    shots: list[tuple[str, tuple[int, int], tuple[int, int], bool]] = field(default_factory=list)
    hits: dict[str, list[str]] = field(default_factory=dict)  # target id -> shooters that hit
    killed: dict[str, list[str]] = field(default_factory=dict)  # shooter -> victims
    downed: list[str] = field(default_factory=list)  # drones that went down this step
    destroyed_cells: list[tuple[int, int]] = field(default_factory=list)
    destroyed_value: dict[str, float] = field(default_factory=dict)  # shooter -> cell value
    destroyed_cctvs: list[str] = field(default_factory=list)
    battery_used: dict[str, float] = field(default_factory=dict)  # drain + damage
    battery_drained: dict[str, float] = field(default_factory=dict)  # drain only
    value_before: float = 0.0
    value_after: float = 0.0


def _nearest_first(dist: np.ndarray, within: np.ndarray) -> list[list[int]]:
    """Per row, the columns where ``within`` holds, by increasing distance, ties by column."""
    counts = within.sum(axis=1).tolist()
    width = max(counts, default=0)
    if not width:
        return [[] for _ in counts]
    # a stable sort keeps equal distances in column order; the rest sorts last
    order = np.argsort(np.where(within, dist, np.inf), axis=1, kind="stable")[:, :width]
    return [r[:c] for r, c in zip(order.tolist(), counts)]


def _first_in_order(dist: np.ndarray, within: np.ndarray, width: int) -> np.ndarray:
    """``_nearest_first`` as an index array cut to ``width`` columns, -1 past the end."""
    if kernels.ENABLED:
        return kernels.first_in_order(dist, within, width)
    order = np.argsort(np.where(within, dist, np.inf), axis=1, kind="stable")[:, :width]
    found = np.take_along_axis(within, order, axis=1)
    out = np.full((len(dist), width), -1, dtype=np.int64)
    out[:, :order.shape[1]] = np.where(found, order, -1)
    return out


class World:
    """GUARDIAN state and transition function. Pure numpy, seeded, deterministic."""

    def __init__(self, config: WorldConfig, seed: int | None = None) -> None:
        self.config = config
        self.reset(seed)

    # ------------------------------------------------------------------ setup
    def reset(self, seed: int | None = None) -> None:
        cfg = self.config
        ss = np.random.SeedSequence(seed)
        layout, comm, outcome, policy = ss.spawn(4)
        self.rng_layout = np.random.Generator(np.random.PCG64(layout))
        self.rng_comm = np.random.Generator(np.random.PCG64(comm))
        self.rng_outcome = np.random.Generator(np.random.PCG64(outcome))
        self.rng_policy = np.random.Generator(np.random.PCG64(policy))
        m, n = cfg.grid
        rng = self.rng_layout
        self.values = rng.uniform(cfg.v_min, cfg.v_max, size=(m, n))
        self.values0 = self.values.copy()
        if cfg.civilian_mask is not None:
            self.civilian = np.asarray(cfg.civilian_mask, dtype=bool).copy()
        else:
            self.civilian = rng.random((m, n)) < cfg.civilian_fraction
        cells = rng.choice(m * n, size=cfg.n_blue + cfg.n_red, replace=False)
        self.drones: list[Drone] = []
        for k, c in enumerate(cells):
            team = BLUE if k < cfg.n_blue else RED
            idx = k + 1 if team == BLUE else k - cfg.n_blue + 1
            self.drones.append(
                Drone(
                    id=f"{'b' if team == BLUE else 'r'}{idx}",
                    team=team,
                    view_range=cfg.view_range,
                    fire_range=cfg.fire_range,
                    cost=cfg.blue_cost if team == BLUE else cfg.red_cost,
                    pos=(int(c // n), int(c % n)),
                    battery=float(cfg.battery),
                    payload=int(cfg.payload),
                )
            )
        cctv_cells = rng.choice(m * n, size=min(cfg.n_cctv, m * n), replace=False)
        self.cctvs = [
            CCTV(id=f"c{k + 1}", pos=(int(c // n), int(c % n)), view_range=cfg.cctv_view_range,
                 cost=cfg.cctv_cost)
            for k, c in enumerate(cctv_cells)
        ]
        for cam in self.cctvs:
            cam.alive = bool(self.values[cam.pos] > 0)
        self.by_id = {d.id: d for d in self.drones}
        self.index = {d.id: k for k, d in enumerate(self.drones)}
        self._geom: dict[str, np.ndarray] | None = None
        self._geom_t = -1
        self.cctv_by_id = {c.id: c for c in self.cctvs}
        self.t = 0
        self.shots_fired = {d.id: 0 for d in self.drones}
        self.kills = {d.id: 0 for d in self.drones}  # opposing-team victims hit per shooter
        self.enemies_downed: dict[int, set[str]] = {BLUE: set(), RED: set()}  # by team
        self.neutralised_at: int | None = None
        self.disarmed_at: int | None = None
        self.last_events = StepEvents()
        self.comm = self._draw_comm()

    def _draw_comm(self) -> dict[str, bool]:
        """``C_d(t) ~ Bernoulli(p_comm)``, one draw per drone per step (dead ones included,
        so the stream does not depend on who is alive)."""
        cfg = self.config
        u = self.rng_comm.random(len(self.drones))
        return {
            d.id: bool(u[k] < (cfg.p_comm_blue if d.team == BLUE else cfg.p_comm_red))
            for k, d in enumerate(self.drones)
        }

    # --------------------------------------------------------------- queries
    @property
    def blue(self) -> list[Drone]:
        return [d for d in self.drones if d.team == BLUE]

    @property
    def red(self) -> list[Drone]:
        return [d for d in self.drones if d.team == RED]

    def alive(self, team: int | None = None) -> list[Drone]:
        # battery > 0 is Drone.alive, inlined: this runs a dozen times per step
        if team is None:
            return [d for d in self.drones if d.battery > 0]
        return [d for d in self.drones if d.battery > 0 and d.team == team]

    def _geometry(self) -> dict[str, np.ndarray]:
        """Per-step cache of positions, alive flags, occupancy and distance matrices."""
        if self._geom is None or self._geom_t != self.t:
            drones = self.drones
            pos = np.fromiter(itertools.chain.from_iterable([d.pos for d in drones]),
                              dtype=np.int64, count=2 * len(drones)).reshape(-1, 2)
            alive = np.fromiter([d.battery > 0 for d in drones], dtype=bool, count=len(drones))
            teams = np.fromiter([d.team for d in drones], dtype=np.int64, count=len(drones))
            cpos = np.array([c.pos for c in self.cctvs], dtype=np.int64).reshape(-1, 2)
            calive = np.array([c.alive for c in self.cctvs], dtype=bool)
            metric = self.config.distance
            if kernels.ENABLED:
                occ, occ_team, dd, dc = kernels.geometry(*self.config.grid, pos, alive, teams, cpos,
                                                         kernels.METRICS[metric])
            else:
                occ = np.zeros(self.config.grid, dtype=np.int32)
                idx = np.nonzero(alive)[0]
                occ[pos[idx, 0], pos[idx, 1]] = idx + 1
                occ_team = np.zeros((3,) + tuple(self.config.grid), dtype=np.int32)
                np.add.at(occ_team, (teams[idx], pos[idx, 0], pos[idx, 1]), 1)
                dd = distance(pos[:, None, :], pos[None, :, :], metric)
                dc = distance(pos[:, None, :], cpos[None, :, :], metric)
            self._geom = {"pos": pos, "alive": alive, "occ": occ, "occ_team": occ_team, "dd": dd,
                          "dc": dc, "cpos": cpos, "calive": calive, "team": teams}
            self._geom_t = self.t
        return self._geom

    def invalidate(self) -> None:
        """Drop the per-step geometry cache (call after editing positions or flags by hand)."""
        self._geom = None

    def occupancy(self) -> np.ndarray:
        """Int array (M, N): index+1 of the alive drone in each cell, 0 where empty."""
        return self._geometry()["occ"]

    def dist(self, a: tuple[int, int], b: tuple[int, int]) -> float:
        return float(distance(np.array(a), np.array(b), self.config.distance))

    def positions(self) -> np.ndarray:
        return self._geometry()["pos"]

    def pairwise(self) -> np.ndarray:
        """Distance matrix between all drones (alive or not)."""
        return self._geometry()["dd"]

    def drones_in_fire_range(self, d: Drone) -> list[Drone]:
        """Alive drones other than ``d`` within its fire range, nearest first (ties by order)."""
        if not d.alive:
            return []
        g = self._geometry()
        k = self.index[d.id]
        row = g["dd"][k]
        cand = np.nonzero(g["alive"] & (row <= d.fire_range))[0]
        cand = cand[cand != k]
        order = np.lexsort((cand, row[cand]))
        return [self.drones[i] for i in cand[order]]

    def cctvs_in_fire_range(self, d: Drone) -> list[CCTV]:
        if not d.alive or not self.cctvs:
            return []
        g = self._geometry()
        row = g["dc"][self.index[d.id]]
        calive = np.array([c.alive for c in self.cctvs], dtype=bool)
        cand = np.nonzero(calive & (row <= d.fire_range))[0]
        order = np.lexsort((cand, row[cand]))
        return [self.cctvs[i] for i in cand[order]]

    def fire_targets(self, drones: Sequence[Drone]) -> list[list[Drone]]:
        """``drones_in_fire_range`` of several drones, in one pass over the distance matrix
        (the catalogue asks it for every BLUE drone each step)."""
        if not drones:
            return []
        g = self._geometry()
        rows = np.array([self.index[d.id] for d in drones], dtype=np.int64)
        dist = g["dd"][rows]
        within = g["alive"] & (dist <= self._fire_ranges(drones)[:, None])
        within[np.arange(len(rows)), rows] = False
        return [[self.drones[i] for i in r] for r in _nearest_first(dist, within)]

    def cctv_targets(self, drones: Sequence[Drone]) -> list[list[CCTV]]:
        """``cctvs_in_fire_range`` of several drones (alive cameras, nearest first)."""
        if not self.cctvs:
            return [[] for _ in drones]
        g = self._geometry()
        rows = np.array([self.index[d.id] for d in drones], dtype=np.int64)
        dist = g["dc"][rows]
        calive = np.array([c.alive for c in self.cctvs], dtype=bool)
        within = calive & (dist <= self._fire_ranges(drones)[:, None])
        return [[self.cctvs[i] for i in r] for r in _nearest_first(dist, within)]

    def move_targets(self, pos: np.ndarray, teams: np.ndarray
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per direction (``DIRECTIONS`` order), the target cell of a move from each of
        ``pos`` (R, 2) by a drone of ``teams`` (R,) and whether the move's precondition
        holds there (C.1.5: inside the grid, not blocked); off-grid targets are ``pos``."""
        cfg, g = self.config, self._geometry()
        out = []
        for direction in DIRECTIONS:
            tgt = pos + np.array(DIR_DELTA[direction])
            inside = (tgt[:, 0] >= 0) & (tgt[:, 0] < cfg.grid[0]) & (tgt[:, 1] >= 0) \
                & (tgt[:, 1] < cfg.grid[1])
            tgt = np.where(inside[:, None], tgt, pos)
            if cfg.stacking == "opponents":  # only a drone of the mover's own team blocks
                free = g["occ_team"][teams, tgt[:, 0], tgt[:, 1]] == 0
            else:
                free = g["occ"][tgt[:, 0], tgt[:, 1]] == 0
            out.append((tgt, inside & free))
        return out

    def target_slots(self, drones: Sequence[Drone], k_drones: int, k_cctv: int
                     ) -> tuple[np.ndarray, np.ndarray]:
        """``fire_targets`` and ``cctv_targets`` as index arrays: per drone, the first
        ``k_drones`` drones (``self.drones`` indices) and ``k_cctv`` CCTVs (``self.cctvs``
        indices) in fire range, nearest first, -1 past the last (the catalogue's slots)."""
        g = self._geometry()
        rows = np.array([self.index[d.id] for d in drones], dtype=np.int64)
        reach = self._fire_ranges(drones)[:, None]
        within = g["alive"] & (g["dd"][rows] <= reach)
        within[np.arange(len(rows)), rows] = False
        slots = _first_in_order(g["dd"][rows], within, k_drones)
        cams = np.full((len(rows), k_cctv), -1, dtype=np.int64)
        if self.cctvs and k_cctv:
            cams = _first_in_order(g["dc"][rows], g["calive"] & (g["dc"][rows] <= reach), k_cctv)
        return slots, cams

    @staticmethod
    def _fire_ranges(drones: Sequence[Drone]) -> np.ndarray:
        """Fire range per drone, -1 for a drone that is down (it reaches nothing)."""
        return np.array([d.fire_range if d.alive else -1 for d in drones], dtype=np.float64)

    def move_target(self, d: Drone, direction: str) -> tuple[int, int] | None:
        di, dj = DIR_DELTA[direction]
        i, j = d.pos[0] + di, d.pos[1] + dj
        m, n = self.config.grid
        if 0 <= i < m and 0 <= j < n:
            return (i, j)
        return None

    def free_move_target(self, d: Drone, direction: str | None, occ: np.ndarray | None = None
                         ) -> tuple[int, int] | None:
        """The cell a move of ``d`` toward ``direction`` reaches where the move's
        precondition holds (inside the grid, not blocked), else None."""
        if direction not in DIR_DELTA:
            return None
        tgt = self.move_target(d, direction)
        if tgt is None:
            return None
        if self.config.stacking == "opponents":
            return tgt if self._geometry()["occ_team"][d.team][tgt] == 0 else None
        occ = self.occupancy() if occ is None else occ
        return tgt if occ[tgt] == 0 else None

    def precondition(self, d: Drone, a: Action, occ: np.ndarray | None = None) -> bool:
        """C.1.5 (plus: the drone is operational; a dead cell cannot be fired at)."""
        if not d.alive:
            return a.kind == "noop"
        if a.kind == "noop":
            return True
        if a.kind == "move":
            return self.free_move_target(d, a.arg, occ) is not None
        if d.payload <= 0:
            return False
        if a.kind == "fire_drone":
            e = self.by_id.get(a.arg or "")
            return (e is not None and e is not d and e.alive
                    and self.pairwise()[self.index[d.id], self.index[e.id]] <= d.fire_range)
        if a.kind == "fire_cctv":
            c = self.cctv_by_id.get(a.arg or "")
            return c is not None and c.alive and self.dist(d.pos, c.pos) <= d.fire_range
        if a.kind == "fire_cell":
            return bool(self.values[d.pos] > 0)
        return False

    def valid_actions(self, d: Drone, occ: np.ndarray | None = None) -> list[Action]:
        """Every ground action whose precondition holds (noop first)."""
        if not d.alive:
            return [NOOP]
        occ = self.occupancy() if occ is None else occ
        acts = [NOOP]
        for direction in DIRECTIONS:
            a = Action("move", direction)
            if self.precondition(d, a, occ):
                acts.append(a)
        if d.payload > 0:
            acts += [Action("fire_drone", e.id) for e in self.drones_in_fire_range(d)]
            acts += [Action("fire_cctv", c.id) for c in self.cctvs_in_fire_range(d)]
            if self.values[d.pos] > 0:
                acts.append(Action("fire_cell"))
        return acts

    # ---------------------------------------------------------- observations
    def neighbours(self, pos: tuple[int, int], view: int, exclude: str | None = None
                   ) -> tuple[list[Drone], list[CCTV]]:
        g = self._geometry()
        metric = self.config.distance
        here = np.asarray(pos, dtype=np.int64)
        dd = distance(g["pos"], here[None, :], metric)
        ds = [self.drones[i] for i in np.nonzero(g["alive"] & (dd <= view))[0]
              if self.drones[i].id != exclude]
        cs: list[CCTV] = []
        if self.cctvs:
            dc = distance(g["cpos"], here[None, :], metric)
            cs = [self.cctvs[i] for i in np.nonzero(dc <= view)[0]]
        return ds, cs

    def observation(self, d: Drone) -> dict[str, Any]:
        """``O_d(t)``: public states of the drones and CCTVs within view range (C.1.3)."""
        ds, cs = self.neighbours(d.pos, d.view_range, exclude=d.id)
        return {"drones": [b.public() for b in ds], "cctvs": [c.public() for c in cs]}

    def cctv_observation(self, c: CCTV) -> dict[str, Any]:
        """``O_c(t)`` (C.1.9); a destroyed camera sends nothing."""
        if not c.alive:
            return {"drones": [], "cctvs": []}
        ds, _ = self.neighbours(c.pos, c.view_range)
        return {"drones": [b.public() for b in ds], "cctvs": []}

    def hq_observation(self, team: int = BLUE) -> dict[str, Any]:
        """``O_k^HQ(t)``: union of the observations of the team's operational drones whose
        link is up this step (C.1.12) and, for BLUE, its alive cameras (C.1.10.3)."""
        seen_d: dict[str, dict[str, Any]] = {}
        seen_c: dict[str, dict[str, Any]] = {}
        sources: list[dict[str, Any]] = []
        for d in self.alive(team):
            if self.comm[d.id]:
                sources.append(self.observation(d))
        if team == BLUE:
            sources += [self.cctv_observation(c) for c in self.cctvs if c.alive]
        for o in sources:
            for b in o["drones"]:
                seen_d[b["id"]] = b
            for c in o["cctvs"]:
                seen_c[c["id"]] = c
        order = {d.id: k for k, d in enumerate(self.drones)}
        return {
            "drones": [seen_d[k] for k in sorted(seen_d, key=order.__getitem__)],
            "cctvs": [seen_c[k] for k in sorted(seen_c)],
        }

    def hq_state(self, team: int = BLUE) -> dict[str, Any]:
        """``S_k^HQ(t)`` (C.2): HQ observation plus the actual states of its assets whose
        link is up this step (a link-down drone sends nothing, C.1.12)."""
        return {
            "observation": self.hq_observation(team),
            "drones": [vars(d).copy() for d in self.alive(team) if self.comm.get(d.id, False)],
            "cctvs": [vars(c).copy() for c in self.cctvs if c.alive] if team == BLUE else [],
        }

    # ------------------------------------------------------------ transition
    def _succeeds(self) -> bool:
        mode = self.config.outcome
        if mode == "deterministic":
            return True
        if mode == "uniform":
            return bool(self.rng_outcome.uniform(0.0, 1.0) > 0.5)
        return bool(self.rng_outcome.standard_normal() > 0.0)

    def step(self, actions: dict[str, Action]) -> StepEvents:
        """Apply one joint action (missing drones do a no-op) and advance time by one."""
        cfg = self.config
        ev = StepEvents()
        ev.value_before = float(self.values.sum())
        occ = self.occupancy()
        battery0 = {d.id: d.battery for d in self.drones}
        alive0 = {d.id for d in self.drones if d.battery > 0}
        # 1. preconditions at time t
        chosen: dict[str, Action] = {}
        targets: dict[str, tuple[int, int]] = {}  # the moves' cells, vacant at t
        for d in self.drones:
            if d.id not in alive0:
                continue
            a = actions.get(d.id, NOOP)
            if not isinstance(a, Action):
                a = Action(*a)
            if a.kind == "move":  # the precondition and the target in one look
                tgt = self.free_move_target(d, a.arg, occ)
                if tgt is None:
                    ev.invalid[d.id] = a
                    a = NOOP
                else:
                    targets[d.id] = tgt
            elif a.kind != "noop" and not self.precondition(d, a, occ):  # idling is always valid
                ev.invalid[d.id] = a
                a = NOOP
            chosen[d.id] = a
        ev.executed = dict(chosen)
        # 2. moves (contested targets block every contender)
        counts: dict[tuple[int, int], int] = {}
        for tgt in targets.values():
            counts[tgt] = counts.get(tgt, 0) + 1
        # 3. fire (all shots use positions at t; outcomes drawn in drone order)
        cell_hits: list[tuple[str, tuple[int, int]]] = []
        for d in self.drones:
            a = chosen.get(d.id)
            if a is None or not a.kind.startswith("fire"):
                continue
            d.payload -= 1
            self.shots_fired[d.id] += 1
            ev.fired[d.id] = a
            ok = self._succeeds()
            if a.kind == "fire_drone":
                e = self.by_id[a.arg or ""]
                ev.shots.append((d.id, d.pos, e.pos, ok))
                if ok:
                    ev.hits.setdefault(e.id, []).append(d.id)
            elif a.kind == "fire_cctv":
                c = self.cctv_by_id[a.arg or ""]
                ev.shots.append((d.id, d.pos, c.pos, ok))
                if ok:
                    ev.hits.setdefault(c.id, []).append(d.id)
            else:
                ev.shots.append((d.id, d.pos, d.pos, ok))
                if ok:
                    cell_hits.append((d.id, d.pos))
        for did, tgt in targets.items():
            d = self.by_id[did]
            if counts[tgt] == 1:
                ev.moved[did] = (d.pos, tgt)
                d.pos = tgt
            else:
                ev.blocked.append(did)
        for target, shooters in ev.hits.items():
            if target in self.by_id:
                self.by_id[target].battery -= cfg.hit_damage * len(shooters)
            else:
                cam = self.cctv_by_id[target]
                if cam.alive:
                    cam.alive = False
                    ev.destroyed_cctvs.append(cam.id)
        for shooter, cell in cell_hits:
            if self.values[cell] > 0:
                ev.destroyed_value[shooter] = float(self.values[cell])
                self.values[cell] = 0.0
                ev.destroyed_cells.append(cell)
            for cam in self.cctvs:
                if cam.pos == cell and cam.alive:
                    cam.alive = False
                    ev.destroyed_cctvs.append(cam.id)
        # 4. battery drain, deaths, kill credit (opposing-team shooters only: a teammate's
        # shot downs a drone but is no kill; every hitting opponent shares the one victim)
        for d in self.drones:
            if d.id not in alive0:
                continue
            ev.battery_drained[d.id] = min(cfg.battery_drain, max(d.battery, 0.0))
            d.battery -= cfg.battery_drain
            if d.battery <= 0:
                d.battery = 0.0
                ev.downed.append(d.id)
                opponents = [s for s in ev.hits.get(d.id, []) if self.by_id[s].team != d.team]
                for shooter in opponents:
                    ev.killed.setdefault(shooter, []).append(d.id)
                    self.kills[shooter] += 1
                if opponents:
                    self.enemies_downed[self.by_id[opponents[0]].team].add(d.id)
            ev.battery_used[d.id] = battery0[d.id] - d.battery
        ev.value_after = float(self.values.sum())
        self.t += 1
        self.invalidate()
        if self.neutralised_at is None and self.blue_won():
            self.neutralised_at = self.t
        if self.disarmed_at is None and self.no_armed_red():
            self.disarmed_at = self.t
        self.comm = self._draw_comm()
        self.last_events = ev
        return ev

    # ------------------------------------------------------------ episode end
    def blue_won(self) -> bool:
        """All RED drones are down while some BLUE drone is still operational."""
        return self.config.n_red > 0 and not self.alive(RED) and bool(self.alive(BLUE))

    def no_armed_red(self) -> bool:
        """No RED drone is left that could still fire (down or out of payload), while some
        BLUE drone is operational: the threat is over even if disarmed RED drones fly on."""
        return (self.config.n_red > 0 and bool(self.alive(BLUE))
                and not any(e.payload > 0 for e in self.alive(RED)))

    def blue_lost(self) -> bool:
        return not self.alive(BLUE)

    def done(self) -> bool:
        """All RED down (BLUE wins if it has a drone left) or all BLUE down."""
        return self.blue_lost() or (self.config.n_red > 0 and not self.alive(RED))

    def truncated(self) -> bool:
        return self.t >= self.config.max_steps

    def copy_config(self, **changes: Any) -> WorldConfig:
        return replace(self.config, **changes)
