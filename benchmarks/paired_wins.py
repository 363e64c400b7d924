"""Paired comparison of two BLUE policies on the same test episodes (issue 13).

``guardian evaluate ... --episodes-csv FILE`` writes one row per test episode; this reads two
or more such files of the same seeds and compares the first (``A``, e.g. the learned BLUE)
with each other one (``B``, e.g. random or greedy), episode by episode:

* wins: McNemar's exact test (the binomial test on the discordant episodes, won by one
  policy only); ``p`` two-sided, ``p(A<B)`` one-sided (A wins less often);
* city protection: the mean paired difference A - B with its 95 % t-interval and the paired
  t-test's two-sided ``p``.

Pairing removes the seed's share of the variance (the layout and RED's play), so it can
separate policies whose two unpaired intervals overlap, and it says whether "not below B"
holds when a separation is out of reach.

    python benchmarks/paired_wins.py runs/eval/learned.csv runs/eval/random.csv runs/eval/greedy.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

WIN, PROTECTION = "win_rate", "city_protection"


def read_episodes(path: Path) -> dict[int, dict[str, float]]:
    """Seed -> (win, protection) of a ``--episodes-csv`` file; ValueError on a bad file."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error):
        raise ValueError(f"{path} is not a guardian evaluate --episodes-csv file (not CSV text)") from None
    if not rows or not {"seed", WIN, PROTECTION} <= set(rows[0]):
        raise ValueError(f"{path} is not a guardian evaluate --episodes-csv file")
    out = {}
    try:
        for row in rows:
            out[int(row["seed"])] = {WIN: float(row[WIN]), PROTECTION: float(row[PROTECTION])}
    except (TypeError, ValueError):
        raise ValueError(f"{path}: a row without a number in seed, {WIN} or {PROTECTION}") from None
    return out


def compare(a: dict[int, dict[str, float]], b: dict[int, dict[str, float]]) -> dict[str, float]:
    from scipy import stats

    if set(a) != set(b):
        raise ValueError("the files hold different test episodes (evaluate both with the same "
                         "--episodes and --seed)")
    seeds = sorted(a)
    only_a = sum(1 for s in seeds if a[s][WIN] > b[s][WIN])
    only_b = sum(1 for s in seeds if b[s][WIN] > a[s][WIN])
    discordant = only_a + only_b
    p_two = stats.binomtest(only_a, discordant, 0.5).pvalue if discordant else 1.0
    p_less = stats.binomtest(only_a, discordant, 0.5, alternative="less").pvalue \
        if discordant else 1.0
    diff = [a[s][PROTECTION] - b[s][PROTECTION] for s in seeds]
    n = len(diff)
    mean = sum(diff) / n
    sd = math.sqrt(sum((d - mean) ** 2 for d in diff) / (n - 1)) if n > 1 else float("nan")
    half = stats.t.ppf(0.975, n - 1) * sd / math.sqrt(n) if n > 1 else float("nan")
    p_prot = float(stats.ttest_rel([a[s][PROTECTION] for s in seeds],
                                   [b[s][PROTECTION] for s in seeds]).pvalue) if n > 1 else 1.0
    return {"episodes": n, "wins_a": sum(a[s][WIN] for s in seeds),
            "wins_b": sum(b[s][WIN] for s in seeds), "only_a": only_a, "only_b": only_b,
            "mcnemar_p": float(p_two), "mcnemar_p_a_below": float(p_less),
            "protection_diff": mean, "protection_lo": mean - half, "protection_hi": mean + half,
            "protection_p": p_prot}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="the policy compared (e.g. the learned BLUE)")
    parser.add_argument("others", type=Path, nargs="+", help="the policies it is compared with")
    args = parser.parse_args(argv)
    try:
        a = read_episodes(args.a)
        results = [(path, compare(a, read_episodes(path))) for path in args.others]
    except ValueError as exc:
        print(f"paired_wins: {exc}", file=sys.stderr)
        return 2
    print(f"A = {args.a.name}")
    print("| B | episodes | wins A | wins B | won by A only | by B only | McNemar p | p(A<B) "
          "| protection A - B [95 %] | paired t p |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for path, r in results:
        print(f"| {path.name} | {r['episodes']} | {r['wins_a']:.0f} | {r['wins_b']:.0f} "
              f"| {r['only_a']} | {r['only_b']} | {r['mcnemar_p']:.3g} "
              f"| {r['mcnemar_p_a_below']:.3g} | {r['protection_diff']:+.4f} "
              f"[{r['protection_lo']:+.4f}, {r['protection_hi']:+.4f}] | {r['protection_p']:.3g} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
