"""The engine against the seed's Table 5.2: per-step CAS computation on 64x64 at 1:1.

The seed reports, for 16, 32 and 64 BLUE drones (25 episodes of at most 200 steps), the time per
step of GUARDIAN's "CAS computation": 215.6 / 446.8 / 554.9 ms (mean). Here the same quantity
is every alive BLUE drone's action mask (which of its catalogue actions are concurrent action
sets, ``learning.masks.NormMasks.masks``) in the states of masked-random episodes, on both of
the engine's paths, measured on the same states in one run:

- clingo: ``Program.session().which_cas`` (engine/session.py), one grounding per step;
- vectorised: the numpy backend (``Program.vectorised()``), no clingo call per step.

It prints the mean and standard deviation over the steps (as the seed does), the median, and
the seed's mean divided by the engine's (target: >= 25x). Each path answers the first state once
untimed: what happens once per rule set (parsing the program into a session) is no per-step cost. The policy is not the seed's (no
QMIX here), so the states differ in detail from the seed's; the configuration is the same.

    python benchmarks/table_5_2.py                 # 3 episodes of 40 steps per size
    python benchmarks/table_5_2.py --quick         # CI size
    python benchmarks/table_5_2.py --clock cpu     # process CPU time (a contended machine)
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import learning  # noqa: E402
from learning.masks import NormMasks  # noqa: E402

NORMS = str(ROOT / "norms" / "guardian.norms")
SEED_TABLE_5_2 = {16: (215.576, 54.560), 32: (446.760, 131.920), 64: (554.856, 92.096)}
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def episode_states(blue: int, episodes: int, steps: int, seed: int):
    """(world, catalogue) of every step of masked-random episodes, one state at a time."""
    for episode in range(episodes):
        env = learning.parallel_env(grid=64, blue=blue, norms=None, seed=seed + episode, max_steps=steps)
        obs, _ = env.reset(seed=seed + episode)
        rng = np.random.default_rng(seed + episode)
        while env.agents:
            yield env.world, env.catalogue
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
            obs, *_ = env.step(acts)


def measure(blue: int, episodes: int, steps: int, seed: int, clock) -> dict[str, list[float]]:
    """Milliseconds per step of each path's masks, on the same states; the paths must agree."""
    paths = {"clingo": NormMasks(NORMS, mask_path="clingo"), "vectorised": NormMasks(NORMS, mask_path="fast")}
    times: dict[str, list[float]] = {name: [] for name in paths}
    for step, (world, catalogue) in enumerate(episode_states(blue, episodes, steps, seed)):
        if step == 0:  # once per rule set, not per step: the session parses the program, numpy warms up
            for masks in paths.values():
                masks.masks(world, catalogue)
        answers = {}
        for name, masks in paths.items():
            start = clock()
            answers[name] = masks.masks(world, catalogue)
            times[name].append(1000 * (clock() - start))
        clingo, fast = answers["clingo"].masks, answers["vectorised"].masks
        if any(clingo[d].tolist() != fast[d].tolist() for d in clingo):
            raise SystemExit(f"the clingo and vectorised masks differ at {blue} drones: a bug to report")
    return times


def table(rows: list[tuple[int, dict[str, list[float]]]]) -> str:
    lines = ["| BLUE drones | steps | seed Table 5.2 ms | clingo (session) ms | clingo median ms | seed / clingo "
             "| vectorised ms | vectorised median ms | seed / vectorised |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for blue, times in rows:
        mean, sd = SEED_TABLE_5_2[blue]
        cells = [f"{blue}", f"{len(times['clingo'])}", f"{mean:.1f} ± {sd:.1f}"]
        for name in ("clingo", "vectorised"):
            ms = times[name]
            ours = statistics.fmean(ms)
            spread = statistics.stdev(ms) if len(ms) > 1 else 0.0
            cells += [f"{ours:.1f} ± {spread:.1f}", f"{statistics.median(ms):.1f}", f"{mean / ours:.0f}x"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: 16 drones, one episode of 5 steps")
    parser.add_argument("--sizes", type=int, nargs="+", default=sorted(SEED_TABLE_5_2),
                        choices=sorted(SEED_TABLE_5_2))
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=40, help="at most this many steps per episode")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                        help="wall time, or this process's CPU time (less disturbed by other jobs)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.steps < 1:
        parser.error("--episodes and --steps must be at least 1")
    sizes, episodes, steps = ([16], 1, 5) if args.quick else (args.sizes, args.episodes, args.steps)
    rows = [(blue, measure(blue, episodes, steps, args.seed, CLOCKS[args.clock])) for blue in sizes]
    print(f"({args.clock} clock)")
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
