"""GUARDIAN step time: scaling old vs new, no norms, clingo masks, fast masks, reference Alg. 12.

First table: the median ``env.step`` at 16-512 BLUE drones (1:1, 64x64) without norms and
at 16/64 with ``guardian.norms`` on the fast path, in ms per step and per BLUE drone, for the
vectorised environment ("new") and, where tests/learning/oracle_v1 is present, the
per-drone implementation it replaced ("old"), measured one after the other in this run.

Second table: ``action_masks(suggestions)`` + ``env.step`` with the norms and an HQ suggestion
for every BLUE drone, the suggestions' masks derived from the drones' own answer (issue 13)
against a second engine evaluation (before), one after the other in this run.

For 16/32/64 BLUE drones at 1:1 on 64x64 and 128x128: the median env step time without norms,
with the clingo mask path and with the vectorised fast path (``learning.bench``), and, on a
state of the same configuration in the same run, the time of the reference Algorithms 11-12
(``engine.reference``, on ``Program.ground``; grounding not counted) for every BLUE drone.
The seed's Table 5.2 reports 215.6 / 446.8 / 554.9 ms of CAS computation per step.

    python benchmarks/guardian_step.py           # the full table
    python benchmarks/guardian_step.py --quick   # CI size
    python benchmarks/guardian_step.py --scaling-only
    python benchmarks/guardian_step.py --parts [--baseline DIR]   # ms per part of a step
    python benchmarks/guardian_step.py --compile   # numba's compile and cache-load seconds

``--parts`` prints the median CPU ms per step of each part of ``env.step`` without norms
(RED what-ifs, world transition, rewards, masks, observations, the rest) at 16/64/128 BLUE
(``--parts-blue``: others; the first step, where numba compiles or loads its kernels, is
left out of the median and reported as "first step ms");
with ``--baseline DIR`` (another checkout, e.g. ``git archive OLD learning engine norms |
tar -x -C DIR``) the same table for that code, the two measured in alternation in this run
(each in its own process, ``--rounds`` rounds, 3 by default, the median of the rounds) so
contention hits both.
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
ORACLE = ROOT / "tests" / "learning" / "oracle_v1"


def oracle_factory():
    """The per-drone environment of tests/learning/oracle_v1 (None outside a checkout)."""
    if not (ORACLE / "env.py").exists():
        return None
    sys.path.insert(0, str(ORACLE.parent))
    from oracle_v1 import env as oracle_env

    return oracle_env.raw_env


def scaling(blues: list[int], norm_blues: list[int], steps: int, seed: int,
            old_up_to: int, clock: str) -> None:
    """ms per step and per BLUE drone, old vs new (old only up to ``old_up_to`` BLUE)."""
    old = oracle_factory()
    print(f"Median env.step over {steps} masked-random steps, 64x64, 1:1, greedy RED; "
          f"{'process CPU time' if clock == 'cpu' else 'wall time'}")
    print()
    print("| norms | BLUE | RED | old ms/step | new ms/step | old ms/BLUE drone | "
          "new ms/BLUE drone | speed-up |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    rows = [(None, b) for b in blues] + [(NORMS, b) for b in norm_blues]
    for norms, blue in rows:
        path = "auto" if norms is None else "fast"
        new = measure(64, blue, norms, steps, seed, mask_path=path, clock=clock)["step_ms"]
        was = measure(64, blue, norms, steps, seed, mask_path=path, make=old,
                      clock=clock)["step_ms"] \
            if old is not None and blue <= old_up_to else None
        label = "none" if norms is None else "guardian (fast)"
        if was is None:
            print(f"| {label} | {blue} | {blue} | - | {new:.2f} | - | {new / blue:.3f} | - |")
        else:
            print(f"| {label} | {blue} | {blue} | {was:.2f} | {new:.2f} | {was / blue:.3f} | "
                  f"{new / blue:.3f} | {was / new:.1f}x |")
    print()


PARTS = ("red what-ifs", "world", "rewards", "masks", "observations", "rest", "step")


def part_times(blue: int, steps: int, seed: int) -> dict[str, float]:
    """Median CPU ms per step of each part of ``env.step`` (64x64, 1:1, no norms, greedy
    RED, masked-random BLUE), timed by wrapping the functions the step calls."""
    import importlib

    import numpy as np

    import learning

    env_module = importlib.import_module("learning.env")
    spent: dict[str, float] = {}

    def timed(name, fn):
        def wrapper(*args, **kwargs):
            t0 = time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.process_time() - t0
        return wrapper

    patches = [(env_module, "greedy_actions", "red what-ifs"),
               (env_module, "step_rewards", "rewards"),
               (env_module.World, "step", "world"),
               (env_module.raw_env, "_compute_masks", "masks"),
               (env_module.raw_env, "_observations", "observations"),
               (env_module.raw_env, "step", "step")]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    for owner, name, part in patches:
        setattr(owner, name, timed(part, getattr(owner, name)))
    try:
        start = time.process_time()
        env = learning.parallel_env(grid=64, blue=blue, norms=None, seed=seed,
                                    max_steps=steps + 1)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        rows: list[dict[str, float]] = []
        warm_up = None
        while env.agents and len(rows) < steps:
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
            spent.clear()
            obs, *_ = env.step(acts)
            if warm_up is None:  # reset and the first step: where numba compiles or loads
                warm_up = time.process_time() - start
                continue
            rows.append(dict(spent))
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    out = {part: 1000 * float(np.median([r.get(part, 0.0) for r in rows])) for part in PARTS}
    out["rest"] = 1000 * float(np.median([r["step"] - sum(v for k, v in r.items() if k != "step")
                                          for r in rows]))
    out["warm-up"] = 1000 * float(warm_up or 0.0)
    return out


def parts_in(root: Path, blues: list[int], steps: int, seed: int) -> list[dict[str, float]]:
    """``part_times`` of the code in ``root`` (its ``learning`` imported first), in a child
    process so the two versions never share modules."""
    import json
    import subprocess

    code = ("import json, runpy, sys; sys.path.insert(0, sys.argv[1]); import learning; "
            "bench = runpy.run_path(sys.argv[2]); "
            "print(json.dumps([bench['part_times'](int(b), int(sys.argv[4]), int(sys.argv[5])) "
            "for b in sys.argv[3].split(',')]))")
    done = subprocess.run([sys.executable, "-c", code, str(root), __file__,
                           ",".join(map(str, blues)), str(steps), str(seed)],
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def parts(blues: list[int], steps: int, seed: int, baseline: Path | None, rounds: int = 3
          ) -> None:
    """The per-part table, for this checkout and (in alternation) for ``baseline``."""
    import numpy as np

    roots = [("new", ROOT)] + ([("old", baseline)] if baseline is not None else [])
    runs: dict[str, list[list[dict[str, float]]]] = {label: [] for label, _ in roots}
    for _ in range(rounds if baseline is not None else 1):
        for label, root in roots:
            runs[label].append(parts_in(root, blues, steps, seed))
    print(f"Median CPU ms per step of each part of env.step, 64x64, 1:1, no norms, greedy RED, "
          f"{steps} masked-random steps" + (f", old and new in alternation, median of {rounds} "
                                            "rounds" if baseline is not None else ""))
    print()
    print("| code | BLUE | " + " | ".join(PARTS) + " | warm-up (reset + first step) |")
    print("| --- | ---: | " + " | ".join("---:" for _ in PARTS) + " | ---: |")
    for k, blue in enumerate(blues):
        for label, _ in reversed(roots):
            cells = [float(np.median([r[k][part] for r in runs[label]]))
                     for part in PARTS + ("warm-up",)]
            print(f"| {label} | {blue} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
    print()


def compile_seconds() -> None:
    """CPU seconds of import + reset + first step (64 vs 64, no norms) in a fresh process,
    twice with an empty numba cache directory (``NUMBA_CACHE_DIR``): the first compiles the
    kernels and writes the cache, the second loads it; then once with ``GUARDIAN_NUMBA=0``
    (the numpy path, nothing to compile)."""
    import json
    import os
    import subprocess
    import tempfile

    code = ("import json, resource, sys; sys.path.insert(0, sys.argv[1]); import learning; "
            "env = learning.parallel_env(grid=64, blue=64, norms=None, seed=0); "
            "env.reset(seed=0); env.step({}); "
            "u = resource.getrusage(resource.RUSAGE_SELF); print(json.dumps(u.ru_utime + u.ru_stime))")
    print("CPU s of import + reset + first step, 64 vs 64, no norms, a fresh process each")
    print()
    print("| run | CPU s |")
    print("| --- | ---: |")
    with tempfile.TemporaryDirectory() as cache:
        runs = [("numba, empty cache (compiles)", {"NUMBA_CACHE_DIR": cache}),
                ("numba, cache written by the run above", {"NUMBA_CACHE_DIR": cache}),
                ("GUARDIAN_NUMBA=0 (numpy path)", {"GUARDIAN_NUMBA": "0"})]
        for label, env in runs:
            done = subprocess.run([sys.executable, "-c", code, str(ROOT)], capture_output=True,
                                  text=True, check=True, cwd=ROOT.parent,
                                  env={**os.environ, **env})
            print(f"| {label} | {json.loads(done.stdout.strip().splitlines()[-1]):.2f} |")
    print()


def suggestion_step_ms(blue: int, steps: int, seed: int, derived: bool) -> float:
    """Median CPU ms of ``action_masks(suggestions)`` + ``step`` with guardian.norms on the
    fast path, a masked-random HQ suggestion for every BLUE drone; ``derived=False`` asks
    the engine a second time for the suggestions (as before issue 13's derivation)."""
    import numpy as np

    import learning

    env = learning.parallel_env(grid=64, blue=blue, norms=NORMS, seed=seed, max_steps=steps,
                                mask_path="fast")
    if not derived:
        env.norm_masks.hq_norms = None
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    times = []
    while env.agents and len(times) < steps:
        t0 = time.process_time()
        sugg = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        masks = env.action_masks(sugg)
        obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(masks[a]))) for a in env.agents})
        times.append(time.process_time() - t0)
    return 1000 * float(np.median(times))


