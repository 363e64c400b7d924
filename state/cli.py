"""``guardian state train|generate|evaluate`` (also ``python -m state ...``).

Bad input (an unknown preset, a region outside the city, a model folder of another version, a
corrupt checkpoint, a missing data file) prints one line on stderr and exits 2; outputs are
written atomically, so nothing half-written is left behind.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

__all__ = ["build_parser", "main", "register"]

EXIT_USAGE = 2
MAX_SEED = 2**31 - 1
MAX_FLIGHTS = 100_000


class _UserError(Exception):
    pass


def _whole_number(what: str, low: int, high: int):
    """An argparse type: a whole number in ``low .. high``, refused in words otherwise."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"bad {what} {text!r}: use a whole number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"bad {what} {value}: use {low} .. {high}")
        return value

    parse.__name__ = what
    return parse


def _dews_models(text: str) -> tuple[str, ...]:
    """An argparse type: comma-separated names of DEWS's classifier suite, refused in words otherwise."""
    from dews.models import MODEL_NAMES

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    bad = [n for n in names if n not in MODEL_NAMES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"bad DEWS models {text!r}: choose from {', '.join(MODEL_NAMES)}")
    return names


_seed = _whole_number("seed", 0, MAX_SEED)
_count = _whole_number("count", 1, MAX_FLIGHTS)


def _common(p) -> None:
    p.add_argument("--seed", type=_seed, default=0, help="seed of every random draw (default 0)")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the networks run (default cpu)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train STATE (M^T first, then G and M^V) into a run folder; resumable")
    p.add_argument("--preset", choices=("test", "default", "full"), default="default",
                   help="test: CI-sized; default: the demo (docs/state.md); full: the seed's 1000 epochs")
    p.add_argument("--encoder", choices=("autoencoder", "histogram", "clip"), default=None,
                   help="map encoder (default: the preset's, autoencoder; clip needs --clip-checkpoint)")
    p.add_argument("--clip-checkpoint", type=Path, default=None,
                   help="a local CLIP vision-tower state dict (torch.save of model.visual.state_dict()); "
                        "implies --encoder clip; nothing is downloaded")
    p.add_argument("--out", type=Path, required=True, help="run folder (rerun with the same options to resume)")
    _common(p)
    p.set_defaults(_state=_cmd_train)


def _model_options(p) -> None:
    """What ``generate`` and ``score`` draw from: a trained run, a city and a region of it."""
    p.add_argument("--model", type=Path, required=True, help="a run folder of guardian state train")
    p.add_argument("--city", default="builtin",
                   help="builtin (default), helsinki, synthetic[:SEED] or a folder with assets.geojson")
    p.add_argument("--region", default="all", help="all (default), a sub-region r0-0 .. r3-3, or X0,Y0,SIDE metres")


def _add_generate(sub) -> None:
    p = sub.add_parser("generate", help="synthesise flights of a threat class over a region")
    _model_options(p)
    p.add_argument("--threat", choices=("high", "low"), required=True, help="high: threatening; low: safe")
    p.add_argument("--n", type=_count, default=100, help="number of flights (default 100)")
    p.add_argument("--longest", action="store_true", help="the authors' longest-BFS ordering instead of M^T's pick")
    p.add_argument("--out", type=Path, required=True, help="folder for planar/*.png and trajectories.csv")
    _common(p)
    p.set_defaults(_state=_cmd_generate)


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="Table 3.2 on the real shapes: every method and ablation, CSV + Markdown")
    p.add_argument("--preset", choices=("test", "default", "full"), default="default")
    p.add_argument("--protocol", choices=("holdout", "unseen-region"), default="holdout",
                   help="holdout (default): flights split by time; unseen-region: the flights on held-out "
                        "sub-regions test, the others train")
    p.add_argument("--held-out", default=None,
                   help="for unseen-region: comma-separated sub-regions to hold out (default: the east column "
                        "r0-3,r1-3,r2-3,r3-3)")
    p.add_argument("--out", type=Path, required=True, help="folder for table.csv, table.md, figures and runs/")
    _common(p)
    p.set_defaults(_state=_cmd_evaluate)


