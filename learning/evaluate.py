"""``guardian evaluate``: a trained run or a baseline BLUE over N test episodes.

    guardian evaluate runs/NAME --episodes 100 --seed 1000 --format json
    guardian evaluate runs/NAME --policy random          # a baseline on the run's environment
    guardian evaluate --policy greedy --grid 64 --blue 16 --norms norms/guardian.norms
    guardian evaluate runs/NAME --audit                  # re-check every BLUE action with clingo
    guardian evaluate runs/NAME --episodes-csv FILE      # also one row per test episode

``--episodes-csv FILE`` writes one row per test episode (``episode``, its ``seed``, every
metric; empty where it does not exist), atomically: two policies evaluated on the same seeds
can then be compared episode by episode (``benchmarks/paired_wins.py``: McNemar's test on
the wins, a paired test on city protection).

Every metric is reported as its mean over the episodes with a 95 % interval: Student's t for
means, Wilson's score interval for rates (``win_rate``, ``all_red_down_rate``); ``n`` is the
number of episodes the metric exists in (threat neutralisation only where RED was
neutralised, payload efficiency only where BLUE fired). Test episode ``k`` plays
``env.reset(seed=seed * 1_000_003 + k)``: other seeds than the training run's.

``norm_violations`` counts the BLUE actions sent outside the enforced mask (the environment
refuses them, runs a no-op and reports ``masked_out``); with ``--audit`` it is the audit's
count of executed actions the clingo path forbids. ``--audit`` recomputes, before every step, each acting BLUE drone's mask on the engine's
clingo path (``NormMasks(..., mask_path="clingo")``, with the HQ's suggestions of the step)
and counts an executed action outside it as a violation; it also counts the drones whose
enforced mask differs from clingo's (``mask_disagreements``). Both must be 0.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

import engine

from .train import (CONFIG_NAME, MAX_INT_OPTION, BadInput, TrainConfig, config_from_mapping, episode_seed,
                    load_checkpoint, make_env, make_learner, read_toml)

RATES = ("win_rate", "all_red_down_rate")
UNIT_RANGE = ("city_protection", "payload_efficiency")  # t-intervals clipped to [0, 1]


def interval(values: list[float], rate: bool = False) -> dict[str, Any]:
    """Mean and 95 % interval (``lo``/``hi`` are null below two values for a mean)."""
    from scipy import stats

    n = len(values)
    if n == 0:
        return {"mean": None, "lo": None, "hi": None, "n": 0}
    mean = float(np.mean(values))
    if rate:
        z = 1.959963984540054
        centre = (mean + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(mean * (1 - mean) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        return {"mean": mean, "lo": round(max(0.0, centre - half), 12),
                "hi": round(min(1.0, centre + half), 12), "n": n}
    if n < 2:
        return {"mean": mean, "lo": None, "hi": None, "n": n}
    half = float(stats.t.ppf(0.975, n - 1) * np.std(values, ddof=1) / math.sqrt(n))
    return {"mean": mean, "lo": mean - half, "hi": mean + half, "n": n}


class Auditor:
    """Re-checks every executed BLUE action against the clingo path of the engine."""

    def __init__(self, env) -> None:
        from .masks import NormMasks

        norms = env.norm_masks
        self.masks = NormMasks(norms.norms, norms.norm_subset, norms.params, mask_path="clingo")
        self.audited = self.violations = self.disagreements = 0

    def __call__(self, env, decision) -> None:
        blue = [env.world.by_id[a] for a in decision.actions]
        if not blue:
            return
        own = self.masks.masks(env.world, env.catalogue, blue)
        result = own
        if decision.suggestions:
            result = self.masks.masks(env.world, env.catalogue, blue, decision.suggestions,
                                      own=own.masks)
        for agent, index in decision.actions.items():
            truth = result.masks[agent].astype(bool)
            self.audited += 1
            self.violations += int(not truth[index])
            self.disagreements += int(not np.array_equal(truth, decision.masks[agent]))


def evaluate(env, policy, episodes: int, seed: int, audit: bool = False,
             rows: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The report of ``guardian evaluate``; ``rows``, when given, receives each episode's
    values (``episode``, ``seed`` and the metrics, None where one does not exist)."""
    from .policies import play_episode

    auditor = Auditor(env) if audit else None
    rng = np.random.default_rng(seed)
    per: dict[str, list[float]] = {}
    for k in range(1, episodes + 1):
        violations_before = auditor.violations if auditor else 0
        res = play_episode(env, policy, episode_seed(seed, k), 0.0, rng, on_step=auditor)
        values = _episode_values(res)
        if auditor is not None:  # what the engine says, not what the environment reports
            values["norm_violations"] = auditor.violations - violations_before
        if rows is not None:
            rows.append({"episode": k, "seed": episode_seed(seed, k), **values})
        for name, value in values.items():
            if value is not None:
                per.setdefault(name, []).append(float(value))
    metrics = {name: interval(per.get(name, []), name in RATES) for name in METRIC_NAMES}
    for name in UNIT_RANGE:
        for end in ("lo", "hi"):
            if metrics[name][end] is not None:
                metrics[name][end] = min(1.0, max(0.0, metrics[name][end]))
    out: dict[str, Any] = {"episodes": episodes, "metrics": metrics}
    if auditor is not None:
        out["audit"] = {"audited_actions": auditor.audited, "violations": auditor.violations,
                        "mask_disagreements": auditor.disagreements}
    return out