def suggestions(blues: list[int], steps: int, seed: int) -> None:
    print(f"Median action_masks(suggestions) + env.step over {steps} steps, 64x64, 1:1, "
          "guardian.norms (fast), a suggestion per BLUE drone; process CPU time")
    print()
    print("| BLUE | second evaluation ms/step | derived ms/step | speed-up |")
    print("| ---: | ---: | ---: | ---: |")
    for blue in blues:
        old = suggestion_step_ms(blue, steps, seed, derived=False)
        new = suggestion_step_ms(blue, steps, seed, derived=True)
        print(f"| {blue} | {old:.2f} | {new:.2f} | {old / new:.2f}x |")
    print()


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
    parser.add_argument("--old-up-to", type=int, default=128,
                        help="measure the per-drone oracle up to this many BLUE (it is slow)")
    parser.add_argument("--scaling-only", action="store_true", help="only the first table")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="the first table's clock (default: this process's CPU time)")
    parser.add_argument("--parts", action="store_true",
                        help="only the per-part table (16/64/128 BLUE, no norms)")
    parser.add_argument("--baseline", type=Path, default=None,
                        help="with --parts: a checkout of older code to measure alongside")
    parser.add_argument("--rounds", type=int, default=3,
                        help="with --baseline: alternating rounds (the median is printed)")
    parser.add_argument("--compile", action="store_true",
                        help="only the kernels' compile and cache-load time")
    parser.add_argument("--parts-blue", default="16,64,128", metavar="N,N,...",
                        help="with --parts: the BLUE counts (1:1; default 16,64,128)")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.rounds < 1:
        parser.error("--steps and --rounds must be at least 1")
    try:
        parts_blue = [int(b) for b in args.parts_blue.split(",")]
    except ValueError:
        parts_blue = []
    if not parts_blue or min(parts_blue) < 1 or max(parts_blue) > 2048:
        parser.error(f"--parts-blue {args.parts_blue!r}: give BLUE counts 1..2048, e.g. 16,64")
    if args.baseline is not None and not (args.baseline / "learning" / "env.py").is_file():
        parser.error(f"--baseline {args.baseline}: no learning/env.py there")
    if args.compile:
        compile_seconds()
        return 0
    if args.parts:
        parts([16] if args.quick else parts_blue, 3 if args.quick else args.steps,
              args.seed, args.baseline, args.rounds)
        return 0
    if args.quick:
        scaling([16], [16], 3, args.seed, 16, args.clock)
        suggestions([16], 3, args.seed)
    else:
        scaling([16, 32, 64, 128, 256, 512], [16, 64], args.steps, args.seed, args.old_up_to,
                args.clock)
        suggestions([16, 64], args.steps, args.seed)
    if args.scaling_only:
        return 0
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
