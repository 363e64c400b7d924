"""`guardian norms check` on big rule files: 0.1, 0.5 and 1 MB.

Each file is norms/guardian.norms followed by generated items (a definition over the cell values
and a norm that reads it, numbered), up to the size, at most the default rule-file bound of
1,000,000 bytes. Per size: the wall time of the command itself (a fresh process, imports
included), and in this process the time of each stage of ``engine.load``: parsing (Lark, the
tree, the AST), the static checks, the number checks. Target: 1 MB in <= 2 s.

    python benchmarks/norms_check_size.py            # 0.1, 0.5 and 1 MB
    python benchmarks/norms_check_size.py --quick    # CI size (50 kB)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from engine.compiler import check_numbers  # noqa: E402
from engine.language.checks import check  # noqa: E402
from engine.language.parser import parse_file  # noqa: E402
from engine.limits import DEFAULT_MAX_FILE_BYTES, file_bound  # noqa: E402

GUARDIAN = ROOT / "norms" / "guardian.norms"
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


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


def stages(path: Path, clock) -> dict[str, float]:
    """Seconds of each stage of loading the file, in this process."""
    out = {}
    with file_bound(None):
        start = clock()
        normfile = parse_file(path)
        out["parse"] = clock() - start
    start = clock()
    table = check(normfile, {})
    out["checks"] = clock() - start
    start = clock()
    check_numbers(normfile, table)
    out["numbers"] = clock() - start
    return out


def command_seconds(path: Path) -> float:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "engine", "norms", "check", str(path)], cwd=ROOT,
                          capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"guardian norms check failed on {path.name}: {done.stderr.strip()[-500:]}")
    return seconds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI size: one 50 kB file")
    parser.add_argument("--sizes", type=float, nargs="+", default=[0.1, 0.5, 1.0], help="megabytes")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                        help="the stages' clock: wall time, or this process's CPU time")
    args = parser.parse_args(argv)
    sizes = [0.05] if args.quick else args.sizes
    if any(not 0 < mb <= DEFAULT_MAX_FILE_BYTES / 1e6 for mb in sizes):
        parser.error(f"sizes are in (0, {DEFAULT_MAX_FILE_BYTES / 1e6:g}] MB (the default rule-file bound)")
    print(f"(stages: {args.clock} clock; the command: wall)")
    print("| file MB | bytes | lines | guardian norms check s | parse s | checks s | numbers s | s per MB (command) |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory() as folder:
        for mb in sizes:
            path = Path(folder) / f"big_{mb:g}.norms"
            size = write_rule_file(path, min(int(mb * 1e6), DEFAULT_MAX_FILE_BYTES))
            lines = path.read_text(encoding="utf-8").count("\n")
            seconds = command_seconds(path)
            parts = stages(path, CLOCKS[args.clock])
            print(f"| {mb:g} | {size:,} | {lines:,} | {seconds:.2f} | {parts['parse']:.2f} | {parts['checks']:.2f} "
                  f"| {parts['numbers']:.2f} | {seconds / (size / 1e6):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
