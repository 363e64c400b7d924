"""FSS scaling: every BLUE drone's LSS and CASs on random dense GUARDIAN states.

For 16 to 512 BLUE drones (1:1 RED) on a 64x64 grid, the median time per state to compute
every BLUE drone's least status set and concurrent action sets

- through the engine (``Program.solve(state, mode="cas")``: one grounding, one enumeration), and
- through the reference Algorithms 11-12 (``engine.reference``: LSS, then the exhaustive
  ethical-status-set enumeration, one status set per CAS) on the same ground program,

side by side in one run, with their ratio and each one's cost per BLUE drone (per state the
fastest of ``--repeats`` runs, then the median over states). The cost per drone must stay flat
as the swarm grows: one grounding answers every drone, a drone's part of the ground program
depends on its neighbourhood, not on the number of drones, and from ``engine.batches.SPLIT_GROUPS``
drones on the search runs in batches of drones, one solver each (in one solver for all, clasp's
cost per model grows with the whole ground program). The last line is the cost per drone at the
largest size over that at 64 drones.

On one grid the swarm gets denser as it grows, and so does each drone's part of the problem: on
64x64 a BLUE drone has 0.45 drones in fire range at 64 BLUE and 3.9 at 512, and the state has
28.5 rows per BLUE drone at 64 against 36.5 at 512 (the column "state rows per drone").
``--constant-density`` grows the grid with the swarm instead (side ``--grid`` x sqrt(BLUE / 64)),
so that every size has the density of 64 BLUE on ``--grid``: the engine's own scaling, apart
from the workload's. Grounding the state for the reference (clingo) is
*not* counted in its time, which favours the reference. Both must give the same CASs: the
script checks it on every state. The seed's Table 5.2 reports 215.6 / 446.8 / 554.9 ms of CAS
computation per step.

    python benchmarks/fss_scaling.py            # the full table (16 to 512 drones, 9 states each)
    python benchmarks/fss_scaling.py --quick    # CI size
    python benchmarks/fss_scaling.py --sizes 64 128 256 512 --clock cpu --constant-density
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import engine  # noqa: E402
from engine import reference  # noqa: E402
from learning.facts import state_facts  # noqa: E402
from learning.world import World, WorldConfig  # noqa: E402

SEED_TABLE_5_2 = {16: 215.6, 32: 446.8, 64: 554.9}
SIZES = [16, 32, 64, 128, 256, 512]


def dense_world(n_blue: int, grid: int, seed: int) -> World:
    """A random state with every cell valued (Uniform(0, 100)) and random non-overlapping drones."""
    return World(WorldConfig(grid=(grid, grid), n_blue=n_blue, n_red=n_blue), seed=seed)


def engine_answer(program: engine.Program, facts) -> dict[str, tuple]:
    answer = program.solve(facts, mode="cas")
    return {g: (tuple(a.lss) if a.lss is not None else None, tuple(map(tuple, a.cas)))
            for g, a in answer.agents.items()}


def reference_answer(ground, blue: list[str]) -> dict[str, tuple]:
    out = {}
    views = reference.GroupView.per_agent(ground)  # one pass to split the program by agent
    for drone in blue:
        view = views.get(drone) or reference.GroupView.of(ground, drone)
        lss = reference.algorithm11(view, frozenset(), drone)
        if lss is None:
            out[drone] = (None, ())
            continue
        sets = reference.algorithm12(view, drone, None, exhaustive=True, project=True) or []
        cas = sorted(sorted(a for op, a in ss if op == "Do") for ss in sets)
        out[drone] = (tuple(sorted(f"{op} {a}" for op, a in lss)), tuple(map(tuple, cas)))
    return out


CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def best_of(repeats: int, job, clock=time.perf_counter):
    """(result, the fastest of ``repeats`` timed runs): other jobs on a shared machine only
    ever add time, so the minimum is the least disturbed measurement."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = clock()
        result = job()
        best = min(best, clock() - start)
    return result, best


def grid_for(n_blue: int, grid: int, constant_density: bool) -> int:
    """The grid side for this many BLUE drones: ``grid``, or with ``constant_density`` the side
    that keeps the drones per cell of 64 BLUE (and 64 RED) on ``grid`` x ``grid``."""
    return max(grid, round(grid * math.sqrt(n_blue / 64))) if constant_density else grid


