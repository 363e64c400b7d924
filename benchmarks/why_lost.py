"""Why BLUE loses (issue 13): per policy, over the same test episodes, how episodes end and
how the RED drones stop being threats.

A win is the seed's (5.5.2 with 5.4's ImmediateThreat): the first step at which no
operational RED drone has payload left while a BLUE drone still flies (``World.disarmed_at``).
For each policy it prints:

* the win rate and the win step (median and the share of wins after step 190);
* in the lost episodes: how many RED drones were still armed at the last step before the
  time-out, and how many episodes ended with every BLUE drone down first;
* per episode, the RED drones BLUE downed while armed (payload left at the start of the step:
  5.4's ImmediateThreat, as ``armed_kill_bonus`` counts them), those it downed after they had
  spent their payload, and those that disarmed themselves (fired their last unit);
* armed RED drones alive at steps 50 / 100 / 150 / 199, BLUE drones downed by RED, and BLUE's
  shots at armed / disarmed RED drones.

    python benchmarks/why_lost.py --policy random greedy --episodes 30
    python benchmarks/why_lost.py --run runs/NAME --episodes 30     # a trained BLUE as well
    python benchmarks/why_lost.py --quick                           # CI size
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from learning.train import (CONFIG_NAME, BadInput, config_from_mapping, episode_seed,  # noqa: E402
                            load_checkpoint, make_env, make_learner, read_toml)
from learning.world import BLUE, RED  # noqa: E402

CHECKPOINTS = (50, 100, 150, 199)


def episode_story(env, policy, seed: int, rng: np.random.Generator) -> dict:
    """One test episode played greedily, with what happened to each RED drone (``rng``: the
    policy's draws, one generator over the episodes as in ``guardian evaluate``)."""
    obs, _ = env.reset(seed=seed)
    s = dict(killed_armed=0, killed_disarmed=0, self_disarmed=0, blue_down_by_red=0,
             shots_armed=0, shots_disarmed=0, last_blue_step=0, armed=[])
    while env.agents:
        decision = policy.decide(env, obs, 0.0, rng)
        payload = {d.id: d.payload for d in env.world.drones}  # before the step
        obs, *_ = env.step(decision.actions)
        w = env.world
        ev = w.last_events
        for shooter, action in ev.fired.items():
            if w.by_id[shooter].team == BLUE and action.kind == "fire_drone":
                s["shots_armed" if payload[action.arg] > 0 else "shots_disarmed"] += 1
        for victim in ev.downed:
            d = w.by_id[victim]
            if not any(w.by_id[h].team != d.team for h in ev.hits.get(victim, [])):
                continue  # the battery ran out, or a teammate's shot
            if d.team == RED:
                s["killed_armed" if payload[victim] > 0 else "killed_disarmed"] += 1
            else:
                s["blue_down_by_red"] += 1
        s["self_disarmed"] += sum(1 for d in w.alive(RED) if payload[d.id] > 0 and d.payload == 0)
        if w.alive(BLUE):
            s["last_blue_step"] = w.t
        s["armed"].append(sum(1 for d in w.alive(RED) if d.payload > 0))
    m = env.episode_metrics()
    s.update(win=bool(m["win"]), win_step=m["threat_neutralisation_steps"], steps=m["steps"],
             protection=m["city_protection"])
    return s


def summarise(stories: list[dict]) -> dict:
    lost = [s for s in stories if not s["win"]]
    steps = [s["win_step"] for s in stories if s["win"]]
    mean = lambda key, group=stories: statistics.fmean(s[key] for s in group) if group else float("nan")  # noqa: E731
    armed_at = {t: statistics.fmean(s["armed"][t - 1] for s in stories if len(s["armed"]) >= t)
                if any(len(s["armed"]) >= t for s in stories) else float("nan") for t in CHECKPOINTS}
    return {"episodes": len(stories), "win": len(steps) / len(stories),
            "win_step_median": statistics.median(steps) if steps else float("nan"),
            "wins_after_190": sum(1 for t in steps if t > 190) / len(steps) if steps else float("nan"),
            "lost_red_armed_at_end": statistics.fmean(s["armed"][-2] if len(s["armed"]) > 1 else s["armed"][-1]
                                                      for s in lost) if lost else float("nan"),
            "lost_blue_wiped_first": sum(1 for s in lost if s["last_blue_step"] < s["steps"] - 1),
            "lost": len(lost), "protection": mean("protection"),
            **{k: mean(k) for k in ("killed_armed", "killed_disarmed", "self_disarmed",
                                    "blue_down_by_red", "shots_armed", "shots_disarmed")},
            "armed_at": armed_at}


def policies(args, env_options: dict) -> list[tuple[str, object, object]]:
    """(name, policy, environment) for each baseline and each trained run."""
    from learning.policies import BASELINES, LearnedPolicy

    base_env = make_env(config_from_mapping(env_options))
    out = [(name, BASELINES[name](), base_env) for name in args.policy]
    for run in args.run:
        if not (run / CONFIG_NAME).is_file():
            raise BadInput(f"{run} is not a guardian train run (no {CONFIG_NAME})")
        cfg = config_from_mapping(read_toml(run / CONFIG_NAME))
        env = make_env(cfg)
        learner = make_learner(cfg, env)
        learner.load_state_dict(load_checkpoint(run, cfg, mmap=True)["learner"])
        out.append((run.name, LearnedPolicy(learner), env))
    return out


def main(argv: list[str] | None = None) -> int:
    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", nargs="*", choices=["random", "greedy"], default=["random", "greedy"])
    p.add_argument("--run", nargs="*", type=Path, default=[], help="trained runs (their environment)")
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--seed", type=int, default=1000, help="test seed (guardian evaluate's)")
    p.add_argument("--quick", action="store_true", help="CI size: 8x8, 4 BLUE, 30 steps, 2 episodes")
    args = p.parse_args(argv)
    if not 1 <= args.episodes <= 100_000:
        p.error("--episodes must be between 1 and 100000")
    env_options = {"grid": 8, "blue": 4, "max_steps": 30} if args.quick else {"max_steps": 200}
    episodes = 2 if args.quick else args.episodes
    if args.quick:
        args.run = []
    try:
        chosen = policies(args, env_options)
    except BadInput as exc:
        print(f"why_lost: {exc}", file=sys.stderr)
        return 2
    print(f"{episodes} test episodes (seed {args.seed}); RED counts are per episode")
    print("| BLUE | win | win step (median) | wins after step 190 | lost: RED armed at the last step "
          "| lost: every BLUE down first | RED downed armed by BLUE | downed disarmed | disarmed "
          "itself | armed RED at 50 / 100 / 150 / 199 | BLUE downed by RED | BLUE shots at "
          "armed / disarmed | protection |")
    print("|" + "---|" * 13)
    for name, policy, env in chosen:
        rng = np.random.default_rng(args.seed)  # guardian evaluate's: the same random BLUE
        stories = [episode_story(env, policy, episode_seed(args.seed, k), rng)
                   for k in tqdm(range(1, episodes + 1), desc=name, file=sys.stderr)]
        r = summarise(stories)
        armed = " / ".join(f"{r['armed_at'][t]:.2f}" for t in CHECKPOINTS)
        print(f"| {name} | {r['win']:.2f} | {r['win_step_median']:.0f} | {r['wins_after_190']:.2f} "
              f"| {r['lost_red_armed_at_end']:.2f} | {r['lost_blue_wiped_first']} of {r['lost']} "
              f"| {r['killed_armed']:.2f} | {r['killed_disarmed']:.2f} | {r['self_disarmed']:.2f} "
              f"| {armed} | {r['blue_down_by_red']:.2f} | {r['shots_armed']:.2f} / "
              f"{r['shots_disarmed']:.2f} | {r['protection']:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
