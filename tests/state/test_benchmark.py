"""benchmarks/state_generate.py's CI-size run prints its table (no timed assertion)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_generation_benchmark_quick_run_prints_its_table(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "state_generate.py"), "--quick"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "| what | seconds | flights per second | target |" in result.stdout