METRIC_NAMES = ("city_protection", "win_rate", "reward", "norm_violations",
                "threat_neutralisation_steps", "all_red_down_rate", "payload_efficiency",
                "masked_out", "rejected_suggestions", "empty_masks", "action_entropy", "mean_q",
                "red_killed_by_blue", "blue_alive", "steps")


def _episode_values(res) -> dict[str, Any]:
    m = res.metrics
    return {"city_protection": m["city_protection"], "win_rate": float(m["win"]),
            "reward": m["blue_reward"], "norm_violations": m["masked_out_actions"],
            "threat_neutralisation_steps": m["threat_neutralisation_steps"],
            "all_red_down_rate": float(m["all_red_down"]),
            "payload_efficiency": m["payload_efficiency"], "masked_out": m["masked_out_actions"],
            "rejected_suggestions": m["hq_suggestions_rejected"],
            "empty_masks": m["empty_mask_events"], "action_entropy": res.action_entropy,
            "mean_q": res.mean_q, "red_killed_by_blue": m["red_killed_by_blue"],
            "blue_alive": m["blue_alive"], "steps": res.steps}


def episodes_csv(rows: list[dict[str, Any]]) -> bytes:
    """The rows of :func:`evaluate` as CSV (metrics in ``METRIC_NAMES`` order, None empty)."""
    import csv
    import io

    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    columns = ["episode", "seed", *METRIC_NAMES]
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else repr(row[c]) if isinstance(row[c], float)
                         else row[c] for c in columns])
    return out.getvalue().encode()


def format_table(report: dict[str, Any]) -> str:
    lines = [f"episodes: {report['episodes']}", "| metric | mean | 95 % lo | 95 % hi | n |",
             "|---|---|---|---|---|"]
    for name, v in report["metrics"].items():
        cells = ["" if v[k] is None else f"{v[k]:.4g}" for k in ("mean", "lo", "hi")]
        lines.append(f"| {name} | {' | '.join(cells)} | {v['n']} |")
    if "audit" in report:
        a = report["audit"]
        lines.append(f"audit: {a['audited_actions']} BLUE actions re-checked with clingo, "
                     f"{a['violations']} violations, {a['mask_disagreements']} mask disagreements")
    return "\n".join(lines)