def run(sizes: list[int], states: int, grid: int, repeats: int = 3, clock=time.perf_counter,
        constant_density: bool = False) -> list[dict]:
    program = engine.load(ROOT / "norms" / "guardian.norms")
    rows = []
    for n in sizes:
        t_engine, t_ref, state_rows = [], [], []
        side = grid_for(n, grid, constant_density)
        for k in range(states):
            world = dense_world(n, side, seed=1000 * n + k)
            facts = state_facts(world)
            state_rows.append(sum(len(rows_of) for rows_of in facts.values()))
            ours, seconds = best_of(repeats, lambda: engine_answer(program, facts), clock)
            t_engine.append(seconds)
            ground = program.ground(facts)
            theirs, seconds = best_of(repeats, lambda: reference_answer(ground, [f[0] for f in facts["blue"]]), clock)
            t_ref.append(seconds)
            mismatch = [d for d in theirs if theirs[d][1] != ours.get(d, (None, ()))[1]]
            if mismatch:
                raise SystemExit(f"CAS mismatch for {mismatch[:3]} at n={n}, state {k}: a bug to report")
        e, r = statistics.median(t_engine) * 1000, statistics.median(t_ref) * 1000
        rows.append({"blue": n, "grid": side, "rows_per_drone": statistics.mean(state_rows) / n,
                     "engine_ms": e, "reference_ms": r, "ratio": r / e, "seed_ms": SEED_TABLE_5_2.get(n),
                     "engine_us_per_drone": 1000 * e / n, "reference_us_per_drone": 1000 * r / n})
    return rows


def table(rows: list[dict]) -> str:
    lines = ["| BLUE drones | grid | state rows per drone | engine (clingo) ms | engine us per drone "
             "| reference Alg. 11-12 ms | reference us per drone | reference / engine | seed Table 5.2 ms |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for row in rows:
        seed = f"{row['seed_ms']:.1f}" if row["seed_ms"] else "-"
        lines.append(f"| {row['blue']} | {row['grid']}x{row['grid']} | {row['rows_per_drone']:.1f} "
                     f"| {row['engine_ms']:.1f} | {row['engine_us_per_drone']:.0f} "
                     f"| {row['reference_ms']:.1f} | {row['reference_us_per_drone']:.0f} | {row['ratio']:.1f}x | {seed} |")
    return "\n".join(lines)


def flatness(rows: list[dict]) -> str:
    """The engine's cost per drone at the largest size over that at 64 drones (1.0: flat)."""
    per_drone = {row["blue"]: row["engine_us_per_drone"] for row in rows}
    base, top = 64 if 64 in per_drone else min(per_drone), max(per_drone)
    return f"engine us per drone, {top} vs {base} drones: {per_drone[top] / per_drone[base]:.2f}x"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="CI size: 16 and 256 drones (256: solved in batches), 2 states")
    parser.add_argument("--sizes", type=int, nargs="+", default=SIZES)
    parser.add_argument("--states", type=int, default=9, help="random states per size (median over them)")
    parser.add_argument("--grid", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per state (the fastest counts)")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                        help="wall time, or this process's CPU time (less disturbed by other jobs)")
    parser.add_argument("--constant-density", action="store_true",
                        help="grow the grid with the swarm (side --grid x sqrt(BLUE / 64)): every size at "
                             "the density of 64 BLUE on --grid")
    args = parser.parse_args(argv)
    if args.grid < 1 or args.grid > 1000:
        parser.error("--grid must be 1 to 1000 cells a side")
    cells = {n: grid_for(n, args.grid, args.constant_density) ** 2 for n in args.sizes}
    if any(n < 1 or 2 * n > cells[n] for n in args.sizes) or args.states < 1 or args.repeats < 1:
        parser.error("sizes need 1 <= 2 x BLUE <= grid cells (1:1 RED); --states and --repeats at least 1")
    sizes, states, repeats = ([16, 256], 2, 1) if args.quick else (args.sizes, args.states, args.repeats)
    density = ", constant density" if args.constant_density else ""
    print(f"({args.clock} clock{density})")
    rows = run(sizes, states, args.grid, repeats, CLOCKS[args.clock], args.constant_density)
    print(table(rows))
    print(flatness(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
