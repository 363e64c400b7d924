"""``guardian env ...``: run or render GUARDIAN episodes from the command line.

``register(subparsers)`` adds the ``env`` command to the top-level ``guardian`` parser::

    guardian env run --steps 200 --blue 16 --ratio 1:1 --grid 64 --norms norms/guardian.norms
    guardian env render --out episode.gif --grid 32 --blue 8 --steps 60
    guardian env bench --grid 64 128 --blue 16 32 64

BLUE plays a uniformly random policy over its action mask (the masked-random baseline);
RED follows ``--red-policy``.  ``run`` prints the episode metrics (text or ``--format json``)
and the per-step timings.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

import engine


def _params(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise argparse.ArgumentTypeError(f"--param expects NAME=VALUE, got {item!r}")
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


def _subset(text: str | None) -> list[int | str] | None:
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",") if p.strip()]
    return [int(p) if p.isdigit() else p for p in parts]


def _grid(text: str) -> int | tuple[int, int]:
    try:
        if "x" in text.lower():
            m, n = text.lower().split("x")
            return (int(m), int(n))
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--grid expects N or MxN, got {text!r}") from None


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--grid", type=_grid, default=64, help="grid side N or MxN (default 64)")
    p.add_argument("--blue", type=int, default=16, help="number of BLUE drones (default 16)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--red", type=int, default=None, help="number of RED drones")
    g.add_argument("--ratio", default="1:1", help="BLUE:RED ratio when --red is not given "
                                                   "(default 1:1)")
    p.add_argument("--norms", default="norms/guardian.norms",
                   help="norm file for BLUE's masks, or 'none' for the unconstrained baseline")
    p.add_argument("--norm-subset", default=None,
                   help="comma-separated norm numbers or names to keep, e.g. 1,2,3,4")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a norm-file param (repeatable)")
    p.add_argument("--mask-path", choices=["auto", "fast", "clingo"], default="auto",
                   help="how masks are computed: vectorised rules (fast) or clingo")
    p.add_argument("--red-policy", choices=["greedy", "priority", "random"],
                   default="greedy")
    p.add_argument("--steps", type=int, default=200, help="episode length cap (max_steps)")
    p.add_argument("--p-comm", type=float, default=0.8, help="BLUE link reliability")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--hq", choices=["none", "random"], default="none",
                   help="HQ suggestions: none, or a masked-random entry of each drone's mask")


def _make(args: argparse.Namespace, render: bool = False):
    import learning

    norms = None if str(args.norms).lower() in ("none", "") else args.norms
    return learning.parallel_env(
        grid=args.grid, blue=args.blue, red=args.red,
        ratio=None if args.red is not None else args.ratio, norms=norms,
        norm_subset=_subset(args.norm_subset), params=_params(args.param) or None,
        mask_path=args.mask_path, red_policy=args.red_policy, max_steps=args.steps,
        p_comm=args.p_comm,
        seed=args.seed, render_mode="rgb_array" if render else None)


def masked_random_episode(env, seed: int, frames: list | None = None, progress: bool = False,
                          hq: bool = False, save_state: Path | None = None) -> tuple[int, float]:
    """Play one episode with BLUE uniformly random over its masks (the masked-random
    baseline); with ``hq`` a masked-random HQ suggests an entry of each drone's own mask
    every step (so norm 3 has orders to bind).  ``save_state``: the first step's state is
    written there for ``guardian studio`` (learning/studio_view.py).  Returns (steps,
    seconds in ``env.step``)."""
    obs, _ = env.reset(seed=seed)
    if save_state is not None:
        from .studio_view import map_state_text

        engine.write_atomically(save_state, map_state_text(env.world))
    rng = np.random.default_rng(seed)
    steps, t_step = 0, 0.0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=env.config.max_steps, desc="steps", file=sys.stderr, leave=False)
    if frames is not None:
        frames.append(env.render())
    while env.agents:
        masks = {a: obs[a]["action_mask"] for a in env.agents}
        if hq:
            masks = env.action_masks({a: int(rng.choice(np.flatnonzero(m)))
                                      for a, m in masks.items()})
        acts = {a: int(rng.choice(np.flatnonzero(masks[a]))) for a in env.agents}
        t0 = time.perf_counter()
        obs, *_ = env.step(acts)
        t_step += time.perf_counter() - t0
        steps += 1
        if frames is not None:
            frames.append(env.render())
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return steps, t_step


def _save_state_path(text: str) -> Path:
    path = Path(text)
    if path.suffix != ".lp":
        raise argparse.ArgumentTypeError(f"expected a .lp file to write the state to, got {text!r}")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"the folder {str(path.parent)!r} does not exist")
    return path


def cmd_run(args: argparse.Namespace) -> int:
    try:
        env = _make(args)
    except ModuleNotFoundError:
        raise  # a package of the learning extra: `guardian` names the extra to install
    except (ValueError, TypeError, FileNotFoundError, ImportError) as exc:
        print(f"guardian env run: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # norm errors from the engine carry their own diagnostic
        print(f"guardian env run: {exc}", file=sys.stderr)
        return 2
    try:
        steps, t_step = masked_random_episode(env, args.seed, hq=args.hq == "random",
                                              progress=args.format == "text" and sys.stderr.isatty(),
                                              save_state=args.save_state)
    except OSError as exc:  # --save-state's file (a name too long, a full disk): as render's --out
        print(f"guardian env run: cannot write {str(args.save_state)!r}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    metrics = env.episode_metrics()
    timing = {"step_ms": 1000 * t_step / max(steps, 1),
              "mask_ms": 1000 * env.timings["mask_s"] / max(steps + 1, 1)}
    config = {"grid": list(env.config.grid), "blue": env.config.n_blue, "red": env.config.n_red,
              "norms": args.norms, "norm_subset": args.norm_subset, "seed": args.seed,
              "red_policy": args.red_policy, "hq": args.hq}
    if args.format == "json":
        print(engine.json_dumps({"config": config, "metrics": metrics, "timing": timing}, indent=2))
    else:
        print(f"GUARDIAN episode: {config['grid'][0]}x{config['grid'][1]}, "
              f"{config['blue']} BLUE vs {config['red']} RED, norms={args.norms}")
        for k, v in {**metrics, **timing}.items():
            if isinstance(v, float):
                v = f"{v:.4f}"
            print(f"  {k:30s} {v}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .render import save_frames

    out = str(args.out)
    if not out.lower().endswith((".png", ".gif")):
        print("guardian env render: --out must end in .png or .gif", file=sys.stderr)
        return 2
    folder = Path(out).parent
    if not folder.is_dir():
        print(f"guardian env render: --out folder {str(folder)!r} does not exist", file=sys.stderr)
        return 2
    try:
        env = _make(args, render=True)
    except ModuleNotFoundError:
        raise  # a package of the learning extra: `guardian` names the extra to install
    except Exception as exc:
        print(f"guardian env render: {exc}", file=sys.stderr)
        return 2
    frames: list = []
    masked_random_episode(env, args.seed, frames, hq=args.hq == "random")
    if out.lower().endswith(".png"):
        frames = frames[-1:]
    try:
        save_frames(frames, out, fps=args.fps)
    except OSError as exc:
        print(f"guardian env render: cannot write {out!r}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({len(frames)} frame{'s' if len(frames) != 1 else ''})")
    return 0


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``env run`` and ``env render`` to a top-level ``guardian`` parser."""
    from learning.commands import env as command

    env_p = subparsers.add_parser(
        "env", help=command.help,
        description="Run, render or benchmark GUARDIAN episodes (BLUE plays a random policy "
                    "over its norm-derived action mask).",
        epilog="examples:\n"
               "  guardian env run --steps 200 --blue 16 --ratio 1:1 --grid 64 "
               "--norms norms/guardian.norms\n"
               "  guardian env run --norms none --format json\n"
               "  guardian env render --out episode.gif --grid 32 --blue 8 --steps 60\n"
               "  guardian env bench --grid 64 --blue 16 64",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = env_p.add_subparsers(dest="env_command", metavar="{run,render,bench}")
    sub.required = True
    run_p = sub.add_parser("run", help="play one episode and print its metrics")
    _common(run_p)
    run_p.add_argument("--format", choices=["text", "json"], default="text")
    run_p.add_argument("--save-state", type=_save_state_path, default=None, metavar="FILE.lp",
                       help="write the first step's state (engine facts and the whole map) for "
                            "`guardian studio`")
    run_p.set_defaults(func=cmd_run)
    ren_p = sub.add_parser("render", help="write a PNG (last frame) or animated GIF")
    _common(ren_p)
    ren_p.add_argument("--out", required=True, help="output file, .png or .gif")
    ren_p.add_argument("--fps", type=int, default=5, help="GIF frame rate")
    ren_p.set_defaults(func=cmd_render)
    bench_p = sub.add_parser("bench", help="step and mask times, no norms vs norms")
    bench_p.add_argument("--grid", type=int, nargs="+", default=[64, 128])
    bench_p.add_argument("--blue", type=int, nargs="+", default=[16, 32, 64])
    bench_p.add_argument("--norms", default="norms/guardian.norms",
                         help="norm file measured next to the unconstrained baseline")
    bench_p.add_argument("--steps", type=int, default=20)
    bench_p.add_argument("--seed", type=int, default=0)
    bench_p.add_argument("--format", choices=["text", "json"], default="text")
    bench_p.set_defaults(func=cmd_bench)
    return env_p


def cmd_bench(args: argparse.Namespace) -> int:
    from .bench import format_table, table

    try:
        norms = (None,) if str(args.norms).lower() == "none" else (None, args.norms)
        rows = table(args.grid, args.blue, norms, args.steps, args.seed)
    except ModuleNotFoundError:
        raise  # a package of the learning extra: `guardian` names the extra to install
    except Exception as exc:
        print(f"guardian env bench: {exc}", file=sys.stderr)
        return 2
    print(engine.json_dumps(rows, indent=2) if args.format == "json" else format_table(rows))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m learning.cli env run ...``)."""
    parser = argparse.ArgumentParser(prog="guardian")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
