"""GUARDIAN norm activity: how often each norm binds in play (issue 18).

For 16/32/64 BLUE drones at 1:1 on 64x64, masked-random BLUE with a masked-random HQ (it
suggests an entry of each drone's own mask every step, so norm 3 has orders to bind) and the
greedy RED, per rule set (the default ``guardian.norms``, norms 2 and 5-8 anchored on the
target's cell, and the seed's literal same-cell ``guardian_literal.norms``): the number of
BLUE drone-steps at which each norm was active (``learning.masks.NormActivity``: it removed
an action from the physical mask, forced one, or granted one) summed over the seeds, and
the share of BLUE drone-steps with one of the engagement norms 2 and 5-8 active.

    python benchmarks/norm_activity.py           # the full table (3 seeds x 200 steps, greedy RED)
    python benchmarks/norm_activity.py --quick   # CI size
"""

from __future__ import annotations

import argparse
from pathlib import Path

import learning
from learning.cli import masked_random_episode

ROOT = Path(__file__).resolve().parents[1]
RULE_SETS = {"guardian": ROOT / "norms" / "guardian.norms",
             "guardian_literal": ROOT / "norms" / "guardian_literal.norms"}
NORM_COLUMNS = ("dr1", "dr2", "dr3", "dr4", "cctv_dr4", "dr5", "dr6", "dr7", "dr8")


def activity(rule_set: str, grid: int, blue: int, steps: int, seeds: range,
             red_policy: str = "greedy") -> dict:
    """Norm activity summed over the seeds' episodes, and the engagement share."""
    counts = dict.fromkeys(NORM_COLUMNS, 0)
    drone_steps = engaged = 0
    for seed in seeds:
        env = learning.parallel_env(grid=grid, blue=blue, ratio="1:1", seed=seed,
                                    norms=str(RULE_SETS[rule_set]), max_steps=steps,
                                    red_policy=red_policy)
        masked_random_episode(env, seed, hq=True)
        m = env.episode_metrics()
        for name, n in m["norm_activity"].items():
            counts[name] = counts.get(name, 0) + n
        drone_steps += m["blue_drone_steps"]
        engaged += m["engagement_norm_steps"]
    return {"rule_set": rule_set, "red": red_policy, "grid": grid, "blue": blue,
            "drone_steps": drone_steps,
            **counts, "engagement_pct": 100.0 * engaged / max(drone_steps, 1)}


def table(rows: list[dict]) -> str:
    head = ["rule set", "RED", "grid", "BLUE", "drone-steps", *NORM_COLUMNS, "2,5-8 %"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["rule_set"], r["red"], f"{r['grid']}x{r['grid']}", r["blue"], r["drone_steps"],
                 *(r[c] for c in NORM_COLUMNS), f"{r['engagement_pct']:.2f}"]
        out.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="CI size: 24x24, 8 BLUE, 30 steps, one seed")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--red-policy", nargs="+", default=["greedy"],
                        choices=["greedy", "priority", "random"])
    args = parser.parse_args(argv)
    if args.quick:
        grid, blues, steps, seeds = 24, [8], 30, range(1)
    else:
        grid, blues, steps, seeds = 64, [16, 32, 64], args.steps, range(args.seeds)
    rows = [activity(rs, grid, b, steps, seeds, red) for rs in RULE_SETS
            for red in args.red_policy for b in blues]
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
