"""GUARDIAN training throughput: env-steps per second of QMIX training, updates included (issue 13).

For 16 BLUE vs 16 RED and 64 vs 64 on 64x64, the training loop of ``learning.train`` (the
QMIX HQ suggesting through ``env.action_masks``, the drones choosing in the returned masks,
the episode recorded into the replay buffer, one update per episode on a batch of
``--batch-size`` episodes drawn with replacement from what was played) is timed with the
norms (``norms/guardian.norms``, the fast mask path) and without (``norms=None``) side by
side: the two variants alternate episode by episode on the same seeds, so that the machine's
load falls on both alike. The norm overhead is the ratio of their wall times per env step.

    python benchmarks/train_throughput.py            # 64x64, 16v16 and 64v64, 3 episodes each
    python benchmarks/train_throughput.py --quick    # CI size
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

import learning
from learning.iql import LearnerConfig
from learning.policies import LearnedPolicy, blue_agents, play_episode, pooled_state_dim
from learning.qmix import QMIX
from learning.replay import pad_and_stack

ROOT = Path(__file__).resolve().parents[1]
NORMS = str(ROOT / "norms" / "guardian.norms")


def _setup(grid: int, blue: int, norms: str | None, steps: int, seed: int):
    env = learning.parallel_env(grid=grid, blue=blue, ratio="1:1", norms=norms, seed=seed,
                                max_steps=steps, norm_activity=False)
    n = len(blue_agents(env))
    learner = QMIX(env.observation_space("b1")["observation"].shape[0], len(env.catalogue), n,
                   pooled_state_dim(env.config.grid), LearnerConfig())
    return env, learner, []


def _train_episode(env, learner, played: list, seed: int, batch: int,
                   rng: np.random.Generator) -> tuple[int, float, float, float]:
    """One played episode plus one update: (steps, wall s, mask s, learn s)."""
    t0 = time.perf_counter()
    res = play_episode(env, LearnedPolicy(learner), seed, 0.5, rng, record=True)
    played.append(res.episode)
    t1 = time.perf_counter()
    picks = rng.integers(len(played), size=batch)
    learner.learn(pad_and_stack([played[i] for i in picks]))
    t2 = time.perf_counter()
    return res.steps, t2 - t0, res.mask_s, t2 - t1


def measure(grid: int, blue: int, episodes: int, steps: int, batch: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    variants = {"norms": _setup(grid, blue, NORMS, steps, seed),
                "none": _setup(grid, blue, None, steps, seed)}
    totals = {k: np.zeros(4) for k in variants}
    for episode in range(1, episodes + 1):
        for name, (env, learner, played) in variants.items():
            totals[name] += _train_episode(env, learner, played, seed * 1_000_003 + episode,
                                           batch, rng)
    out = {"grid": grid, "blue": blue, "batch": batch, "episodes": episodes}
    for name, (n_steps, wall, mask, learn) in totals.items():
        out[f"{name}_steps_per_s"] = n_steps / wall
        out[f"{name}_s_per_step"] = wall / n_steps
        out[f"{name}_mask_ms"] = 1000 * mask / n_steps
        out[f"{name}_learn_ms"] = 1000 * learn / episodes
    out["overhead"] = out["norms_s_per_step"] / out["none_s_per_step"]
    return out


def table(rows: list[dict]) -> str:
    head = ["grid", "BLUE", "RED", "batch (episodes)", "env-steps/s norms", "env-steps/s none",
            "norm overhead", "mask ms/step", "update ms (norms)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['grid']}x{r['grid']}", r["blue"], r["blue"], r["batch"],
                 f"{r['norms_steps_per_s']:.1f}", f"{r['none_steps_per_s']:.1f}",
                 f"{r['overhead']:.2f}x", f"{r['norms_mask_ms']:.2f}",
                 f"{r['norms_learn_ms']:.0f}"]
        out.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size (16x16, 4v4, 20 steps)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--blue", type=int, nargs="+", default=[16, 64])
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.quick:
        rows = [measure(16, 4, 2, 20, 4)]
    else:
        rows = [measure(64, b, args.episodes, 200, args.batch_size) for b in args.blue]
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
