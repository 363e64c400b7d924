"""``guardian experiments grid``: the chapter-5 experiment grid, Tables 5.1/C.1, Figures 5.3/5.4.

    guardian experiments grid --preset small --out runs/grid-small            # local process pool
    guardian experiments grid --preset paper --out runs/grid --ray auto       # on a Ray cluster
    guardian experiments grid --preset small --out runs/grid --norm-combinations   # + C.7

A *trial* is one configuration of the grid (BLUE drones, grid side, B:R ratio, norms): it trains
with ``learning.train.train`` into ``DIR/trials/NAME`` (a normal ``guardian train`` run) and then
evaluates the last checkpoint with ``learning.evaluate.evaluate`` on unseen seeds; its
``result.json`` is written atomically last.  Trials run on an *executor*: a local process pool
(default, ``--workers``) or Ray (``--ray auto|ADDRESS``, or ``RAY_ADDRESS`` set), both behind the
same two-method interface, so the trial code is the same on both.  Run the command again to
resume: a trial with a result is skipped, one killed midway continues through train's resume
(no lost or repeated episode), and the tables are rebuilt from every result there;
``--report-only`` writes the tables and figures of the trials finished so far, running nothing.

Presets (section 5.5.1): ``paper`` is 16/32/64 BLUE x 64/128 x 1:1, 2:1, 3:1, 1:2, 1:3 x norms
on/off at 5000 episodes; ``small`` is 16 BLUE on 64x64, all five ratios, norms on/off, 300
episodes; ``test`` is a CI-size pair (2 BLUE on 8x8 at 1:1, norms on/off, 4 episodes of 10
steps).  ``--norm-combinations`` adds C.7's norm subsets (0, 2, 4, 6, 8 norms) at 1:1.

Outputs in DIR: ``table_5_1.csv``/``.md`` (city protection, win rate, threat neutralisation
steps) and ``table_C_1.csv``/``.md`` (payload efficiency, action entropy, mean Q), the seed's
compliance cost beside ours; ``figure_5_3.png`` (BLUE's reward while training, norms against
none, rolling mean with a one-sd band) and ``figure_C_1.png`` ... ``figure_C_6.png`` (the same
for each metric of Tables 5.1/C.1), ``figure_5_4.png`` (reward across norm subsets, with
``--norm-combinations``) and ``compliance_cost_heatmap.png``.

Compliance cost is the seed's (section 5.5.3): ``CC(B:R, M) = 1/N_ep sum_e M_norms(e) /
M_none(e)``, the per-episode ratio averaged over the training episodes; the norms and the
no-norms trial of a cell share the seed, so their episode ``e`` plays the same environment seed.
Episodes whose denominator is 0 or missing are left out of the mean (their count is reported).
A per-episode ratio of a 0/1 win is undefined, so the win rate's cost is the ratio of the two
training win rates ("-" where the no-norms BLUE never won).  An episode where RED was not
neutralised counts its length as its threat neutralisation steps.  The ``test`` columns are the
ratio of the two evaluations' means.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

import engine

from .train import (CONFIG_NAME, CSV_NAME, BadInput, TrainConfig, config_from_mapping, read_toml,
                    toml_text)

RESULT_NAME = "result.json"
MAX_WORKERS = 1024  # local processes; a cluster is for more (--ray)
RATIOS = ("1:1", "2:1", "3:1", "1:2", "1:3")
SEED_TABLES = Path(__file__).with_name("seed_tables.json")
# metric -> (the episodes.csv column, the evaluation's metric name); Table 5.1 then Table C.1
METRICS = {"city_protection": ("city_protection", "city_protection"),
           "win_rate": ("win", "win_rate"),
           "threat_neutralisation_steps": ("threat_neutralisation_steps",
                                           "threat_neutralisation_steps"),
           "payload_efficiency": ("payload_efficiency", "payload_efficiency"),
           "action_entropy": ("action_entropy", "action_entropy"),
           "mean_q": ("mean_q", "mean_q")}
TABLES = {"5_1": ("city_protection", "win_rate", "threat_neutralisation_steps"),
          "C_1": ("payload_efficiency", "action_entropy", "mean_q")}
ALL_NORMS = "all"
NO_NORMS = "none"


# ------------------------------------------------------------------------ trials
@dataclass(frozen=True)
class Trial:
    """One configuration of the grid; ``norms`` is "all", "none" or a subset like "1,2"."""

    blue: int
    grid: int
    ratio: str
    norms: str
    episodes: int
    eval_episodes: int
    max_steps: int = 200
    seed: int = 0
    eval_seed: int = 1000
    overrides: tuple[tuple[str, Any], ...] = ()  # extra TrainConfig fields (the test preset's)

    @property
    def name(self) -> str:
        norms = self.norms.replace(",", "-")
        return f"b{self.blue}_g{self.grid}_r{self.ratio.replace(':', '-')}_n{norms}"

    @property
    def cell(self) -> tuple[int, int, str]:
        return (self.blue, self.grid, self.ratio)

    def train_config(self, norms_file: str) -> TrainConfig:
        norms = NO_NORMS if self.norms == NO_NORMS else norms_file
        subset = "" if self.norms in (ALL_NORMS, NO_NORMS) else self.norms
        return config_from_mapping({"grid": self.grid, "blue": self.blue, "ratio": self.ratio,
                                    "norms": norms, "norm_subset": subset,
                                    "max_steps": self.max_steps, "episodes": self.episodes,
                                    "seed": self.seed, **dict(self.overrides)})

    def as_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "overrides": [list(p) for p in self.overrides]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Trial":
        return cls(**{**data, "overrides": tuple(tuple(p) for p in data.get("overrides", ()))})


@dataclass(frozen=True)
class Preset:
    blues: tuple[int, ...]
    grids: tuple[int, ...]
    ratios: tuple[str, ...]
    episodes: int
    eval_episodes: int
    max_steps: int = 200
    overrides: tuple[tuple[str, Any], ...] = ()


# The replay buffer holds whole episodes (about 15 MB for 16 drones on 64x64, docs/learning.md), so
# EPyMARL's 5000 episodes would need 75 GB and more per trial: the presets keep the last 200 / 100.
PRESETS = {
    "paper": Preset((16, 32, 64), (64, 128), RATIOS, episodes=5000, eval_episodes=100,
                    overrides=(("buffer_size", 200),)),
    "small": Preset((16,), (64,), RATIOS, episodes=300, eval_episodes=50,
                    overrides=(("buffer_size", 100),)),
    # CI size: small networks, a short buffer warm-up so that the learner really updates
    "test": Preset((2,), (8,), ("1:1",), episodes=4, eval_episodes=2, max_steps=10,
                   overrides=(("batch_size", 2), ("hidden", 8), ("target_update", 2),
                              ("checkpoint_every", 2))),
}


def norm_combinations() -> list[list[int]]:
    """C.7.0.1's subsets of 0, 2, 4, 6 and 8 norms (the seed's numbering)."""
    return json.loads(SEED_TABLES.read_text())["norm_combinations"]["subsets"]


def trials_of(preset: Preset, combinations: bool = False, episodes: int | None = None,
              eval_episodes: int | None = None, seed: int = 0) -> list[Trial]:
    """Every trial of ``preset``: norms on and off for each cell, then (``combinations``) the
    C.7 subsets at 1:1 on the preset's first grid."""
    common = dict(episodes=episodes or preset.episodes,
                  eval_episodes=eval_episodes or preset.eval_episodes,
                  max_steps=preset.max_steps, seed=seed, overrides=preset.overrides)
    out = [Trial(b, g, r, norms, **common) for b in preset.blues for g in preset.grids
           for r in preset.ratios for norms in (ALL_NORMS, NO_NORMS)]
    if combinations:
        for b in preset.blues:
            for subset in norm_combinations():
                norms = NO_NORMS if not subset else \
                    ALL_NORMS if len(subset) == 8 else ",".join(map(str, subset))
                trial = Trial(b, preset.grids[0], "1:1", norms, **common)
                if trial not in out:
                    out.append(trial)
    return out


