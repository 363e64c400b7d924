"""STATE generation throughput on CPU: flights per second for sampling the planar projections
alone, then with reconstruction (M^T choosing among the random-walk candidates) and altitude
profiling, then with the longest-BFS ordering instead, side by side in one run. The issue's
target: >= 100 flights per second, reconstruction included.

    python benchmarks/state_generate.py --model runs/state-default   # a trained run, 500 flights
    python benchmarks/state_generate.py --quick                      # CI size: untrained test-preset nets, 10 flights

Times are the best of ``--repeat`` runs (other jobs on a shared machine only ever add time).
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


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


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
    f = torch.as_tensor(region_tensor(city, region))[None].expand(n, -1, -1, -1)
    theta = torch.ones(n)
    rows = [("sampling G only", _best(lambda: trained.sample(f, theta, torch.Generator().manual_seed(0)), repeat)),
            ("+ reconstruction (M^T picks) + altitudes", _best(lambda: generate(trained, city, region, 1, n), repeat)),
            ("+ reconstruction (longest BFS) + altitudes",
             _best(lambda: generate(trained, city, region, 1, n, longest=True), repeat))]
    print(f"preset {trained.cfg.preset}, {n} threatening flights over {city.name}, best of {repeat}")
    print("| what | seconds | flights per second | target |")
    print("|---|---|---|---|")
    for what, sec in rows:
        print(f"| {what} | {sec:.3f} | {n / sec:.0f} | {'>= 100' if 'reconstruction' in what else ''} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
