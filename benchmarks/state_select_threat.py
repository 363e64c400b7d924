"""The M^T recipe rule of docs/state.md ("M^T chosen on folds over all 181 training flights"):
each candidate trained on forward-chaining time-ordered folds of the training flights (seeds 0
and 1), its validation AUC per epoch, the score (the mean over epochs 11-30, folds and seeds)
and the choice. No test flight is read.

    python benchmarks/state_select_threat.py                 # the default preset (~6 CPU min)
    python benchmarks/state_select_threat.py --quick         # CI size: the test preset, 1 seed
    python benchmarks/state_select_threat.py --out curves.json
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from state.io import write_json  # noqa: E402
from state.model import preset  # noqa: E402
from state.select import CANDIDATES, FIRST_SCORED_EPOCH, select_recipe  # noqa: E402
from state.train import load_context  # noqa: E402


def table(result: dict, first_epoch: int) -> list[str]:
    folds = result["folds"]
    head = " | ".join(f"fold {k + 1} ({len(fit)} -> {len(val)})" for k, (fit, val) in enumerate(folds))
    out = [f"| candidate | {head} | score (mean epochs {first_epoch}..) | last epoch, mean |",
           "|---|" + "---|" * (len(folds) + 2)]
    for name, curves in result["curves"].items():
        per_fold = curves[..., first_epoch - 1:].mean(axis=(0, 2))
        cells = " | ".join(f"{v:.3f}" for v in per_fold)
        mark = " **chosen**" if name == result["choice"] else ""
        out.append(f"| {name}{mark} | {cells} | {result['scores'][name]:.3f} | {curves[..., -1].mean():.3f} |")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: the test preset, seed 0 only")
    parser.add_argument("--out", type=Path, help="write the per-epoch AUC curves here (JSON)")
    args = parser.parse_args(argv)
    if args.out is not None:  # refused before minutes of training, not after
        folder = args.out.parent
        if args.out.is_dir() or not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
            parser.error(f"--out {args.out}: give a file name in an existing folder this user can write")
    torch.set_num_threads(1)
    cfg = preset("test", threat_epochs=2) if args.quick else preset("default")
    first = 1 if args.quick else FIRST_SCORED_EPOCH
    ctx = load_context(cfg)
    result = select_recipe(cfg, ctx, CANDIDATES, seeds=(0,) if args.quick else (0, 1), first_epoch=first,
                           progress=not args.quick)
    positives = [int(ctx.shapes.label[val].sum()) for _, val in result["folds"]]
    print(f"preset {cfg.preset}, {len(ctx.shapes.train)} training flights, validation blocks' threatening "
          f"flights {positives}; choice: {result['choice']}\n")
    print("\n".join(table(result, first)))
    if args.out:
        try:
            write_json(args.out, {"choice": result["choice"], "scores": result["scores"],
                                  "curves": {k: np.asarray(v).tolist() for k, v in result["curves"].items()},
                                  "folds": [[fit.tolist(), val.tolist()] for fit, val in result["folds"]]})
        except OSError as exc:  # the folder went away or filled up meanwhile
            print(f"state_select_threat.py: --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
