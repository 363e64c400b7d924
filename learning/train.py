"""``guardian train``: train BLUE (masked IQL drones, or QMIX over them) and keep the run.

    guardian train --grid 64 --blue 16 --ratio 1:1 --norms norms/guardian.norms \\
        --algo qmix --episodes 5000 --seed 0 --out runs/NAME
    guardian train --config run.toml --out runs/NAME      # every option also in TOML
    guardian train --resume runs/NAME                      # after a crash or SIGKILL

A run folder holds ``config.toml`` (the full configuration), ``episodes.csv`` (one row per
episode, ``episode`` from 1, flushed as each episode ends), ``replay/`` (one compressed shard
per episode, written once as the episode ends: ``learning.replay.write_shard``) and
``checkpoint.pt`` (written every ``checkpoint_every`` episodes and at the end, atomically: a
``engine.write_atomically``). A checkpoint holds the learner's state dicts, the
optimiser, the NumPy and torch RNG states and the episode count, not the buffer (a few MB
however long the run): on resume the buffer is rebuilt from the shards of its last
``buffer_size`` episodes, slot for slot, and shards older than that are deleted after each
checkpoint. It is read back with ``torch.load(weights_only=True)``. On resume the CSV is cut
back to the checkpoint's episode, so a kill at any moment loses no row and repeats none.
Episode ``k`` plays ``env.reset(seed=seed * 1_000_003 + k)``, so the environment needs no
state across episodes; on CPU the same seed gives the same CSV (except the timing columns).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import engine
import numpy as np

CHECKPOINT = "checkpoint.pt"
CSV_NAME = "episodes.csv"
CONFIG_NAME = "config.toml"
REPLAY_DIR = "replay"
FORMAT = 2  # 1 held the whole buffer in the checkpoint
ALGOS = ("iql", "qmix")
COLUMNS = ["episode", "return", "city_protection", "win", "threat_neutralisation_steps",
           "masked_out", "rejected", "norm_violations", "empty_masks", "epsilon", "loss",
           "mask_ms", "learn_ms", "env_steps_per_s", "payload_efficiency", "action_entropy",
           "mean_q", "steps"]
TIMING_COLUMNS = ("mask_ms", "learn_ms", "env_steps_per_s")


class BadInput(Exception):
    """Input the run cannot use (one line for the user; exit 2)."""


# Bounds of the integer options: numpy, torch and the CSV take 32-bit seeds and counts, and a
# network wider than this would not fit in memory before it trained a step.
MAX_INT_OPTION = 2**31 - 1
MAX_HIDDEN = 4096
MAX_THREADS = 1024


@dataclass
class TrainConfig:
    """Every option of ``guardian train``; the TOML keys are these names."""

    grid: int = 64
    blue: int = 16
    ratio: str = "1:1"
    norms: str = "norms/guardian.norms"  # "none": the unconstrained baseline
    norm_subset: str = ""  # e.g. "1,2,3,4"; empty = all norms
    mask_path: str = "auto"
    red_policy: str = "greedy"
    max_steps: int = 200
    algo: str = "qmix"
    episodes: int = 5000
    seed: int = 0
    checkpoint_every: int = 50
    buffer_size: int = 5000
    batch_size: int = 32
    target_update: int = 200  # episodes
    epsilon_start: float = 1.0
    epsilon_finish: float = 0.05
    epsilon_anneal_steps: int = 50_000  # env steps
    gamma: float = 0.99
    lr: float = 5e-4
    hidden: int = 64
    shared: bool = True
    double_q: bool = True
    td_lambda: float = 0.0
    compliance_weight: float = 1.0
    reward_scale: float = 0.01  # rewards (both heads) are multiplied by this in the update
    updates_per_episode: int = 1
    sample_window: int = 0  # steps per sampled episode in an update; 0: whole episodes
    # Shaping the seed's 5.4.3 reward does not have (0: off, the seed's reward): each BLUE
    # drone that downs a RED drone still armed at the start of the step (5.4's
    # ImmediateThreat) gets this much more, split among the shooters as the kill credit is.
    # Only what the learner is trained on changes; the CSV's return is the seed's reward.
    armed_kill_bonus: float = 0.0
    device: str = "cpu"
    threads: int = 1

    def validate(self) -> None:
        if self.algo not in ALGOS:
            raise BadInput(f"unknown algorithm {self.algo!r} (choose from {', '.join(ALGOS)})")
        if self.device not in ("cpu", "cuda"):
            raise BadInput(f"--device must be cpu or cuda, got {self.device!r}")
        for name in ("grid", "blue", "max_steps", "episodes", "checkpoint_every", "buffer_size",
                     "batch_size", "target_update", "threads", "hidden",
                     "updates_per_episode"):
            if getattr(self, name) < 1:
                raise BadInput(f"{name} must be at least 1, got {getattr(self, name)}")
        for name, high in (("hidden", MAX_HIDDEN), ("threads", MAX_THREADS)):
            if getattr(self, name) > high:
                raise BadInput(f"{name} must be at most {high}, got {getattr(self, name)}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if type(value) is int and not -MAX_INT_OPTION <= value <= MAX_INT_OPTION:
                raise BadInput(f"{f.name} is out of range (at most {MAX_INT_OPTION} in size), got {value}")
        if not 0 <= self.seed or self.epsilon_anneal_steps < 0:
            raise BadInput("seed and epsilon_anneal_steps must be at least 0")
        for name in ("lr", "compliance_weight", "reward_scale", "gamma", "td_lambda",
                     "armed_kill_bonus"):
            if not math.isfinite(getattr(self, name)):
                raise BadInput(f"{name} must be a finite number, got {getattr(self, name)}")
        if not 0.0 <= self.td_lambda <= 1.0 or not 0.0 < self.gamma <= 1.0:
            raise BadInput("td_lambda must be in [0, 1] and gamma in (0, 1]")
        if not self.reward_scale > 0.0 or self.sample_window < 0:
            raise BadInput("reward_scale must be positive and sample_window at least 0")
        if self.armed_kill_bonus < 0.0:
            raise BadInput(f"armed_kill_bonus must be at least 0, got {self.armed_kill_bonus}")
        if not 0.0 <= self.epsilon_finish <= self.epsilon_start <= 1.0:
            raise BadInput("need 0 <= epsilon_finish <= epsilon_start <= 1")

    def epsilon(self, env_steps: int) -> float:
        frac = min(env_steps / max(self.epsilon_anneal_steps, 1), 1.0)
        return self.epsilon_start + frac * (self.epsilon_finish - self.epsilon_start)


# ------------------------------------------------------------------ config I/O
def config_from_mapping(data: dict[str, Any]) -> TrainConfig:
    fields = {f.name: f for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise BadInput(f"unknown configuration keys {unknown}")
    values = {}
    for key, value in data.items():
        want = type(getattr(TrainConfig(), key))
        if want is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not want:
            raise BadInput(f"configuration key {key!r} must be {want.__name__}, got {value!r}")
        values[key] = value
    cfg = TrainConfig(**values)
    cfg.validate()
    return cfg


def read_toml(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise BadInput(f"cannot read configuration {path}: {exc}") from None


def toml_text(cfg: TrainConfig) -> str:
    """A flat TOML table (strings as JSON strings, which TOML's basic strings accept)."""
    lines = []
    for key, value in dataclasses.asdict(cfg).items():
        text = json.dumps(value) if isinstance(value, str) else \
            ("true" if value else "false") if isinstance(value, bool) else repr(value)
        lines.append(f"{key} = {text}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------- environment, learner
def make_env(cfg: TrainConfig):
    import learning

    subset = [int(p) if p.strip().isdigit() else p.strip()
              for p in cfg.norm_subset.split(",") if p.strip()] or None
    norms = None if cfg.norms.lower() == "none" else cfg.norms
    try:
        # norm activity is a diagnostic of `guardian env run`; training does not need it
        return learning.parallel_env(grid=cfg.grid, blue=cfg.blue, ratio=cfg.ratio, norms=norms,
                                     norm_subset=subset, mask_path=cfg.mask_path,
                                     red_policy=cfg.red_policy, max_steps=cfg.max_steps,
                                     seed=cfg.seed, norm_activity=False)
    except ModuleNotFoundError:
        raise
    except Exception as exc:  # a rule file the grid cannot mask, a bad ratio, ...
        raise BadInput(f"cannot build the environment: {exc}") from None


def make_learner(cfg: TrainConfig, env):
    from .iql import IQL, LearnerConfig
    from .policies import blue_agents, pooled_state_dim
    from .qmix import QMIX

    agents = blue_agents(env)
    obs_dim = env.observation_space(agents[0])["observation"].shape[0]
    lcfg = LearnerConfig(gamma=cfg.gamma, lr=cfg.lr, hidden=cfg.hidden, shared=cfg.shared,
                         double_q=cfg.double_q, td_lambda=cfg.td_lambda,
                         compliance_weight=cfg.compliance_weight,
                         reward_scale=cfg.reward_scale)
    cls = QMIX if cfg.algo == "qmix" else IQL
    return cls(obs_dim, len(env.catalogue), len(agents), pooled_state_dim(env.config.grid),
               lcfg, cfg.device)


def episode_seed(seed: int, episode: int) -> int:
    """The environment seed of episode ``episode`` (from 1) of a run or test seeded ``seed``."""
    return seed * 1_000_003 + episode


# ----------------------------------------------------------------- checkpoints
def shard_path(run: Path, episode: int) -> Path:
    return run / REPLAY_DIR / f"ep{episode:07d}.npz"


def save_checkpoint(run: Path, cfg: TrainConfig, episode: int, env_steps: int, learner,
                    rng: np.random.Generator) -> None:
    """The learner and RNG states after ``episode`` (the buffer is in the shards), then the
    shards no later resume needs are deleted."""
    import torch

    state = {"format": FORMAT, "config": json.dumps(dataclasses.asdict(cfg), sort_keys=True),
             "episode": episode, "env_steps": env_steps, "learner": learner.state_dict(),
             "numpy_rng": json.dumps(rng.bit_generator.state),
             "torch_rng": torch.get_rng_state()}
    data = io.BytesIO()
    torch.save(state, data)
    engine.write_atomically(run / CHECKPOINT, data.getvalue())
    oldest_kept = episode - cfg.buffer_size + 1
    for path in (run / REPLAY_DIR).glob("ep*.npz"):
        if path.stem[2:].isdigit() and int(path.stem[2:]) < oldest_kept:
            path.unlink()


def load_checkpoint(run: Path, cfg: TrainConfig, mmap: bool = False) -> dict[str, Any]:
    """The run's checkpoint, validated; ``mmap`` maps the file instead of reading it."""
    import torch

    path = run / CHECKPOINT
    try:
        state = torch.load(path, weights_only=True, map_location="cpu", mmap=mmap)
    except Exception as exc:  # truncated, corrupt, or not a checkpoint at all
        raise BadInput(f"checkpoint {path} is unreadable ({type(exc).__name__}); "
                       f"nothing was changed") from None
    if not isinstance(state, dict) or not isinstance(state.get("format"), int):
        raise BadInput(f"{path} is not a guardian train checkpoint (format {FORMAT})")
    if state["format"] != FORMAT:
        raise BadInput(f"checkpoint {path} has format {state['format']}; this guardian train "
                       f"reads format {FORMAT} (format 1 kept the buffer inside; retrain)")
    if not _same_config(state.get("config"), cfg):
        raise BadInput(f"checkpoint {path} was written with another configuration than "
                       f"{run / CONFIG_NAME}")
    return state


def _same_config(saved: Any, cfg: TrainConfig) -> bool:
    """Whether a checkpoint's configuration (JSON) is ``cfg``; an option added after the
    checkpoint was written counts as equal while ``cfg`` has its default (the run then
    trained exactly as with that default)."""
    try:
        saved = json.loads(saved)
    except (TypeError, ValueError):
        return False
    if not isinstance(saved, dict):
        return False
    defaults = dataclasses.asdict(TrainConfig())
    current = {k: v for k, v in dataclasses.asdict(cfg).items()
               if k in saved or v != defaults[k]}
    return json.dumps(saved, sort_keys=True) == json.dumps(current, sort_keys=True)


def restore(state: dict[str, Any], learner, cfg: TrainConfig, run: Path):
    import torch

    try:
        learner.load_state_dict(state["learner"])
        buffer = rebuild_buffer(run, cfg, int(state["episode"]))
        rng = np.random.default_rng()
        rng.bit_generator.state = json.loads(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
    except (KeyError, ValueError, TypeError, RuntimeError, IndexError) as exc:
        raise BadInput(f"checkpoint does not fit this run: {exc}".splitlines()[0]) from None
    return buffer, rng


def rebuild_buffer(run: Path, cfg: TrainConfig, episode: int):
    """The buffer as it was after ``episode``: episodes ``episode - buffer_size + 1 ..
    episode`` from their shards, each in the slot it had (``ValueError`` if one is missing,
    damaged or does not fit)."""
    from .replay import EpisodeBuffer, read_shard

    buffer = EpisodeBuffer(cfg.buffer_size, cfg.max_steps)
    for k in range(max(1, episode - cfg.buffer_size + 1), episode + 1):
        buffer.put((k - 1) % cfg.buffer_size, read_shard(shard_path(run, k)))
    buffer.added = episode
    return buffer


# ---------------------------------------------------------------------- CSV
def truncate_csv(path: Path, episodes: int) -> None:
    """Keep the header and the first ``episodes`` complete rows (a partly written last row
    of a killed run is dropped with the rest)."""
    lines = path.read_bytes().split(b"\n") if path.exists() else []
    header = ",".join(COLUMNS).encode()
    if lines and lines[0] != header:
        raise BadInput(f"{path} does not have the columns of guardian train")
    kept = [header] + lines[1:1 + episodes]
    if len(kept) != episodes + 1 or any(not row for row in kept):
        raise BadInput(f"{path} holds fewer rows than the checkpoint's {episodes} episodes")
    engine.write_atomically(path, b"\n".join(kept) + b"\n")


def csv_row(episode: int, result, epsilon: float, loss: float | None, learn_s: float,
            wall_s: float) -> dict[str, Any]:
    m = result.metrics
    return {"episode": episode, "return": m["blue_reward"], "city_protection": m["city_protection"],
            "win": int(m["win"]), "threat_neutralisation_steps": m["threat_neutralisation_steps"],
            "masked_out": m["masked_out_actions"], "rejected": m["hq_suggestions_rejected"],
            # an action outside the enforced mask is refused by the environment (run as a
            # no-op), so what reached the world broke no norm; this counts the attempts
            "norm_violations": m["masked_out_actions"], "empty_masks": m["empty_mask_events"],
            "epsilon": epsilon, "loss": loss, "mask_ms": 1000 * result.mask_s / max(result.steps, 1),
            "learn_ms": 1000 * learn_s, "env_steps_per_s": result.steps / max(wall_s, 1e-9),
            "payload_efficiency": m["payload_efficiency"], "action_entropy": result.action_entropy,
            "mean_q": result.mean_q, "steps": result.steps}


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(round(value, 6))
    return str(value)


# ---------------------------------------------------------------------- loop
def train(cfg: TrainConfig, run: Path, resume: bool = False, progress: bool = True) -> int:
    import torch
    from tqdm import tqdm

    from .allocator import keep_freed_memory
    from .policies import LearnedPolicy, play_episode
    from .replay import EpisodeBuffer, write_shard

    torch.set_num_threads(cfg.threads)
    keep_freed_memory()  # each update's batch reuses the last one's pages (performance only)
    torch.manual_seed(cfg.seed)
    env = make_env(cfg)
    learner = make_learner(cfg, env)
    start, env_steps = 0, 0
    buffer = EpisodeBuffer(cfg.buffer_size, cfg.max_steps)
    rng = np.random.default_rng(cfg.seed)
    if resume and (run / CHECKPOINT).exists():
        state = load_checkpoint(run, cfg)
        buffer, rng = restore(state, learner, cfg, run)
        start, env_steps = int(state["episode"]), int(state["env_steps"])
    if resume:
        truncate_csv(run / CSV_NAME, start)
    else:
        (run / CSV_NAME).write_text(",".join(COLUMNS) + "\n")
    (run / REPLAY_DIR).mkdir(exist_ok=True)
    policy = LearnedPolicy(learner)
    with open(run / CSV_NAME, "a", newline="") as fh, \
            tqdm(total=cfg.episodes, initial=start, disable=not progress, unit="ep",
                 file=sys.stderr) as bar:
        writer = csv.writer(fh, lineterminator="\n")
        for episode in range(start + 1, cfg.episodes + 1):
            epsilon = cfg.epsilon(env_steps)
            armed_kills = ArmedKills(env) if cfg.armed_kill_bonus else None
            result = play_episode(env, policy, episode_seed(cfg.seed, episode), epsilon, rng,
                                  record=True, on_step=armed_kills)
            if armed_kills is not None:
                armed_kills.shape(env, result.episode["reward"], cfg.armed_kill_bonus)
            write_shard(shard_path(run, episode), result.episode)
            buffer.add(result.episode)
            env_steps += result.steps
            t0 = time.perf_counter()
            loss = learn_step(cfg, learner, buffer, episode, rng)
            learn_s = time.perf_counter() - t0
            row = csv_row(episode, result, epsilon, loss, learn_s, result.seconds + learn_s)
            writer.writerow([_format(row[c]) for c in COLUMNS])
            fh.flush()
            if episode % cfg.checkpoint_every == 0 or episode == cfg.episodes:
                save_checkpoint(run, cfg, episode, env_steps, learner, rng)
            bar.update(1)
            bar.set_postfix(ret=f"{row['return']:.1f}", prot=f"{row['city_protection']:.2f}",
                            eps=f"{epsilon:.2f}")
    return 0


class ArmedKills:
    """The ``on_step`` hook that finds, step by step, the BLUE drones that downed a RED drone
    armed at the start of the step (``armed_kill_bonus``): the world's kills of the step
    before are read at each call, the last step's in :meth:`shape`."""

    def __init__(self, env) -> None:
        from .policies import blue_agents
        from .world import RED

        self.red = RED
        self.row = {agent: i for i, agent in enumerate(blue_agents(env))}
        self.armed: set[str] | None = None  # RED drones armed before the step being played
        self.step = 0
        self.credits: list[tuple[int, int, float]] = []  # (step, BLUE row, share of a victim)

    def __call__(self, env, decision) -> None:
        self._collect(env)
        self.armed = {d.id for d in env.world.alive(self.red) if d.payload > 0}

    def _collect(self, env) -> None:
        if self.armed is None:  # before the first step: last_events is another episode's
            return
        killed = env.world.last_events.killed
        for shooter, victims in killed.items():
            for victim in victims:
                if shooter in self.row and victim in self.armed:
                    sharers = sum(1 for vs in killed.values() if victim in vs)
                    self.credits.append((self.step, self.row[shooter], 1.0 / sharers))
        self.step += 1

    def shape(self, env, reward: np.ndarray, bonus: float) -> None:
        """Adds ``bonus`` times each credit to ``reward`` (steps x BLUE drones), in place."""
        self._collect(env)
        for step, row, share in self.credits:
            reward[step, row] += bonus * share


def learn_step(cfg: TrainConfig, learner, buffer, episode: int,
               rng: np.random.Generator) -> float | None:
    """The updates after ``episode`` (none until ``batch_size`` episodes are stored) and the
    target refresh every ``target_update`` episodes; the mean loss, or ``None``."""
    losses = []
    if len(buffer) >= cfg.batch_size:
        for _ in range(cfg.updates_per_episode):
            losses.append(learner.learn(buffer.sample(cfg.batch_size, rng, cfg.sample_window)))
    if episode % cfg.target_update == 0:
        learner.update_target()
    return float(np.mean(losses)) if losses else None


# ----------------------------------------------------------------------- CLI
def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from learning.commands import train as command

    p = subparsers.add_parser("train", help=command.help, description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", type=Path, help="TOML file with any of the options below")
    p.add_argument("--out", type=Path, help="run folder (created; must not hold a run)")
    p.add_argument("--resume", type=Path, metavar="RUN", help="continue the run in RUN")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    defaults = TrainConfig()
    for f in dataclasses.fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        value = getattr(defaults, f.name)
        if isinstance(value, bool):
            p.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None)
        else:
            p.add_argument(flag, dest=f.name, type=type(value), default=None,
                           help=f"default {value}")
    p.set_defaults(func=cmd_train)
    return p


def cmd_train(args: argparse.Namespace) -> int:
    try:
        return _cmd_train(args)
    except BadInput as exc:
        print(f"guardian train: {exc}", file=sys.stderr)
        return 2


def _options(args: argparse.Namespace) -> dict[str, Any]:
    return {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
            if getattr(args, f.name) is not None}


def _cmd_train(args: argparse.Namespace) -> int:
    if args.resume is not None:
        if args.out is not None or args.config is not None or _options(args):
            raise BadInput("--resume takes the run's own config.toml; give no other options")
        run = args.resume
        if not (run / CONFIG_NAME).is_file():
            raise BadInput(f"{run} is not a guardian train run (no {CONFIG_NAME})")
        cfg = config_from_mapping(read_toml(run / CONFIG_NAME))
        return train(cfg, run, resume=True, progress=not args.no_progress)
    if args.out is None:
        raise BadInput("give --out RUN (or --resume RUN)")
    data = read_toml(args.config) if args.config is not None else {}
    data.update(_options(args))
    cfg = config_from_mapping(data)
    run = args.out
    if (run / CONFIG_NAME).exists() or (run / CSV_NAME).exists():
        raise BadInput(f"{run} already holds a run; use --resume {run} or another --out")
    if run.exists() and not run.is_dir():
        raise BadInput(f"{run} exists and is not a folder")
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise BadInput("--device cuda: no CUDA device is available")
    make_env(cfg)  # refuse a configuration the environment cannot build before writing
    run.mkdir(parents=True, exist_ok=True)
    engine.write_atomically(run / CONFIG_NAME, toml_text(cfg).encode())
    return train(cfg, run, progress=not args.no_progress)