def _start_run(trial: Trial, cfg: TrainConfig, run: Path) -> bool:
    """Create the run folder, or check that the one there is this trial's; True to resume."""
    if (run / CONFIG_NAME).is_file():
        if config_from_mapping(read_toml(run / CONFIG_NAME)) != cfg:
            raise BadInput(f"{run} holds a run of another configuration than trial {trial.name}")
        return True
    run.mkdir(parents=True, exist_ok=True)
    engine.write_atomically(run / CONFIG_NAME, toml_text(cfg).encode())
    return False


def run_trial(trial_data: dict[str, Any], out: str, norms_file: str) -> dict[str, Any]:
    """Train then evaluate one trial (in a worker: a process of the pool or a Ray task).
    Plain data in and out, so that both executors ship it the same way."""
    import torch

    from .evaluate import evaluate
    from .policies import LearnedPolicy
    from .train import load_checkpoint, make_env, make_learner, train

    torch.set_num_threads(1)
    trial = Trial.from_dict(trial_data)
    cfg = trial.train_config(norms_file)
    run = Path(out) / "trials" / trial.name
    resumed = _start_run(trial, cfg, run)
    t0 = time.perf_counter()
    train(cfg, run, resume=resumed, progress=False)
    t1 = time.perf_counter()
    env = make_env(cfg)
    learner = make_learner(cfg, env)
    learner.load_state_dict(load_checkpoint(run, cfg, mmap=True)["learner"])
    report = evaluate(env, LearnedPolicy(learner), trial.eval_episodes, trial.eval_seed)
    result = {"trial": trial.as_dict(), "name": trial.name, "evaluation": report,
              "train_s": t1 - t0, "eval_s": time.perf_counter() - t1, "resumed": resumed}
    engine.write_atomically(run / RESULT_NAME, engine.json_dumps(result, indent=1).encode())
    # the driver keeps a copy where the worker's disk is not its own (a cluster without a
    # shared file system): the tables and figures need only these two files
    return {**result, "episodes_csv": (run / CSV_NAME).read_text()}


