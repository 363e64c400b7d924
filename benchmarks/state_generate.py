"""STATE generation throughput on CPU: flights per second for sampling the planar projections
alone, then with reconstruction (M^T choosing among the random-walk candidates) and altitude
profiling, then with the longest-BFS ordering instead, side by side in one run. The issue's
target: >= 100 flights per second, reconstruction included.

    python benchmarks/state_generate.py --model runs/state-default   # a trained run, 500 flights
    python benchmarks/state_generate.py --quick                      # CI size: untrained test-preset nets, 10 flights

Times are the best of ``--repeat`` runs (other jobs on a shared machine only ever add time), as
wall seconds and as this process's CPU seconds (``time.process_time``, one torch thread: what
the work costs when the machine is shared).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402

from dews.city import builtin_city  # noqa: E402
from state.generate import generate  # noqa: E402
from state.geo import city_region, region_tensor  # noqa: E402
from state.model import preset  # noqa: E402
from state.train import build, load_trained, train  # noqa: E402


def _best(fn, repeat: int) -> tuple[float, float]:
    """The least wall and the least CPU seconds of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, help="a run folder of guardian state train (default: train the test preset; "
                    "--quick: its untrained networks, which cost the same per flight)")
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    n, repeat = (10, 1) if args.quick else (args.n, args.repeat)
    if args.model is None and args.quick:
        trained = build(preset("test"))
    elif args.model is None:
        trained = train(preset("test"), Path(tempfile.mkdtemp(prefix="state-bench-")))
    else:
        trained = load_trained(args.model)
    city = builtin_city()
    region = city_region(city)
    f1 = torch.as_tensor(region_tensor(city, region))[None]   # one map for all: embedded once, as generate does
    theta = torch.ones(n)
    generate(trained, city, region, 1, 2)   # the altitude fit and torch's first calls, once, untimed
    rows = [("sampling G only", _best(lambda: trained.sample(f1, theta, torch.Generator().manual_seed(0)), repeat)),
            ("+ reconstruction (M^T picks) + altitudes", _best(lambda: generate(trained, city, region, 1, n), repeat)),
            ("+ reconstruction (longest BFS) + altitudes",
             _best(lambda: generate(trained, city, region, 1, n, longest=True), repeat))]
    print(f"preset {trained.cfg.preset}, {n} threatening flights over {city.name}, best of {repeat}")
    print("| what | seconds | flights per second | CPU seconds | flights per CPU second | target |")
    print("|---|---|---|---|---|---|")
    for what, (wall, cpu) in rows:
        print(f"| {what} | {wall:.3f} | {n / wall:.0f} | {cpu:.3f} | {n / cpu:.0f} | "
              f"{'>= 100' if 'reconstruction' in what else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
