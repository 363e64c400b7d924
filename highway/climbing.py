"""Highway instances where W-A-M (Algorithm 3) has to climb lattice levels.

On the seed's highway the least status set (LSS) is feasible, so W-A-M answers at level 0 in
under a millisecond.  Here it is not, and the first feasible level is ``2 * escorts + 1``:

- a green car ``G`` has received a request from the car ``R`` behind it in the lane on its right
  to shift left onto ``G``'s cell; green is obliged to agree (``green_kind``), so LSS holds
  ``O/P/Do ok(G, R, go_left(R))``;
- agreeing reserves that cell for ``R`` and ``keep_clear`` then forbids ``G`` to stay: doing
  nothing is infeasible, ``G`` must also do one motion (level +1, its permission is in LSS);
- the convoy rule below (``CONVOY``) makes an agreement announced to each of ``G``'s
  ``escorts`` cars with a ``req`` that no norm permits, so each needs ``Do`` and ``P`` (+2).

The objectives are highway_objectives.norms's LSP, EMP, CSP (anti-monotonic penalties over motion
atoms): the motions that leave the cell score differently, so the front has several points and
the LSS is not optimal (it is not even feasible).  Every feasible status set contains a feasible
set of the first feasible level (LSS plus the announcements plus one motion), so W-A-M's answer is
a POSS here (engine.reference_pareto's caveat does not bite) and can be checked against the
engine's front and the brute-force one.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any

import engine
from highway import NORMS, OBJECTIVES, Car, Scenario, generate

# Extra rules on top of highway_objectives.norms (the file stays as the seed has it).
CONVOY = '''
# A car that agrees to a lane change asks each of its escorts to let it move aside.
# lint: ignore cross-agent (the escorts are read from the state)
constraint announce_agreement "An agreement is announced to every escort":
    do req(C, C2, go_right(C)) when do ok(C, C1, A), escort(C, C2).
'''


@dataclass
class Climb:
    """One instance: the scenario, its state (with the request and the escorts) and the car."""

    scenario: Scenario
    state: dict[str, list[list[Any]]]
    car: str
    requester: str
    escorts: tuple[str, ...]

    @property
    def first_feasible_level(self) -> int:
        return 2 * len(self.escorts) + 1


def program() -> engine.Program:
    """highway_objectives.norms plus the convoy rule."""
    text = OBJECTIVES.read_text(encoding="utf-8").replace(
        'include "highway.norms".', f'include "{NORMS.as_posix()}".') + CONVOY
    return engine.load(text, include_roots=[NORMS.parent])


def instance(cars: int, escorts: int, lanes: int = 3, length: int = 40, seed: int = 0) -> Climb:
    """``cars`` cars of each colour on a ``lanes``-lane road (seeded), with green car ``g1`` put in
    lane 1 and the requester (``r1``) behind it in lane 2 so that its shift left lands on
    ``g1``'s cell; the escorts are ``escorts`` other cars (by name)."""
    if cars < 1 or lanes < 2:
        raise ValueError("need at least one car of each colour and two lanes")
    sc = generate(cars, cars, cars, lanes, length, seed=seed)
    g, r = sc.cars["g1"], sc.cars["r1"]
    rng = random.Random(seed)
    g_col = rng.randint(max(2, r.speed + 1), 9)
    _place(sc, g, 1, g_col)
    _place(sc, r, 2, g_col - r.speed)
    others = sorted(n for n in sc.cars if n not in ("g1", "r1"))
    if escorts > len(others):
        raise ValueError(f"{escorts} escorts asked for, only {len(others)} other cars")
    chosen = tuple(sorted(rng.sample(others, escorts)))
    sc.messages = ["req(r1,g1,go_left(r1))"]
    state = sc.state()
    state["escort"] = [["g1", e] for e in chosen]
    return Climb(sc, state, "g1", "r1", chosen)


def _place(sc: Scenario, car: Car, lane: int, col: int) -> None:
    """Move ``car`` to (lane, col); a car already there swaps with it (no collision)."""
    for other in sc.cars.values():
        if other is not car and (other.lane, other.col) == (lane, col):
            other.lane, other.col = car.lane, car.col
    car.lane, car.col = lane, col