def keep_result(out: Path, trial: Trial, result: dict[str, Any]) -> dict[str, Any]:
    """Write a worker's result and training CSV here unless the worker already did (a shared
    file system); the result without the CSV's text."""
    csv_text = result.pop("episodes_csv")
    if read_result(out, trial) is None:
        run = out / "trials" / trial.name
        run.mkdir(parents=True, exist_ok=True)
        engine.write_atomically(run / CSV_NAME, csv_text.encode())
        engine.write_atomically(run / RESULT_NAME, engine.json_dumps(result, indent=1).encode())
    return result


def read_result(out: Path, trial: Trial) -> dict[str, Any] | None:
    """The trial's finished result, or None (missing, or a partial file of another trial)."""
    path = out / "trials" / trial.name / RESULT_NAME
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("trial") == trial.as_dict() else None


# --------------------------------------------------------------------- executors
class PoolExecutor:
    """Trials in local worker processes (spawned: a fresh interpreter, no forked torch state)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def run(self, fn: Callable[..., dict], jobs: list[tuple]) -> Iterator[dict]:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=self.workers, mp_context=context) as pool:
            futures = [pool.submit(fn, *job) for job in jobs]
            for future in as_completed(futures):
                yield future.result()

    def close(self) -> None:
        pass


class RayExecutor:
    """Trials as Ray tasks of one CPU each, on the cluster at ``address`` ("auto": the one
    this machine belongs to); a Ray already initialised in this process is used as it is."""

    def __init__(self, address: str | None) -> None:
        import ray

        self.ray = ray
        self.started = not ray.is_initialized()
        if self.started:
            ray.init(address=address, log_to_driver=False)

    def run(self, fn: Callable[..., dict], jobs: list[tuple]) -> Iterator[dict]:
        task = self.ray.remote(num_cpus=1)(fn)
        pending = [task.remote(*job) for job in jobs]
        while pending:
            done, pending = self.ray.wait(pending, num_returns=1)
            yield self.ray.get(done[0])

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """A HOST:PORT (or ray://HOST:PORT) address must answer a TCP connection: Ray itself
    retries a dead address for minutes before it gives up."""
    import socket

    if address == "auto":
        return  # Ray finds the local cluster (or says at once that there is none)
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise BadInput(f"--ray expects auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except (OSError, ValueError) as exc:
        raise BadInput(f"cannot reach the Ray cluster at {address!r}: {exc}") from None


def make_executor(ray_address: str | None, workers: int):
    """Ray when an address is given (or RAY_ADDRESS is set), else the local pool."""
    address = ray_address or os.environ.get("RAY_ADDRESS")
    if not address:
        return PoolExecutor(workers)
    _check_reachable(address)
    try:
        return RayExecutor(address)
    except ModuleNotFoundError:
        raise BadInput("--ray needs Ray: pip install 'guardian[cluster]'") from None
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise BadInput(f"cannot reach the Ray cluster at {address!r}: "
                       f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


def run_grid(trials: list[Trial], out: Path, executor, norms_file: str,
             progress: bool = True) -> list[dict[str, Any]]:
    """Run every trial without a result on ``executor``; all results, in trial order."""
    from tqdm import tqdm

    done = {t.name: r for t in trials if (r := read_result(out, t)) is not None}
    todo = [t for t in trials if t.name not in done]
    with tqdm(total=len(trials), initial=len(done), unit="trial", disable=not progress,
              file=sys.stderr, desc="grid") as bar:
        jobs = [(t.as_dict(), str(out), norms_file) for t in todo]
        by_name = {t.name: t for t in todo}
        for result in executor.run(run_trial, jobs):
            done[result["name"]] = keep_result(out, by_name[result["name"]], result)
            bar.update(1)
            bar.set_postfix_str(result["name"])
    return [done[t.name] for t in trials]


# ------------------------------------------------------------- compliance cost
def episode_series(out: Path, trial: Trial, column: str) -> np.ndarray:
    """One training column of ``trial`` per episode (NaN where the value is missing; threat
    neutralisation steps fall back to the episode's length where RED survived)."""
    with open(out / "trials" / trial.name / CSV_NAME, newline="") as fh:
        rows = list(csv.DictReader(fh))

    def value(row: dict[str, str]) -> float:
        text = row[column]
        if text == "" and column == "threat_neutralisation_steps":
            text = row["steps"]
        return float(text) if text != "" else math.nan

    return np.array([value(r) for r in rows], dtype=float)


def compliance_cost(norms: np.ndarray, none: np.ndarray,
                    rate: bool = False) -> tuple[float | None, int]:
    """The seed's CC over paired episodes and the number of episodes it averages: the mean of
    ``norms[e] / none[e]`` where both exist and ``none[e] != 0``; for a rate, the ratio of
    the means.  None where nothing is defined."""
    n = min(len(norms), len(none))
    norms, none = norms[:n], none[:n]
    if rate:
        ok = ~np.isnan(norms) & ~np.isnan(none)
        if not ok.any() or np.mean(none[ok]) == 0:
            return None, int(ok.sum())
        return float(np.mean(norms[ok]) / np.mean(none[ok])), int(ok.sum())
    ok = ~np.isnan(norms) & ~np.isnan(none) & (none != 0)
    if not ok.any():
        return None, 0
    return float(np.mean(norms[ok] / none[ok])), int(ok.sum())


def _test_ratio(norms: dict, none: dict, metric: str) -> float | None:
    a = norms["evaluation"]["metrics"][metric]["mean"]
    b = none["evaluation"]["metrics"][metric]["mean"]
    return None if a is None or not b else a / b


def cost_rows(out: Path, trials: list[Trial], results: list[dict]) -> list[dict[str, Any]]:
    """One row per (metric, cell) with a norms and a no-norms trial: ours and the seed's."""
    seed = json.loads(SEED_TABLES.read_text())["compliance_cost"]
    by_key = {(t.cell, t.norms): r for t, r in zip(trials, results)}
    cells = sorted({t.cell for t in trials if (t.cell, ALL_NORMS) in by_key
                    and (t.cell, NO_NORMS) in by_key},
                   key=lambda c: (c[0], c[1], RATIOS.index(c[2]) if c[2] in RATIOS else 99))
    trial_of = {(t.cell, t.norms): t for t in trials}
    rows = []
    for metric, (column, eval_name) in METRICS.items():
        for cell in cells:
            on, off = trial_of[(cell, ALL_NORMS)], trial_of[(cell, NO_NORMS)]
            cc, n = compliance_cost(episode_series(out, on, column),
                                    episode_series(out, off, column), rate=metric == "win_rate")
            rows.append({"table": seed["metrics"][metric]["table"], "metric": metric,
                         "blue": cell[0], "grid": cell[1], "ratio": cell[2],
                         "ours_train": cc, "episodes_paired": n,
                         "ours_test": _test_ratio(by_key[(cell, ALL_NORMS)],
                                                  by_key[(cell, NO_NORMS)], eval_name),
                         "seed": _seed_value(seed, metric, cell)})
    return rows


def _seed_value(seed: dict, metric: str, cell: tuple[int, int, str]) -> float | None:
    column = f"{cell[0]}/{cell[1]}"
    if column not in seed["columns"] or cell[2] not in seed["ratios"]:
        return None
    return seed["metrics"][metric]["rows"][seed["ratios"].index(cell[2])][
        seed["columns"].index(column)]


def _cell_text(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def table_markdown(rows: list[dict[str, Any]], table: str) -> str:
    """Per metric, one line per B:R ratio and one column per (BLUE, grid): ours (train) /
    ours (test) / seed."""
    seed = json.loads(SEED_TABLES.read_text())["compliance_cost"]
    lines = [f"# Table {table.replace('_', '.')}: compliance cost (norms / no norms)", "",
             "Each cell: ours over the training episodes (the seed's definition) · ours on the "
             "test episodes (ratio of means) · the seed's. \"–\": undefined (BLUE did not win).",
             ""]
    for metric in TABLES[table]:
        mine = [r for r in rows if r["metric"] == metric]
        if not mine:
            continue
        cols = sorted({(r["blue"], r["grid"]) for r in mine})
        better = seed["metrics"][metric]["better"]
        lines += [f"## {metric} ({better} is better)", "",
                  "| B:R | " + " | ".join(f"{b} BLUE, {g}x{g}" for b, g in cols) + " |",
                  "|---|" + "---|" * len(cols)]
        for ratio in [r for r in RATIOS if any(m["ratio"] == r for m in mine)]:
            cells = []
            for b, g in cols:
                hit = [m for m in mine if (m["blue"], m["grid"], m["ratio"]) == (b, g, ratio)]
                cells.append(" · ".join(_cell_text(hit[0][k]) for k in
                                        ("ours_train", "ours_test", "seed")) if hit else "")
            lines.append(f"| {ratio} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def write_tables(out: Path, rows: list[dict[str, Any]]) -> list[Path]:
    written = []
    fields = ["table", "metric", "blue", "grid", "ratio", "ours_train", "episodes_paired",
              "ours_test", "seed"]
    for table in TABLES:
        mine = [r for r in rows if r["metric"] in TABLES[table]]
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        writer.writerows({k: ("" if r[k] is None else r[k]) for k in fields} for r in mine)
        for path, data in ((out / f"table_{table}.csv", text.getvalue()),
                           (out / f"table_{table}.md", table_markdown(rows, table) + "\n")):
            engine.write_atomically(path, data.encode())
            written.append(path)
    return written


# ----------------------------------------------------------------------- figures
def rolling_band(values: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Rolling mean and standard deviation over the last ``window`` episodes, missing values
    (NaN) left out; NaN where a window holds none."""
    present = ~np.isnan(values)
    filled = np.where(present, values, 0.0)
    sums = [np.concatenate([[0.0], np.cumsum(a)]) for a in (present, filled, filled ** 2)]
    hi = np.arange(1, len(values) + 1)
    lo = np.maximum(0, hi - window)
    count, total, squares = (c[hi] - c[lo] for c in sums)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
        var = np.where(count > 0, squares / count - mean ** 2, np.nan)
    return mean, np.sqrt(np.maximum(var, 0.0))


def _curve(ax, out: Path, trial: Trial, label: str, column: str = "return", **style) -> None:
    values = episode_series(out, trial, column)
    mean, sd = rolling_band(values, max(5, len(values) // 20))  # at least 5 for short runs
    x = np.arange(1, len(values) + 1)
    (line,) = ax.plot(x, mean, label=label, **style)
    ax.fill_between(x, mean - sd, mean + sd, color=line.get_color(), alpha=0.15)


def _save(fig, path: Path) -> Path:
    data = io.BytesIO()
    fig.savefig(data, format="png", dpi=110)
    engine.write_atomically(path, data.getvalue())
    return path


# Figure 5.3 (BLUE's reward) and Appendix C.6's Figures C.1-C.6, one training column each
CURVES = {"figure_5_3.png": ("return", "BLUE reward"),
          "figure_C_1.png": ("city_protection", "city protection"),
          "figure_C_2.png": ("win", "win rate"),
          "figure_C_3.png": ("threat_neutralisation_steps", "threat neutralisation steps"),
          "figure_C_4.png": ("payload_efficiency", "payload efficiency"),
          "figure_C_5.png": ("action_entropy", "action entropy"),
          "figure_C_6.png": ("mean_q", "mean Q")}


def figure_curves(out: Path, trials: list[Trial], filename: str) -> Path | None:
    """One training column per (BLUE, grid) panel, each ratio with norms (solid) against
    none (dashed)."""
    import matplotlib.pyplot as plt

    column, ylabel = CURVES[filename]
    pairs = [t for t in trials if t.norms == ALL_NORMS
             and dataclasses.replace(t, norms=NO_NORMS) in trials]
    panels = sorted({(t.blue, t.grid) for t in pairs})
    if not panels:
        return None
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4), squeeze=False)
    for ax, (b, g) in zip(axes[0], panels):
        for i, t in enumerate(p for p in pairs if (p.blue, p.grid) == (b, g)):
            colour = f"C{i}"
            _curve(ax, out, t, f"{t.ratio} norms", column, color=colour)
            _curve(ax, out, dataclasses.replace(t, norms=NO_NORMS), f"{t.ratio} none", column,
                   color=colour, linestyle="--")
        ax.set(title=f"{b} BLUE, {g}x{g}", xlabel="episode", ylabel=ylabel)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = _save(fig, out / filename)
    plt.close(fig)
    return path


def figure_norm_combinations(out: Path, trials: list[Trial]) -> Path | None:
    """Figure 5.4: training reward at 1:1 per BLUE count, one curve per norm subset."""
    import matplotlib.pyplot as plt

    subsets = [t for t in trials if t.ratio == "1:1" and t.norms not in (ALL_NORMS, NO_NORMS)]
    blues = sorted({t.blue for t in subsets})
    if not blues:
        return None
    fig, axes = plt.subplots(1, len(blues), figsize=(6 * len(blues), 4), squeeze=False)
    for ax, b in zip(axes[0], blues):
        grid = min(t.grid for t in subsets if t.blue == b)
        for i, t in enumerate(t for t in trials if t.blue == b and t.grid == grid
                              and t.ratio == "1:1"):
            label = {ALL_NORMS: "8 norms", NO_NORMS: "no norms"}.get(t.norms, f"[{t.norms}]")
            _curve(ax, out, t, label, color=f"C{i % 10}",
                   linestyle="-" if i < 10 else ":")
        ax.set(title=f"{b} vs {b}, {grid}x{grid}", xlabel="episode", ylabel="BLUE reward")
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    path = _save(fig, out / "figure_5_4.png")
    plt.close(fig)
    return path


def figure_heatmaps(out: Path, rows: list[dict[str, Any]]) -> Path | None:
    """One heat map per metric: B:R ratio x (BLUE, grid), our compliance cost (training)."""
    import matplotlib.pyplot as plt

    if not rows:
        return None
    fig, axes = plt.subplots(2, 3, figsize=(13, 7), squeeze=False)
    for ax, metric in zip(axes.flat, METRICS):
        mine = [r for r in rows if r["metric"] == metric]
        cols = sorted({(r["blue"], r["grid"]) for r in mine})
        ratios = [r for r in RATIOS if any(m["ratio"] == r for m in mine)]
        grid = np.full((len(ratios), len(cols)), np.nan)
        for r in mine:
            if r["ours_train"] is not None:
                grid[ratios.index(r["ratio"]), cols.index((r["blue"], r["grid"]))] = r["ours_train"]
        image = ax.imshow(grid, cmap="RdBu", vmin=0, vmax=2, aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, "–" if np.isnan(v) else f"{v:.2f}", ha="center", va="center",
                    fontsize=8)
        ax.set_xticks(range(len(cols)), [f"{b}/{g}" for b, g in cols], fontsize=7)
        ax.set_yticks(range(len(ratios)), ratios)
        ax.set_title(metric, fontsize=9)
        fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle("compliance cost (norms / no norms), BLUE drones / grid")
    fig.tight_layout()
    path = _save(fig, out / "compliance_cost_heatmap.png")
    plt.close(fig)
    return path


def write_outputs(out: Path, trials: list[Trial], results: list[dict]) -> list[Path]:
    rows = cost_rows(out, trials, results)
    written = write_tables(out, rows)
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ModuleNotFoundError:
        print("guardian experiments: matplotlib is not installed; no figures "
              "(pip install matplotlib)", file=sys.stderr)
        return written
    for path in (*(figure_curves(out, trials, name) for name in CURVES),
                 figure_norm_combinations(out, trials), figure_heatmaps(out, rows)):
        if path is not None:
            written.append(path)
    return written


# ------------------------------------------------------------------------- CLI
def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from learning.commands import experiments as command

    p = subparsers.add_parser("experiments", help=command.help, description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="experiments_command", required=True)
    g = sub.add_parser("grid", help="run (or resume) the grid and write its tables and figures")
    g.add_argument("--preset", choices=sorted(PRESETS), default="small")
    g.add_argument("--out", type=Path, required=True, help="folder of the grid (created)")
    g.add_argument("--ray", metavar="auto|ADDRESS", default=None,
                   help="run the trials on Ray (default: RAY_ADDRESS if set, else a local pool)")
    g.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2) // 2),
                   help="local pool size (default: half the CPUs)")
    g.add_argument("--norm-combinations", action="store_true",
                   help="add C.7's norm subsets (0/2/4/6/8 norms) at 1:1")
    g.add_argument("--episodes", type=int, default=None, help="training episodes per trial "
                   "(default: the preset's)")
    g.add_argument("--eval-episodes", type=int, default=None,
                   help="test episodes per trial (default: the preset's)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--norms", default="norms/guardian.norms", help="the rule file of 'norms on'")
    g.add_argument("--report-only", action="store_true",
                   help="run nothing: the tables and figures of the trials finished so far")
    g.add_argument("--no-progress", action="store_true")
    g.set_defaults(func=cmd_grid)
    return p


def cmd_grid(args: argparse.Namespace) -> int:
    try:
        return _cmd_grid(args)
    except BadInput as exc:
        print(f"guardian experiments grid: {exc}", file=sys.stderr)
        return 2


def _cmd_grid(args: argparse.Namespace) -> int:
    from .masks import resolve_norms_path

    for name in ("workers", "episodes", "eval_episodes"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise BadInput(f"--{name.replace('_', '-')} must be at least 1, got {value}")
    if args.workers > MAX_WORKERS:
        raise BadInput(f"--workers must be at most {MAX_WORKERS}, got {args.workers}")
    if args.out.exists() and not args.out.is_dir():
        raise BadInput(f"--out {args.out} exists and is not a folder")
    try:
        norms_file = str(resolve_norms_path(args.norms).resolve())
    except FileNotFoundError as exc:
        raise BadInput(str(exc)) from None
    trials = trials_of(PRESETS[args.preset], args.norm_combinations, args.episodes,
                       args.eval_episodes, args.seed)
    for trial in trials:  # refuse a configuration the environment cannot build, up front
        trial.train_config(norms_file)
    if args.report_only:
        finished = [(t, r) for t in trials if (r := read_result(args.out, t)) is not None]
        if not finished:
            raise BadInput(f"{args.out} holds no finished trial of this grid")
        trials, results = [t for t, _ in finished], [r for _, r in finished]
    else:
        executor = make_executor(args.ray, args.workers)
        args.out.mkdir(parents=True, exist_ok=True)
        try:
            results = run_grid(trials, args.out, executor, norms_file, not args.no_progress)
        finally:
            executor.close()
    for path in write_outputs(args.out, trials, results):
        print(path)
    return 0
