"""GUARDIAN training throughput: env-steps per second of QMIX training, updates included (issue 13).

For 16 BLUE vs 16 RED and 64 vs 64 on 64x64, the training loop of ``learning.train`` (the
QMIX HQ suggesting through ``env.action_masks``, the drones choosing in the returned masks,
the episode recorded into the compact replay buffer, then ``learning.train.learn_step``:
``--updates-per-episode`` updates on ``--batch-size`` distinct episodes of what was played,
whole or cut to ``--sample-window`` steps) is timed with the
norms (``norms/guardian.norms``, the fast mask path) and without (``norms=None``) side by
side: the two variants alternate episode by episode on the same seeds, so that the machine's
load falls on both alike. The norm overhead is the ratio of their wall times per env step.

    python benchmarks/train_throughput.py            # 64x64, 16v16 and 64v64, 3 episodes each
    python benchmarks/train_throughput.py --sample-window 20 --updates-per-episode 6
    python benchmarks/train_throughput.py --quick    # CI size
    python benchmarks/train_throughput.py --old-suggestions   # and the norms as before issue 13

It prints env-steps/s with norms and without side by side, their ratio (the norm overhead on
training wall time), the same per second of process CPU time (what a loaded machine's other
work does not inflate), and where the time goes (norm masks per step, the updates per episode).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from learning.allocator import keep_freed_memory
from learning.policies import LearnedPolicy, play_episode
from learning.replay import EpisodeBuffer
from learning.train import TrainConfig, learn_step, make_env, make_learner

ROOT = Path(__file__).resolve().parents[1]
NORMS = str(ROOT / "norms" / "guardian.norms")


def _setup(cfg: TrainConfig):
    env = make_env(cfg)
    learner = make_learner(cfg, env)
    return env, learner, EpisodeBuffer(cfg.buffer_size, cfg.max_steps), LearnedPolicy(learner)


def _train_episode(cfg: TrainConfig, variant, episode: int,
                   rng: np.random.Generator) -> tuple[int, float, float, float, float]:
    """One played episode plus its updates: (steps, wall s, mask s, learn s, process CPU s)."""
    env, learner, buffer, policy = variant
    c0, t0 = time.process_time(), time.perf_counter()
    res = play_episode(env, policy, cfg.seed * 1_000_003 + episode, 0.5, rng, record=True)
    buffer.add(res.episode)
    while len(buffer) < cfg.batch_size:  # the first episode fills a whole batch, so that
        buffer.add(res.episode)  # every update costs what a full batch of this size costs
    t1 = time.perf_counter()
    learn_step(cfg, learner, buffer, episode, rng)
    t2 = time.perf_counter()
    return res.steps, t2 - t0, res.mask_s, t2 - t1, time.process_time() - c0


def measure(grid: int, blue: int, episodes: int, steps: int, batch: int, window: int = 0,
            updates: int = 1, seed: int = 0, old_suggestions: bool = False) -> dict:
    base = TrainConfig(grid=grid, blue=blue, max_steps=steps, batch_size=batch, seed=seed,
                       sample_window=window, updates_per_episode=updates,
                       buffer_size=batch + episodes, norms=NORMS)
    configs = {"norms": base, "none": dataclasses.replace(base, norms="none")}
    if old_suggestions:  # the HQ's suggestions through a second engine evaluation, as before
        configs["norms_old"] = base
    variants = {name: _setup(cfg) for name, cfg in configs.items()}
    if old_suggestions:
        variants["norms_old"][0].unwrapped.norm_masks.hq_norms = None
    totals = {k: np.zeros(5) for k in variants}
    # one generator per variant, all from the same seed: the two norm variants play the very
    # same episodes (their masks are equal), so their times compare like for like
    rngs = {k: np.random.default_rng(seed) for k in variants}
    # untimed: the first episode of a process compiles numba's kernels (or loads them from
    # their cache, ~10 s / ~1 s) and warms torch up, which fell on whichever variant ran first
    for name, variant in variants.items():
        _train_episode(configs[name], variant, 0, np.random.default_rng(seed + 1))
    for episode in range(1, episodes + 1):
        for name, variant in variants.items():
            totals[name] += _train_episode(configs[name], variant, episode, rngs[name])
    out = {"grid": grid, "blue": blue, "batch": batch, "episodes": episodes, "window": window,
           "updates": updates}
    for name, (n_steps, wall, mask, learn, cpu) in totals.items():
        out[f"{name}_steps_per_s"] = n_steps / wall
        out[f"{name}_cpu_steps_per_s"] = n_steps / cpu
        out[f"{name}_s_per_step"] = wall / n_steps
        out[f"{name}_mask_ms"] = 1000 * mask / n_steps
        out[f"{name}_learn_ms"] = 1000 * learn / episodes
        out[f"{name}_learn_share"] = learn / wall
    out["overhead"] = out["norms_s_per_step"] / out["none_s_per_step"]
    out["cpu_overhead"] = out["none_cpu_steps_per_s"] / out["norms_cpu_steps_per_s"]
    if old_suggestions:
        out["overhead_old"] = out["norms_old_s_per_step"] / out["none_s_per_step"]
    return out


def table(rows: list[dict]) -> str:
    head = ["grid", "BLUE", "RED", "batch (episodes) x window x updates", "env-steps/s norms",
            "env-steps/s none", "norm overhead", "CPU env-steps/s norms / none (overhead)",
            "mask ms/step", "updates ms/episode (norms)",
            "update share of wall (norms)"]
    old = "overhead_old" in rows[0]
    if old:
        head += ["env-steps/s norms, old suggestions", "norm overhead, old suggestions",
                 "mask ms/step, old suggestions"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        shape = f"{r['batch']} x {r['window'] or 'whole'} x {r['updates']}"
        cells = [f"{r['grid']}x{r['grid']}", r["blue"], r["blue"], shape,
                 f"{r['norms_steps_per_s']:.1f}", f"{r['none_steps_per_s']:.1f}",
                 f"{r['overhead']:.2f}x",
                 f"{r['norms_cpu_steps_per_s']:.1f} / {r['none_cpu_steps_per_s']:.1f} "
                 f"({r['cpu_overhead']:.2f}x)", f"{r['norms_mask_ms']:.2f}",
                 f"{r['norms_learn_ms']:.0f}", f"{100 * r['norms_learn_share']:.0f} %"]
        if old:
            cells += [f"{r['norms_old_steps_per_s']:.1f}", f"{r['overhead_old']:.2f}x",
                      f"{r['norms_old_mask_ms']:.2f}"]
        out.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size (16x16, 4v4, 20 steps)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--blue", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--max-steps", type=int, default=200)
    parser.add_argument("--sample-window", type=int, default=0, help="0: whole episodes")
    parser.add_argument("--updates-per-episode", type=int, default=1)
    parser.add_argument("--old-suggestions", action="store_true",
                        help="also time the norms with the HQ's suggestions evaluated by the "
                             "engine a second time (before issue 13's derivation), alternating")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    keep_freed_memory()  # as learning.train.train does
    if args.quick:
        rows = [measure(16, 4, 2, 20, 4, window=8, updates=2,
                        old_suggestions=args.old_suggestions)]
    else:
        rows = [measure(64, b, args.episodes, args.max_steps, args.batch_size,
                        args.sample_window, args.updates_per_episode,
                        old_suggestions=args.old_suggestions) for b in args.blue]
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