def _add_score(sub) -> None:
    p = sub.add_parser("score", help="generated flights of each class scored by the real-data DEWS classifier "
                                     "and checked against norms/airspace.norms")
    _model_options(p)
    p.add_argument("--n", type=_count, default=50, help="flights per class (default 50)")
    dews = p.add_mutually_exclusive_group()
    dews.add_argument("--dews-models", type=_dews_models, default=None,
                      help="comma-separated members of DEWS's fusion, refitted on the real table "
                           "(default: its whole suite)")
    dews.add_argument("--dews-model", type=Path, default=None,
                      help="a fitted DEWS model file (guardian dews fit --out FILE) used as it is, instead of "
                           "refitting the fusion (~20 s)")
    p.add_argument("--out", type=Path, required=True, help="folder for score.json and score.md")
    _common(p)
    p.set_defaults(_state=_cmd_score)


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``state`` (with ``train``, ``generate``, ``evaluate``, ``score``) to ``subparsers``."""
    from state.commands import state as command

    p = subparsers.add_parser("state", help=command.help, description=command.help + ".")
    sub = p.add_subparsers(dest="state_command", metavar="{train,generate,evaluate,score}")
    sub.required = True
    _add_train(sub)
    _add_generate(sub)
    _add_evaluate(sub)
    _add_score(sub)
    p.set_defaults(func=run, run=run)
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="guardian")
    sub = parser.add_subparsers(dest="command", metavar="state")
    sub.required = True
    register(sub)
    return parser


def run(args: argparse.Namespace) -> int:
    """Execute a parsed ``state`` command; user errors become one line on stderr and exit 2."""
    import torch

    from dews.data import DewsDataError

    from .data import StateDataError

    torch.set_num_threads(1)  # small networks on shared cores: threads only contend
    try:
        return args._state(args)
    except (_UserError, StateDataError, DewsDataError) as exc:
        print(f"guardian state {args.state_command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        where = f" {exc.filename}" if exc.filename else ""
        print(f"guardian state {args.state_command}: error: cannot use{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "state":
        argv = ["state", *argv]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    return run(args)


def _device(name: str) -> str:
    import torch

    if name == "cuda" and not torch.cuda.is_available():
        raise _UserError("--device cuda: no CUDA device is available here (use --device cpu)")
    return name


def _folder(path: Path, option: str = "--out") -> Path:
    if path.exists() and not path.is_dir():
        raise _UserError(f"{option} {path} is a file, not a folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def _config(args):
    from .model import preset

    overrides = {"seed": args.seed}
    if getattr(args, "encoder", None):
        overrides["encoder"] = args.encoder
    checkpoint = getattr(args, "clip_checkpoint", None)
    if checkpoint is not None:
        if overrides.get("encoder", "clip") != "clip":
            raise _UserError(f"--clip-checkpoint goes with --encoder clip, not --encoder {args.encoder}")
        overrides.update(encoder="clip", clip_checkpoint=str(checkpoint.resolve()))
    elif overrides.get("encoder") == "clip":
        raise _UserError("--encoder clip needs --clip-checkpoint FILE (a local checkpoint; nothing is downloaded)")
    return preset(args.preset, **overrides)


def _cmd_train(args) -> int:
    from .train import train

    device = _device(args.device)
    cfg = _config(args)
    if cfg.encoder == "clip":
        from .clip import load_clip_encoder

        load_clip_encoder(cfg.clip_checkpoint)  # refused in words before the run folder is made
    out = _folder(args.out)
    train(cfg, out, progress=not args.no_progress, device=device)
    print(f"trained STATE (preset {cfg.preset}) into {out}")
    return 0


def _model_city_region(args):
    """The trained run, the city and the region of a ``generate``/``score`` command, checked."""
    from dews.cli import load_city

    from .geo import parse_region
    from .train import load_trained

    device = _device(args.device)
    trained = load_trained(args.model).to(device)
    try:
        city = load_city(args.city)
    except Exception as exc:  # dews's own worded errors (unknown city, missing files)
        raise _UserError(str(exc)) from None
    return trained, city, parse_region(city, args.region, k=trained.cfg.sub_regions)


def _cmd_generate(args) -> int:
    from .generate import generate, write_generated

    trained, city, region = _model_city_region(args)
    out = _folder(args.out)
    theta = 1 if args.threat == "high" else 0
    flights = generate(trained, city, region, theta, args.n, args.seed, longest=args.longest,
                       progress=not args.no_progress)
    path = write_generated(out, flights)
    print(f"{len(flights)} {args.threat}-threat flights over {region.name} -> {path} and {out / 'planar'}/")
    return 0


def _cmd_evaluate(args) -> int:
    from .evaluate import evaluate
    from .geo import sub_region_names
    from .train import check_held_out, east_column

    _device(args.device)
    cfg = _config(args)
    if args.held_out is not None and args.protocol != "unseen-region":
        raise _UserError("--held-out needs --protocol unseen-region")
    held_out = east_column(cfg.sub_regions) if args.held_out is None else [
        h.strip() for h in args.held_out.split(",") if h.strip()]
    check_held_out(held_out, sub_region_names(cfg.sub_regions))
    out = _folder(args.out)
    evaluate(cfg, out, progress=not args.no_progress, protocol=args.protocol, held_out=held_out)
    print((out / "table.md").read_text(), end="")
    return 0


def _cmd_score(args) -> int:
    from .adapters import fit_real_classifier, load_saved_classifier, markdown, score_generated
    from .io import write_json, write_text

    trained, city, region = _model_city_region(args)
    if args.dews_model is not None:  # read (and refused in words) before the output folder is made
        classifier = load_saved_classifier(args.dews_model)
        source = (f"the model file {args.dews_model} (threatening iff {classifier.label} >= "
                  f"{classifier.threshold})")
    else:
        classifier = fit_real_classifier(models=args.dews_models, seed=args.seed)
        source = "its late fusion trained on the real Hague table's earliest 75 % (threatening iff threat_score >= 7)"
    out = _folder(args.out)
    rows = score_generated(trained, city, region, args.n, args.seed, classifier=classifier,
                           progress=not args.no_progress)
    table = (f"# Generated flights scored by DEWS and the airspace norms ({args.n} per class over {region.name}, "
             f"seed {args.seed})\n\nShares with Wilson 95 % intervals in brackets. DEWS: {source}, "
             "its own threshold.\n\n" + markdown(rows))
    write_json(out / "score.json", rows)
    write_text(out / "score.md", table)
    print(table, end="")
    return 0
