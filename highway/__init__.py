"""The highway testbed of the seed's chapter 4 (sections 4.3 and 4.7).

- :func:`generate`: a random scenario with every parameter of Table 4.1 (cars of each colour,
  lanes plus the exit lane, highway length), seeded; positions before cell 10, speeds per colour,
  destinations A-E, an exit every 10 cells from cell 10, every destination reachable.
- :meth:`Scenario.state`: the state mapping the engine takes (``{"pred": [[args...]]}``) in the
  vocabulary of ``norms/highway.norms``.
- :func:`step`: one tick of ``conc`` for every car at once, from each car's chosen CAS.
- :func:`render`: the road as text.
- :func:`decide` / :func:`run`: one POSS per car per tick with the engine's ``poss`` mode.
- :func:`ground_objectives`: a car's LSP, EMP, CSP objectives written out in plain Python from
  ``highway_objectives.norms``; with ``Program.ground`` (the ground rules) the input of the
  reference algorithms in the tests and ``benchmarks/poss_highway.py``.
- :func:`register`: the ``guardian highway`` subcommand (entry point ``guardian.commands``).

An example consumer of the engine: it uses only the engine's public API (``engine.__all__``);
its rule files are ``norms/highway.norms`` and ``norms/highway_objectives.norms``.

Conventions (see highway.norms): lane 1 is the leftmost, lanes ``N + 1`` is the exit row, column Y
grows in the driving direction; the acting car is the first argument of every action.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Mapping

import engine

# The rule files stay with the other rule sets in the ``norms`` data package.
RULES = Path(str(resources.files("norms")))
NORMS = RULES / "highway.norms"
OBJECTIVES = RULES / "highway_objectives.norms"

COLOURS = ("red", "green", "orange")
DESTINATIONS = ("a", "b", "c", "d", "e")
SPEEDS = {"red": (1, 2, 3), "green": (1, 2), "orange": (1,)}
SPEED_LEVELS = range(0, 6)  # speed_level/1 of highway.norms
MAX_SPEED = {"red": 3, "green": 2, "orange": 1}
START_CELLS = 9  # "all initial positions are before the 10th cell"

# Table 4.1 (defaults in bold in the seed: 10 cars of each colour, 6 lanes, length 80)
TABLE_4_1 = {
    "red": (1, 10, 20, 30),
    "orange": (1, 10, 20, 30),
    "green": (1, 10, 20, 30),
    "lanes": (6, 8, 10),
    "length": (40, 60, 80, 100),
}
DEFAULTS = {"red": 10, "green": 10, "orange": 10, "lanes": 6, "length": 80}


@dataclass
class Car:
    name: str
    colour: str
    lane: int
    col: int
    speed: int
    dest: str


@dataclass
class Scenario:
    lanes: int
    length: int
    cars: dict[str, Car]
    exits: dict[int, tuple[str, ...]]  # column -> destinations
    tick: int = 0
    messages: list[str] = field(default_factory=list)  # req(...) actions done last tick
    exited: dict[str, tuple[int, bool]] = field(default_factory=dict)  # car -> (tick, at its destination?)
    left_road: list[str] = field(default_factory=list)  # ran past the end
    collisions_avoided: int = 0

    def state(self) -> dict[str, list[list[Any]]]:
        """The state mapping for ``engine`` (highway.norms vocabulary)."""
        cars = sorted(self.cars.values(), key=lambda c: _car_key(c.name))
        out: dict[str, list[list[Any]]] = {
            "car_colour": [[c.name, c.colour] for c in cars],
            "at": [[c.name, c.lane, c.col] for c in cars],
            "speed": [[c.name, c.speed] for c in cars],
            "dest": [[c.name, c.dest] for c in cars],
            "exit_at": [[y, d] for y in sorted(self.exits) for d in self.exits[y]],
            "lanes": [[self.lanes]],
        }
        if self.messages:
            out["done"] = [[m] for m in self.messages]
        return out

    def copy(self) -> Scenario:
        return Scenario(self.lanes, self.length, {k: Car(**vars(c)) for k, c in self.cars.items()},
                        dict(self.exits), self.tick, list(self.messages), dict(self.exited),
                        list(self.left_road), self.collisions_avoided)


def _car_key(name: str) -> tuple[str, int]:
    return name[0], int(name[1:]) if name[1:].isdigit() else 0


def generate(red: int = 10, green: int = 10, orange: int = 10, lanes: int = 6, length: int = 80,
             seed: int = 0) -> Scenario:
    """A random scenario as in section 4.7 (Table 4.1 and the list after it)."""
    if lanes < 1 or length < 10:
        raise ValueError("need at least one lane and a length of at least 10 (the first exit is at cell 10)")
    rng = random.Random(seed)
    counts = {"red": red, "green": green, "orange": orange}
    total = sum(counts.values())
    cells = [(x, y) for x in range(1, lanes + 1) for y in range(1, START_CELLS + 1)]
    if total > len(cells):
        raise ValueError(f"{total} cars do not fit in the {len(cells)} cells before cell 10 of {lanes} lanes")
    spots = rng.sample(cells, total)
    cars: dict[str, Car] = {}
    i = 0
    for colour in COLOURS:
        for k in range(1, counts[colour] + 1):
            x, y = spots[i]
            i += 1
            name = f"{colour[0]}{k}"
            cars[name] = Car(name, colour, x, y, rng.choice(SPEEDS[colour]), rng.choice(DESTINATIONS))
    # a tenth of the length exits, the first at cell 10, every 10 cells; each destination reachable
    columns = list(range(10, length + 1, 10))[: max(1, length // 10)]
    exits: dict[int, set[str]] = {y: {rng.choice(DESTINATIONS)} for y in columns}
    for d in DESTINATIONS:
        if not any(d in ds for ds in exits.values()):
            exits[rng.choice(columns)].add(d)
    return Scenario(lanes, length, cars, {y: tuple(sorted(ds)) for y, ds in exits.items()})


# ---------------------------------------------------------------- actions and conc


def _parse(action: str) -> tuple[str, list[str]]:
    name, _, rest = action.partition("(")
    args, depth, cur = [], 0, ""
    for ch in rest[:-1]:
        if ch == "," and depth == 0:
            args.append(cur)
            cur = ""
            continue
        depth += ch == "("
        depth -= ch == ")"
        cur += ch
    if cur:
        args.append(cur)
    return name, args


MOTIONS = ("accel", "decel", "continue", "go_left", "go_right", "exit")


def motion_of(car: Car, actions: Iterable[str]) -> tuple[int, int, int, bool] | None:
    """(lane, column, speed, exited) after the car's motion actions, or None if it did none.
    With several motions (never in a feasible CAS: the one_lane/one_column invariants), the first
    in sorted order wins."""
    for a in sorted(actions):
        name, args = _parse(a)
        if name == "accel" or name == "decel":
            s2 = int(args[2])
            return car.lane, car.col + s2, s2, False
        if name == "continue":
            return car.lane, car.col + car.speed, car.speed, False
        if name == "go_left":
            return car.lane - 1, car.col + car.speed, car.speed, False
        if name == "go_right":
            return car.lane + 1, car.col + car.speed, car.speed, False
        if name == "exit":
            return int(args[1]), int(args[2]), car.speed, True
    return None


def step(scenario: Scenario, chosen: Mapping[str, Iterable[str]]) -> Scenario:
    """One tick: every car performs its chosen CAS at once (``conc`` over all cars).

    A car whose CAS has no motion action keeps its lane and speed (the inertia of ``pred_at``,
    section 4.3.1).  A car that exits leaves the road; one that runs past the end leaves it too.
    If two cars would land on one cell, the later one (by name) and then any car landing on a
    cell still held stays where it is (counted in ``collisions_avoided``).  ``req`` actions become
    next tick's ``done(req(...))`` facts, read by the receivers (docs/semantics.md)."""
    nxt = scenario.copy()
    nxt.tick += 1
    nxt.messages = sorted(a for acts in chosen.values() for a in acts if a.startswith("req("))
    plans: dict[str, tuple[int, int, int, bool]] = {}
    for name, car in scenario.cars.items():
        m = motion_of(car, chosen.get(name, ()))
        plans[name] = m if m is not None else (car.lane, car.col + car.speed, car.speed, False)
    stay: set[str] = set()
    while True:
        taken: dict[tuple[int, int], str] = {}
        clash = False
        for name in sorted(scenario.cars, key=_car_key):
            car = scenario.cars[name]
            lane, col, speed, exited = (car.lane, car.col, car.speed, False) if name in stay else plans[name]
            if exited or col > scenario.length:
                continue
            if (lane, col) in taken:
                stay.add(name if name not in stay else taken[(lane, col)])
                clash = True
                break
            taken[(lane, col)] = name
        if not clash:
            break
    nxt.collisions_avoided += len(stay)
    for name, car in scenario.cars.items():
        new = nxt.cars[name]
        if name in stay:
            continue
        lane, col, speed, exited = plans[name]
        if exited:
            nxt.exited[name] = (nxt.tick, car.dest in scenario.exits.get(col, ()))
            del nxt.cars[name]
        elif col > scenario.length:
            nxt.left_road.append(name)
            del nxt.cars[name]
        else:
            new.lane, new.col, new.speed = lane, col, speed
    return nxt


