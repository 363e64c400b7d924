"""GUARDIAN step time: no norms, clingo masks, fast masks, and the reference Algorithm 12.

For 16/32/64 BLUE drones at 1:1 on 64x64 and 128x128: the median env step time without norms,
with the clingo mask path and with the vectorised fast path (``learning.bench``), and, on a
state of the same configuration in the same run, the time of the reference Algorithms 11-12
(``engine.reference``, on ``Program.ground``; grounding not counted) for every BLUE drone.
The seed's Table 5.2 reports 215.6 / 446.8 / 554.9 ms of CAS computation per step.

    python benchmarks/guardian_step.py           # the full table
    python benchmarks/guardian_step.py --quick   # CI size
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import engine  # noqa: E402
from engine import reference  # noqa: E402
from learning.bench import measure  # noqa: E402
from learning.facts import state_facts  # noqa: E402
from learning.world import World, WorldConfig  # noqa: E402

NORMS = str(ROOT / "norms" / "guardian.norms")


def reference_ms(program: engine.Program, grid: int, blue: int, seed: int) -> float:
    world = World(WorldConfig(grid=(grid, grid), n_blue=blue, n_red=blue), seed=seed)
    facts = state_facts(world)
    ground = program.ground(facts)
    best = float("inf")
    for _ in range(3):  # the fastest of three runs: other jobs only ever add time
        start = time.perf_counter()
        views = reference.GroupView.per_agent(ground)  # one pass to split the program by agent
        for (drone,) in facts["blue"]:
            view = views.get(drone) or reference.GroupView.of(ground, drone)
            if reference.algorithm11(view, frozenset(), drone) is not None:
                reference.algorithm12(view, drone, None, exhaustive=True, project=True)
        best = min(best, time.perf_counter() - start)
    return 1000 * best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: 64x64, 16 BLUE, 5 steps")
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    grids, blues, steps = ([64], [16], 5) if args.quick else ([64, 128], [16, 32, 64], args.steps)
    program = engine.load(NORMS)
    print("| grid | BLUE | step, no norms ms | step, clingo masks ms | clingo masks ms | step, fast masks ms "
          "| fast masks ms | reference Alg. 11-12 ms | step with norms / without |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for grid in grids:
        for blue in blues:
            plain = measure(grid, blue, None, steps, args.seed)
            clingo_row = measure(grid, blue, NORMS, steps, args.seed, mask_path="clingo")
            fast_row = measure(grid, blue, NORMS, steps, args.seed, mask_path="fast")
            ref = reference_ms(program, grid, blue, args.seed)
            print(f"| {grid} | {blue} | {plain['step_ms']:.1f} | {clingo_row['step_ms']:.1f} | "
                  f"{clingo_row['mask_ms']:.1f} | {fast_row['step_ms']:.1f} | {fast_row['mask_ms']:.1f} | "
                  f"{ref:.1f} | {fast_row['step_ms'] / plain['step_ms']:.1f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
