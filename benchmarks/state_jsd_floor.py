"""How low can Table 3.2's JSD-TL and JSD-AV go on these data? Real flights against real flights:
two samples of the same class drawn from the *same* (empirical) distribution, at the sizes the
table compares (the hold-out has 10 threatening and 50 safe flights) and at larger ones, on the
table's fixed bins (``state.metrics.LENGTH_BINS``, ``ASSET_BINS``). Their JSD is the floor that a
generator drawing from the real distribution itself would reach; the seed's targets (<= 0.01)
are read against it in docs/state.md.

    python benchmarks/state_jsd_floor.py            # 2000 draws per row
    python benchmarks/state_jsd_floor.py --quick    # CI size: 50 draws

Rows: ``disjoint``: two disjoint samples of n flights of the class out of all its labelled
flights; ``hold-out vs train``: the real hold-out flights of the class against n training flights
of the class drawn with replacement (a perfect copy of the training distribution, scored as the
table scores a method); ``resampled``: two samples of n drawn with replacement from all the
class's labelled flights (sizes beyond the data, to see where 0.01 becomes reachable).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from state import metrics  # noqa: E402
from state.geo import asset_map  # noqa: E402
from state.model import preset  # noqa: E402
from state.train import load_context  # noqa: E402

TARGET = 0.01  # the seed's Table 3.2 JSD values for STATE are at most this


def per_flight_histograms(ctx) -> dict[str, np.ndarray]:
    """Each flight's contribution to a set's histogram: its length bin (one count) for JSD-TL,
    its waypoints per asset-value bin (on its region's assets) for JSD-AV; a set's histogram is
    the sum over its flights, as ``metrics.jsd_tl`` / ``jsd_av`` build it."""
    lengths = metrics.trajectory_lengths(ctx.shapes.images)
    tl = np.stack([np.histogram([v], metrics.LENGTH_BINS)[0] for v in lengths])
    av = np.stack([metrics.asset_visits(img, asset_map(ctx.tensors[r]))
                   for img, r in zip(ctx.shapes.images, ctx.flight_region)])
    return {"JSD-TL": tl, "JSD-AV": av}


def _summary(values: np.ndarray) -> str:
    lo, med, hi = np.quantile(values, [0.05, 0.5, 0.95])
    return f"{med:.4f} | [{lo:.4f}, {hi:.4f}] | {np.mean(values <= TARGET):.3f}"


def rows(ctx, draws: int, seed: int) -> list[str]:
    hists = per_flight_histograms(ctx)
    labels, train, test = ctx.shapes.label, ctx.shapes.train, ctx.shapes.test
    out = []
    for c, cname in ((1, "threatening"), (0, "safe")):
        labelled = np.concatenate([train, test])
        pool = labelled[labels[labelled] == c]
        train_c, test_c = train[labels[train] == c], test[labels[test] == c]
        n_test = len(test_c)
        for metric, H in hists.items():
            def div(a, b, H=H):
                return metrics.jsd(H[a].sum(axis=0), H[b].sum(axis=0))

            cases = [(f"disjoint, {n_test} vs {n_test}", pool, n_test, n_test, False)]
            if 2 * 50 <= len(pool) and n_test != 50:
                cases.append(("disjoint, 50 vs 50", pool, 50, 50, False))
            for label, p, na, nb, rep in cases:
                v = metrics.same_distribution_jsd(p, na, nb, div, draws=draws, seed=seed, replace=rep)
                out.append(f"| {cname} | {metric} | {label} of {len(p)} | {_summary(v)} |")
            fixed = metrics.same_distribution_jsd(train_c, n_test, 1, lambda a, b, H=H: metrics.jsd(
                H[test_c].sum(axis=0), H[a].sum(axis=0)), draws=draws, seed=seed, replace=True)
            out.append(f"| {cname} | {metric} | hold-out ({n_test}) vs {n_test} of {len(train_c)} training | "
                       f"{_summary(fixed)} |")
            for n in (200, 1000):
                v = metrics.same_distribution_jsd(pool, n, n, div, draws=max(10, draws // 10), seed=seed, replace=True)
                out.append(f"| {cname} | {metric} | resampled, {n} vs {n} of {len(pool)} | {_summary(v)} |")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="CI size: 50 draws")
    args = ap.parse_args(argv)
    if not 1 <= args.draws <= 1_000_000:
        ap.error("--draws must be in 1..1000000")
    draws = 50 if args.quick else args.draws
    ctx = load_context(preset("test", seed=args.seed))
    print(f"real vs real on Table 3.2's bins; {draws} draws per row (200/1000 rows: a tenth); seed {args.seed}")
    print(f"| class | metric | samples | median JSD | [5 %, 95 %] | share <= {TARGET} |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows(ctx, draws, args.seed)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