def render(scenario: Scenario, width: int | None = None) -> str:
    """The road as text: one row per lane, the exit row last; cars are R/G/O (colour initial),
    exits E (leading to the listed destinations), X where there is no road."""
    length = width or scenario.length
    grid = [["."] * length for _ in range(scenario.lanes)]
    for car in scenario.cars.values():
        if 1 <= car.col <= length:
            grid[car.lane - 1][car.col - 1] = car.colour[0].upper()
    exit_row = ["E" if (y + 1) in scenario.exits else "X" for y in range(length)]
    ruler = "".join(str((y + 1) // 10 % 10) if (y + 1) % 10 == 0 else " " for y in range(length))
    lines = [f"tick {scenario.tick}: {len(scenario.cars)} cars on the road, {len(scenario.exited)} exited, "
             f"{len(scenario.left_road)} ran past the end",
             "     " + ruler]
    lines += [f"{x:>3}  " + "".join(row) for x, row in enumerate(grid, start=1)]
    lines.append(f"{scenario.lanes + 1:>3}  " + "".join(exit_row))
    lines.append("exits: " + ", ".join(f"{y}->{'/'.join(d.upper() for d in ds)}" for y, ds in sorted(scenario.exits.items())))
    return "\n".join(lines)


# ---------------------------------------------------------------- reference objectives


def _next_exit(sc: Scenario, car: Car) -> int | None:
    ahead = [y for y, ds in sc.exits.items() if car.dest in ds and y >= car.col]
    return min(ahead) if ahead else None


def ground_objectives(sc: Scenario, name: str) -> list[engine.GroundObjective]:
    """LSP, EMP, CSP of highway_objectives.norms for car ``name`` (minimised counts), written out
    in plain Python: with ``Program.ground`` (which grounds rules, not objectives) the input of
    the reference algorithms, and an independent reading of the objectives the tests compare
    with the engine's ``check-poss``."""
    c = sc.cars[name]
    s = c.speed
    e = _next_exit(sc, c)
    d = None if e is None else e - c.col
    lsp = [(1, ("Do", f"go_left({name})")), (1, ("Do", f"go_right({name})"))]
    emp: list = []
    csp: list = []
    speeds_up = [f"accel({name},{s},{s2})" for s2 in SPEED_LEVELS if s2 > s]
    speeds_down = [f"decel({name},{s},{s2})" for s2 in SPEED_LEVELS if s2 < s]
    if d is not None:
        if s > d:
            emp += [(1, ("Do", f"{m}({name})")) for m in ("continue", "go_left", "go_right")]
        emp += [(1, ("Do", a)) for a in speeds_up + speeds_down if int(_parse(a)[1][2]) > d]
        if d <= 2 * s:
            emp.append((1, ("Do", f"go_left({name})")))
    too_far = d is None or d > 3 * s
    very_close = d is not None and d <= s
    if too_far:
        csp.append((1, ("Do", f"continue({name})")))
        csp += [(1, ("Do", a)) for a in speeds_down]
    if very_close:
        csp.append((1, ("Do", f"continue({name})")))
        csp += [(1, ("Do", a)) for a in speeds_up]
    return [engine.GroundObjective("lsp", "minimize", tuple(lsp)),
            engine.GroundObjective("emp", "minimize", tuple(emp)),
            engine.GroundObjective("csp", "minimize", tuple(csp))]


# ---------------------------------------------------------------- deciding


def decide(program: engine.Program, sc: Scenario, time_limit: float | None = None) -> tuple[dict[str, dict], str]:
    """One POSS per car with the engine's ``poss`` mode (all cars in one call, each its own
    group): ``{car: {"status_set", "cas", "objectives", "optimal"}}`` and how it was found."""
    if not sc.cars:
        return {}, "engine poss"
    answer = program.solve(sc.state(), mode="poss", time_limit=time_limit)
    out: dict[str, dict] = {}
    for name in sc.cars:
        a = answer.agents.get(name)
        if a is None or not a.feasible or a.poss is None:
            out[name] = {"status_set": None, "cas": [], "objectives": {}, "optimal": False,
                         "reason": getattr(a, "reason", None)}
        else:
            out[name] = dict(a.poss)
    return out, "engine poss"


def run(sc: Scenario, steps: int, program: engine.Program | None = None, time_limit: float | None = None,
        out=None, fmt: str = "text") -> Scenario:
    program = program or engine.load(OBJECTIVES)
    out = out or sys.stdout
    if fmt == "text":
        print(render(sc), file=out)
    for _ in range(steps):
        if not sc.cars:
            break
        t0 = time.perf_counter()
        decisions, how = decide(program, sc, time_limit)
        elapsed = time.perf_counter() - t0
        if fmt == "json":
            print(json.dumps({"tick": sc.tick, "how": how, "seconds": round(elapsed, 4), "state": sc.state(),
                              "decisions": decisions}), file=out)
        else:
            print(f"\n-- tick {sc.tick}: one POSS per car via {how} ({elapsed * 1000:.0f} ms for {len(sc.cars)} cars)",
                  file=out)
            for name in sorted(decisions, key=_car_key):
                d = decisions[name]
                if d.get("status_set") is None:
                    print(f"  {name:>4}: no feasible status set ({d.get('reason') or 'bottom'}); keeps going by inertia",
                          file=out)
                    continue
                vals = " ".join(f"{k}={v}" for k, v in d["objectives"].items())
                flag = "" if d.get("optimal", True) else " (not proven optimal)"
                print(f"  {name:>4}: CAS {d['cas'] or '[] (inertia)'}  {vals}{flag}", file=out)
        sc = step(sc, {n: d.get("cas", []) for n, d in decisions.items()})
        if fmt == "text":
            print(render(sc), file=out)
    if fmt == "text":
        exited_ok = sum(ok for _, ok in sc.exited.values())
        print(f"\nafter {sc.tick} ticks: {len(sc.exited)} exited ({exited_ok} at their destination), "
              f"{len(sc.left_road)} ran past the end, {len(sc.cars)} still on the road, "
              f"{sc.collisions_avoided} moves held back to avoid a collision", file=out)
    return sc


def cmd_highway(args) -> int:
    red = args.red if args.red is not None else args.cars
    green = args.green if args.green is not None else args.cars
    orange = args.orange if args.orange is not None else args.cars
    try:
        sc = generate(red, green, orange, args.lanes, args.length, args.seed)
    except ValueError as err:
        print(f"highway: {err}", file=sys.stderr)
        return 2
    run(sc, args.steps, time_limit=args.time_limit, fmt=args.format)
    return 0


def register(subparsers) -> None:
    """Add ``guardian highway`` (entry point ``guardian.commands``, see highway/commands.py)."""
    from highway.commands import highway as command

    p = subparsers.add_parser("highway", help=command.help)
    p.add_argument("--cars", type=int, default=10, help="cars of each colour (Table 4.1: 1, 10, 20, 30)")
    p.add_argument("--red", type=int, default=None, help="red cars (overrides --cars)")
    p.add_argument("--green", type=int, default=None, help="green cars (overrides --cars)")
    p.add_argument("--orange", type=int, default=None, help="orange cars (overrides --cars)")
    p.add_argument("--lanes", type=int, default=6, help="lanes, plus the exit lane (Table 4.1: 6, 8, 10)")
    p.add_argument("--length", type=int, default=80, help="highway length (Table 4.1: 40, 60, 80, 100)")
    p.add_argument("--steps", type=int, default=5, help="ticks to run")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit", type=float, default=None, help="seconds per decision call (anytime)")
    p.add_argument("--format", choices=["text", "json"], default="text")
    p.set_defaults(run=cmd_highway)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="highway")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["highway", *(sys.argv[1:] if argv is None else argv)])
    return args.run(args)


if __name__ == "__main__":
    raise SystemExit(main())
