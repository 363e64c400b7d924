"""``guardian evaluate --episodes-csv`` and ``benchmarks/paired_wins.py``: one row per test
episode that agrees with the report's means, and McNemar's exact test checked against the
binomial sum written out by hand."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import pytest

from engine.cli import main

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
try:
    import paired_wins
finally:
    sys.path.remove(str(ROOT / "benchmarks"))

ENV = ["--grid", "6", "--blue", "2", "--max-steps", "8", "--norms",
       str(ROOT / "norms" / "guardian.norms")]


def test_episodes_csv_rows_agree_with_the_report(tmp_path, capsys):
    out = tmp_path / "random.csv"
    assert main(["evaluate", "--policy", "random", *ENV, "--episodes", "4", "--seed", "3",
                 "--format", "json", "--episodes-csv", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    rows = list(csv.DictReader(open(out, newline="")))
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4]
    assert [int(r["seed"]) for r in rows] == [3 * 1_000_003 + k for k in range(1, 5)]
    for name in ("city_protection", "win_rate", "reward"):
        mean = sum(float(r[name]) for r in rows) / 4
        assert mean == pytest.approx(report["metrics"][name]["mean"], rel=1e-12)


def test_episodes_csv_in_a_missing_folder_exits_2(tmp_path, capsys):
    assert main(["evaluate", "--policy", "random", *ENV, "--episodes", "1",
                 "--episodes-csv", str(tmp_path / "no" / "x.csv")]) == 2
    assert "--episodes-csv" in capsys.readouterr().err


def _write(path: Path, wins: list[int], protection: list[float]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["episode", "seed", "city_protection", "win_rate"])
        for k, (win, p) in enumerate(zip(wins, protection), start=1):
            w.writerow([k, 1000 + k, p, float(win)])
    return path


def _exact_two_sided(only_a: int, only_b: int) -> float:
    n, k = only_a + only_b, min(only_a, only_b)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def test_mcnemar_counts_only_the_discordant_episodes(tmp_path, capsys):
    # 20 episodes: both win 5, A only 2, B only 9, neither 4
    wins_a = [1] * 5 + [1] * 2 + [0] * 9 + [0] * 4
    wins_b = [1] * 5 + [0] * 2 + [1] * 9 + [0] * 4
    prot_b = [0.3 + 0.01 * k for k in range(20)]
    prot_a = [p + 0.02 + (0.005 if k % 2 else -0.005) for k, p in enumerate(prot_b)]
    a = paired_wins.read_episodes(_write(tmp_path / "a.csv", wins_a, prot_a))
    b = paired_wins.read_episodes(_write(tmp_path / "b.csv", wins_b, prot_b))
    r = paired_wins.compare(a, b)
    assert (r["only_a"], r["only_b"], r["wins_a"], r["wins_b"]) == (2, 9, 7, 14)
    assert r["mcnemar_p"] == pytest.approx(_exact_two_sided(2, 9), rel=1e-9)
    assert r["mcnemar_p_a_below"] == pytest.approx(
        sum(math.comb(11, i) for i in range(3)) / 2 ** 11, rel=1e-9)
    assert r["protection_diff"] == pytest.approx(0.02)
    assert paired_wins.main([str(tmp_path / "a.csv"), str(tmp_path / "b.csv")]) == 0
    assert "| b.csv | 20 | 7 | 14 | 2 | 9 |" in capsys.readouterr().out


def test_bad_files_exit_2(tmp_path, capsys):
    a = _write(tmp_path / "a.csv", [1, 0], [0.1, 0.2])
    short = _write(tmp_path / "short.csv", [1], [0.1])
    (tmp_path / "junk.csv").write_text("x,y\n1,2\n")
    for other, message in ((short, "different test episodes"), (tmp_path / "junk.csv",
                           "not a guardian evaluate"), (tmp_path / "none.csv", "cannot read")):
        assert paired_wins.main([str(a), str(other)]) == 2
        assert message in capsys.readouterr().err


def test_why_lost_quick_prints_its_table(tmp_path):
    import subprocess

    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "why_lost.py"), "--quick"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "| random | " in result.stdout and "| greedy | " in result.stdout
