"""STATE's benchmarks' CI-size runs print their tables (no timed assertion)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("script, header", [
    ("state_generate.py", "| what | seconds | flights per second | CPU seconds | flights per CPU second | target |"),
    ("state_augment.py", "| + synthetic (train-folds, real-class, real) | 201 (28) |"),
    ("state_jsd_floor.py", "| threatening | JSD-TL | disjoint, 10 vs 10 of 35 |"),
    ("state_select_threat.py", "| candidate | fold 1 (46 -> 45) | fold 2 (91 -> 45) | fold 3 (136 -> 45) |"),
])
def test_benchmark_quick_run_prints_its_table(script, header, tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--quick"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert header in result.stdout


@pytest.mark.parametrize("args", [["--mix", "shuffled"], ["--context", ""], ["--n", "0"], ["--model", "no-such-run"]])
def test_state_augment_refuses_bad_arguments_with_exit_2(args, tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "state_augment.py"), *args], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 2 and "error:" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("out", ["no-such-folder/curves.json", "."])
def test_state_select_threat_refuses_an_out_path_it_cannot_write_before_training(out, tmp_path):
    # before, the curves' writer raised a traceback after minutes of fold training
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "state_select_threat.py"), "--quick",
                             "--out", out], cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 2 and "--out" in result.stderr and "Traceback" not in result.stderr
    assert "fold" not in result.stdout  # refused before any fold was trained
