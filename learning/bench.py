"""Step-time measurements of the GUARDIAN environment (no norms vs the clingo mask path).

``measure(grid, blue, norms, steps, mask_path=...)`` plays ``steps`` masked-random steps and returns the
median wall time per ``env.step`` and per mask computation in milliseconds (the mask of the
next state is computed inside ``step``).  ``table(...)`` runs the grid of configurations of
issue 4 (16/32/64 BLUE at 1:1 on 64x64 and 128x128), the norm file on both mask paths
(``clingo`` and the vectorised ``fast`` path).  ``guardian env bench`` prints it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np


def measure(grid: int, blue: int, norms: str | None, steps: int = 20, seed: int = 0,
            mask_path: str = "auto", make: Callable[..., Any] | None = None,
            clock: str = "wall", **config: Any) -> dict[str, Any]:
    """``make``: the environment factory (default ``learning.parallel_env``; the
    benchmark passes the per-drone oracle of tests/learning/oracle_v1 for old vs new).
    ``clock``: ``"wall"`` (perf_counter) or ``"cpu"`` (this process's CPU time, which other
    jobs on a shared machine inflate far less)."""
    if clock not in ("wall", "cpu"):
        raise ValueError(f"clock must be 'wall' or 'cpu', got {clock!r}")
    now = time.perf_counter if clock == "wall" else time.process_time
    import learning

    make = make or learning.parallel_env
    env = make(grid=grid, blue=blue, norms=norms, seed=seed,
               max_steps=max(steps, 1), mask_path=mask_path, **config)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    step_s, mask_s = [], []
    while env.agents and len(step_s) < steps:
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        env.timings["mask_s"] = 0.0
        t0 = now()
        obs, *_ = env.step(acts)
        step_s.append(now() - t0)
        mask_s.append(env.timings["mask_s"])
    path = "-" if norms is None else ("fast" if env.norm_masks.fast is not None else "clingo")
    # Medians: on a shared machine a few steps catch another job's time slice.
    return {"grid": grid, "blue": blue, "norms": norms or "none", "path": path, "steps": len(step_s),
            "step_ms": 1000 * float(np.median(step_s)) if step_s else 0.0,
            "mask_ms": 1000 * float(np.median(mask_s)) if mask_s else 0.0}


def table(grids: Iterable[int] = (64, 128), blues: Iterable[int] = (16, 32, 64),
          norms: Iterable[str | None] = (None, "norms/guardian.norms"), steps: int = 20,
          seed: int = 0) -> list[dict[str, Any]]:
    rows = []
    for g in grids:
        for b in blues:
            for nf in norms:
                if nf is None:
                    rows.append(measure(g, b, None, steps, seed))
                else:
                    for path in ("clingo", "fast"):
                        rows.append(measure(g, b, nf, steps, seed, mask_path=path))
    return rows


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'grid':>6} {'blue':>5} {'norms':<24} {'path':<7} {'steps':>5} {'step ms':>9} "
            f"{'mask ms':>9}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['grid']:>6} {r['blue']:>5} {r['norms']:<24} {r['path']:<7} "
                     f"{r['steps']:>5} {r['step_ms']:>9.2f} {r['mask_ms']:>9.2f}")
    return "\n".join(lines)
