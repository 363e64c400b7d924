"""GUARDIAN per-step decision time (seed Table 5.2): mask computation and QMIX inference.

For 16, 32 and 64 BLUE drones against as many RED on 64x64, each episode (default 25, at most
200 steps) is played by a QMIX HQ and its drones (``learning.policies.LearnedPolicy``, greedy),
and every step's decision is timed in two parts:

* **masks**: the environment's own masks of the step's drones plus the masks that answer the
  HQ's suggestions (``env.action_masks``), i.e. all of ``env.timings["mask_s"]`` the step adds;
  the seed's "CAS computation";
* **QMIX**: the rest of the decision, the agent networks' forward pass and the greedy joint
  action (the seed's "QMIX" column).

Three mask paths, labelled: ``fast`` (the vectorised rules of ``engine.vectorised``),
``clingo`` (the engine's ASP path, the seed's), and ``none`` (no norms: no compliance).  The
network is untrained (its time does not depend on the weights); the paths alternate episode by
episode on the same seeds, so the machine's load falls on all alike, after one untimed episode
each (first-call loading of compiled code).  Mean and sd are over
steps, beside the seed's (i9-10980XE, QMIX on an RTX A6000).

    python benchmarks/decision_time.py                       # 25 episodes x 200 steps
    python benchmarks/decision_time.py --episodes 2 --steps 50 --paths fast clingo none
    python benchmarks/decision_time.py --quick               # CI size
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import learning
from learning.iql import LearnerConfig
from learning.policies import LearnedPolicy, blue_agents, pooled_state_dim
from learning.qmix import QMIX

ROOT = Path(__file__).resolve().parents[1]
NORMS = str(ROOT / "norms" / "guardian.norms")
SEED_TABLES = ROOT / "learning" / "seed_tables.json"
PATHS = ("fast", "clingo", "none")


def _setup(grid: int, blue: int, path: str, steps: int, seed: int):
    norms = None if path == "none" else NORMS
    env = learning.parallel_env(grid=grid, blue=blue, ratio="1:1", norms=norms, seed=seed,
                                max_steps=steps, norm_activity=False,
                                mask_path="auto" if path == "none" else path)
    torch.manual_seed(seed)
    learner = QMIX(env.observation_space("b1")["observation"].shape[0], len(env.catalogue),
                   len(blue_agents(env)), pooled_state_dim(env.config.grid), LearnerConfig())
    return env, LearnedPolicy(learner)


def _episode(env, policy, seed: int, rng: np.random.Generator) -> tuple[list[float], list[float]]:
    """Per step: (mask seconds, QMIX seconds)."""
    masks, qmix = [], []
    obs, _ = env.reset(seed=seed)
    carried = env.timings["mask_s"]  # the first step's own masks, computed by reset
    while env.agents:
        before = env.timings["mask_s"]
        t0 = time.perf_counter()
        decision = policy.decide(env, obs, 0.0, rng)
        decide_s = time.perf_counter() - t0
        suggested = env.timings["mask_s"] - before
        obs, *_ = env.step(decision.actions)
        masks.append(carried + suggested)
        qmix.append(decide_s - suggested)
        carried = env.timings["mask_s"] - before - suggested  # the next step's own masks
    return masks, qmix


def measure(grid: int, blue: int, paths: list[str], episodes: int, steps: int,
            seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    variants = {p: _setup(grid, blue, p, steps, seed) for p in paths}
    samples = {p: ([], []) for p in paths}
    for env, policy in variants.values():
        # One untimed episode each first: numba's kernels and compiled joins load (or compile)
        # on their first call, which would otherwise land on the first measured step.
        _episode(env, policy, seed * 1_000_003, np.random.default_rng(seed))
    for episode in range(1, episodes + 1):
        for path, (env, policy) in variants.items():
            m, q = _episode(env, policy, seed * 1_000_003 + episode, rng)
            samples[path][0].extend(m)
            samples[path][1].extend(q)
    rows = []
    for path, (m, q) in samples.items():
        m_ms, q_ms = 1000 * np.array(m), 1000 * np.array(q)
        rows.append({"grid": grid, "blue": blue, "path": path, "steps": len(m_ms),
                     "mask_ms": [float(m_ms.mean()), float(m_ms.std())],
                     "qmix_ms": [float(q_ms.mean()), float(q_ms.std())]})
    return rows


def _seed_row(blue: int, compliance: bool) -> dict | None:
    rows = json.loads(SEED_TABLES.read_text())["decision_time"]["rows"]
    return next((r for r in rows if r["blue"] == blue and r["compliance"] == compliance), None)


def _pm(pair: list[float] | None) -> str:
    return "" if pair is None else f"{pair[0]:.3f} ± {pair[1]:.3f}"


def table(rows: list[dict]) -> str:
    head = ["grid", "BLUE", "mask path", "steps", "masks ms", "QMIX ms", "seed CAS ms",
            "seed QMIX ms"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        seed = _seed_row(r["blue"], r["path"] != "none") if r["grid"] == 64 else None
        cells = [f"{r['grid']}x{r['grid']}", r["blue"], r["path"], r["steps"], _pm(r["mask_ms"]),
                 _pm(r["qmix_ms"]), _pm(seed and seed["cas_ms"]), _pm(seed and seed["qmix_ms"])]
        out.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size (16x16, 4v4, 1 x 10 steps)")
    parser.add_argument("--episodes", type=int, default=25)
    parser.add_argument("--steps", type=int, default=200, help="episode length cap")
    parser.add_argument("--blue", type=int, nargs="+", default=[16, 32, 64])
    parser.add_argument("--paths", nargs="+", choices=PATHS, default=list(PATHS))
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.steps < 1 or min(args.blue) < 1:
        parser.error("--episodes, --steps and --blue must be at least 1")
    torch.set_num_threads(1)
    if args.quick:
        rows = measure(16, 4, args.paths, 1, 10)
    else:
        rows = [r for b in args.blue for r in measure(64, b, args.paths, args.episodes, args.steps)]
    print(table(rows))
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(rows, indent=1))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
