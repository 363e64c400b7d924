"""The pre-registered selection rule of ``benchmarks/dews_fusion_rules.py`` (issue 17), run on
saved levels through ``--choose``: it decides whether a fusion becomes the default, so it is
checked here on made-up gaps (no model is fitted; the full run is the benchmark's)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "dews_fusion_rules.py"
LEVELS = ("LTP", "MTP", "HTP")
CANDIDATES = ("sum", "logit", "rank", "equal sum", "equal logit", "equal rank", "stack", "sum +score",
              "logit +score", "rank +score", "equal rank +score", "stack +score", "select", "select +score")


def _save(folder: Path, gaps_of) -> None:
    """One file per level; ``gaps_of(level, name)`` is (PR-AUC - best single, F1 - today's, PR-AUC)."""
    for level in LEVELS:
        gaps = {name: gaps_of(level, name) for name in CANDIDATES}
        (folder / f"{level}.json").write_text(json.dumps({"row": {"rows": 100}, "gaps": gaps}))


def _choose(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), "--choose", str(folder)], capture_output=True, text=True,
                          timeout=300, check=False)


def _short(level, name):
    return (-0.1, 0.0, 0.5)


@pytest.mark.parametrize("select_gaps, plus_gaps, chosen", [
    ((0.0, 0.0, 0.700), (0.01, 0.02, 0.704), "select"),  # both qualify, within the tie: the first listed
    ((0.0, 0.0, 0.700), (0.01, 0.02, 0.710), "select +score"),  # a clear win of the second
    ((0.0, -0.001, 0.80), (0.0, 0.0, 0.70), "select +score"),  # an F1 below today's disqualifies
    ((-0.001, 0.0, 0.80), (-0.2, 0.1, 0.90), "sum"),  # a PR-AUC below the best single member's: sum stays
])
def test_round_4_rule(tmp_path, select_gaps, plus_gaps, chosen):
    def gaps_of(level, name):
        if name == "select":
            return select_gaps if level == "MTP" else (0.05, 0.05, select_gaps[2])  # MTP decides
        if name == "select +score":
            return plus_gaps
        return _short(level, name)

    _save(tmp_path, gaps_of)
    result = _choose(tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"round 4 rule chosen: {chosen}\n" in result.stdout
    assert "round 3 rule chosen: sum\n" in result.stdout


def test_a_missing_or_foreign_level_file_exits_2(tmp_path):
    _save(tmp_path, _short)
    (tmp_path / "HTP.json").unlink()
    result = _choose(tmp_path)
    assert result.returncode == 2 and "HTP.json is missing" in result.stderr and "Traceback" not in result.stderr
    (tmp_path / "HTP.json").write_text('{"row": {}}')
    result = _choose(tmp_path)
    assert result.returncode == 2 and "not a level saved by this script" in result.stderr
    assert "Traceback" not in result.stderr
