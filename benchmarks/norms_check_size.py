"""`guardian norms check` on big rule files: 0.1, 0.4 and 1 MB.

Each file is norms/guardian.norms followed by generated items (a definition over the cell values
and a norm that reads it, numbered), up to the size, at most the default rule-file bound of
1,000,000 bytes. Per size: the command itself (a fresh process, imports included: its wall time
and its CPU time), and in this process each stage of ``engine.load`` as CPU seconds (wall
seconds in brackets): parsing (the fast reading: engine/language/lalr_driver.py's loop over the
LALR tables with the AST built by engine/language/reductions.py), the static checks, the number
checks; and, side by side in the same run, the reference reading the parser falls back to for
errors (Lark's parse tree with positions, then the builder), so the two readings' ratio is
measured under the same load. Target: 1 MB in <= 2 s.

With ``--baseline DIR`` (another checkout, e.g. ``git archive main | tar -x -C /tmp/old``) the
command also runs there, alternating with this checkout ``--rounds`` times on the same files,
and the lower wall and CPU of each are printed side by side (the stages are this checkout's).

    python benchmarks/norms_check_size.py            # 0.1, 0.4 and 1 MB
    python benchmarks/norms_check_size.py --baseline /tmp/old --rounds 3
    python benchmarks/norms_check_size.py --quick    # CI size (50 kB)
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from engine.compiler import check_numbers  # noqa: E402
from engine.language.checks import check  # noqa: E402
from engine.language import parser as norm_parser  # noqa: E402
from engine.language.gc_pause import no_cyclic_gc  # noqa: E402
from engine.language.parser import parse_file  # noqa: E402
from engine.limits import DEFAULT_MAX_FILE_BYTES, file_bound  # noqa: E402

GUARDIAN = ROOT / "norms" / "guardian.norms"


def generated_item(k: int) -> str:
    return (f"define hot_{k}(I, J) when utility(I, J, V), V > {k % 97}, adjacent(I, J, P, Q), "
            f"utility(P, Q, W), W < V.\n"
            f'norm gen_{k} "Generated norm {k}: hold fire near hot cells":\n'
            f"    forbid fire_at_drone(D, E) when blue(D), red(E), in_fire_range(D, E), position(E, I, J),\n"
            f"         hot_{k}(I, J), not immediate_threat(E).\n")


def write_rule_file(path: Path, size: int) -> int:
    """A valid rule file of at most ``size`` bytes (as close as whole items allow)."""
    chunks = [GUARDIAN.read_text(encoding="utf-8")]
    total, k = len(chunks[0].encode()), 0
    while True:
        k += 1
        item = generated_item(k)
        if total + len(item.encode()) > size:
            break
        chunks.append(item)
        total += len(item.encode())
    path.write_text("".join(chunks), encoding="utf-8")
    return total


def timed(work) -> tuple[object, float, float]:
    """``work()``'s result, its CPU seconds and its wall seconds."""
    cpu, wall = time.process_time(), time.perf_counter()
    result = work()
    return result, time.process_time() - cpu, time.perf_counter() - wall


def stages(path: Path) -> dict[str, tuple[float, float]]:
    """(CPU, wall) seconds of each stage of loading the file, in this process, and of the
    reference reading of the same text."""
    with file_bound(None):
        normfile, *parse = timed(lambda: parse_file(path))
    table, *checks = timed(lambda: check(normfile, {}))
    _, *numbers = timed(lambda: check_numbers(normfile, table))
    text = path.read_text(encoding="utf-8")
    with no_cyclic_gc():  # as parse_text runs it
        _, *reference = timed(lambda: norm_parser._parse_with_tree(text, path.name))
    return {"parse": parse, "checks": checks, "numbers": numbers, "reference": reference}


def command_seconds(path: Path, root: Path = ROOT) -> tuple[float, float]:
    """The command's wall seconds and its CPU seconds (user + system, from the OS), run from
    ``root``'s code (``python -m engine`` there imports that checkout's engine)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "engine", "norms", "check", str(path)], cwd=root,
                          capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"guardian norms check failed on {path.name} ({root}): {done.stderr.strip()[-500:]}")
    return seconds, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best_of(path: Path, roots: list[Path], rounds: int) -> list[tuple[float, float]]:
    """Per root, the lowest wall and the lowest CPU seconds of ``rounds`` runs, the roots
    alternating so that each sees the same load."""
    runs: list[list[tuple[float, float]]] = [[] for _ in roots]
    for _ in range(rounds):
        for k, root in enumerate(roots):
            runs[k].append(command_seconds(path, root))
    return [(min(w for w, _ in times), min(c for _, c in times)) for times in runs]


def _both(seconds: tuple[float, float]) -> str:
    return f"{seconds[0]:.2f} ({seconds[1]:.2f})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: one 50 kB file")
    parser.add_argument("--sizes", type=float, nargs="+", default=[0.1, 0.4, 1.0], help="megabytes")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR",
                        help="another checkout whose command runs alternating with this one's")
    parser.add_argument("--rounds", type=int, default=None,
                        help="runs of the command per size (default 1; 3 with --baseline): the lowest is printed")
    args = parser.parse_args(argv)
    sizes = [0.05] if args.quick else args.sizes
    if any(not 0 < mb <= DEFAULT_MAX_FILE_BYTES / 1e6 for mb in sizes):
        parser.error(f"sizes are in (0, {DEFAULT_MAX_FILE_BYTES / 1e6:g}] MB (the default rule-file bound)")
    if args.baseline is not None and not (args.baseline / "engine" / "__main__.py").is_file():
        parser.error(f"--baseline {args.baseline}: no engine/__main__.py there")
    rounds = args.rounds if args.rounds is not None else (3 if args.baseline is not None else 1)
    if rounds < 1:
        parser.error("--rounds must be at least 1")
    roots = [ROOT] + ([args.baseline.resolve()] if args.baseline is not None else [])
    old = " | baseline's command wall s | its CPU s" if args.baseline is not None else ""
    print("(stages: CPU s of this process, wall s in brackets)")
    print(f"| file MB | bytes | lines | guardian norms check wall s | its CPU s{old} | parse s | checks s | numbers s "
          "| reference reading s | CPU s per MB (command) |")
    columns = 10 + 2 * (len(roots) - 1)
    print("|" + " ---: |" * columns)
    with tempfile.TemporaryDirectory() as folder:
        for mb in sizes:
            path = Path(folder) / f"big_{mb:g}.norms"
            size = write_rule_file(path, min(int(mb * 1e6), DEFAULT_MAX_FILE_BYTES))
            lines = path.read_text(encoding="utf-8").count("\n")
            commands = best_of(path, roots, rounds)
            parts = stages(path)
            shown = " | ".join(f"{wall:.2f} | {cpu:.2f}" for wall, cpu in commands)
            print(f"| {mb:g} | {size:,} | {lines:,} | {shown} | {_both(parts['parse'])} "
                  f"| {_both(parts['checks'])} | {_both(parts['numbers'])} | {_both(parts['reference'])} "
                  f"| {commands[0][1] / (size / 1e6):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