# ------------------------------------------------------------------------ CLI
def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from learning.commands import evaluate as command

    p = subparsers.add_parser("evaluate", help=command.help, description=__doc__.replace("%", "%%"),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", metavar="RUN", nargs="?", type=Path, help="a guardian train run folder")
    p.add_argument("--policy", choices=["learned", "random", "greedy"], default=None,
                   help="learned (the run's last checkpoint; default with a run) or a baseline")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=1000)
    p.add_argument("--format", choices=["json", "table"], default="table")
    p.add_argument("--audit", action="store_true", help="re-check every BLUE action with clingo")
    p.add_argument("--episodes-csv", type=Path, metavar="FILE", default=None,
                   help="also write one row per test episode to FILE (for paired comparisons)")
    defaults = TrainConfig()
    for name in ("grid", "blue", "ratio", "norms", "norm_subset", "mask_path", "red_policy",
                 "max_steps"):
        p.add_argument("--" + name.replace("_", "-"), dest=name, type=type(getattr(defaults, name)),
                       default=None, help=f"baseline environment (default {getattr(defaults, name)})")
    p.set_defaults(func=cmd_evaluate)
    return p


def cmd_evaluate(args: argparse.Namespace) -> int:
    try:
        report = _cmd_evaluate(args)
    except BadInput as exc:
        print(f"guardian evaluate: {exc}", file=sys.stderr)
        return 2
    print(engine.json_dumps(report, indent=2) if args.format == "json" else format_table(report))
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    from .policies import BASELINES, LearnedPolicy

    torch.set_num_threads(1)
    if not 1 <= args.episodes <= MAX_INT_OPTION:
        raise BadInput(f"--episodes must be at least 1 and at most {MAX_INT_OPTION}, got {args.episodes}")
    if not 0 <= args.seed <= MAX_INT_OPTION:
        raise BadInput(f"--seed must be 0 .. {MAX_INT_OPTION}, got {args.seed}")
    out_csv = getattr(args, "episodes_csv", None)
    if out_csv is not None and not out_csv.parent.is_dir():
        raise BadInput(f"--episodes-csv: no folder {out_csv.parent} to write {out_csv.name} in")
    env_options = {name: getattr(args, name) for name in ("grid", "blue", "ratio", "norms",
                                                          "norm_subset", "mask_path",
                                                          "red_policy", "max_steps")
                   if getattr(args, name) is not None}
    policy_name = args.policy or ("learned" if args.run_dir is not None else None)
    if policy_name is None:
        raise BadInput("give a run folder or --policy random|greedy")
    if args.run_dir is not None:
        if env_options:
            raise BadInput("a run's environment is its config.toml; drop the environment options")
        if not (args.run_dir / CONFIG_NAME).is_file():
            raise BadInput(f"{args.run_dir} is not a guardian train run (no {CONFIG_NAME})")
        cfg = config_from_mapping(read_toml(args.run_dir / CONFIG_NAME))
        cfg = dataclasses.replace(cfg, device="cpu")
    else:
        if policy_name == "learned":
            raise BadInput("--policy learned needs a run folder")
        cfg = config_from_mapping(env_options)
    env = make_env(cfg)
    if args.audit and env.norm_masks.program is None:
        raise BadInput("--audit needs a rule file (with --norms none there is nothing to check)")
    if policy_name == "learned":
        learner = make_learner(cfg, env)
        state = load_checkpoint(args.run_dir, _as_trained(args.run_dir), mmap=True)
        try:
            learner.load_state_dict(state["learner"])
        except (KeyError, RuntimeError, ValueError) as exc:
            raise BadInput(f"checkpoint does not fit its run: {exc}".splitlines()[0]) from None
        policy = LearnedPolicy(learner)
    else:
        policy = BASELINES[policy_name]()
    rows: list[dict[str, Any]] | None = [] if out_csv is not None else None
    report = evaluate(env, policy, args.episodes, args.seed, args.audit, rows)
    if out_csv is not None:
        try:
            engine.write_atomically(out_csv, episodes_csv(rows or []))
        except OSError as exc:
            raise BadInput(f"--episodes-csv: cannot write {out_csv}: {exc}") from None
    return report


def _as_trained(run: Path) -> TrainConfig:
    """The configuration the checkpoint was written with (the device as trained)."""
    return config_from_mapping(read_toml(run / CONFIG_NAME))
