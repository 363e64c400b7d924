"""Each benchmark's CI-size run: it must run end to end and print its table (no timed asserts)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("script, header", [
    ("fss_scaling.py", "| BLUE drones |"),
    ("session_step.py", "| BLUE | code | steps | mean ms | sd ms | p95 ms |"),
    ("table_5_2.py", "| BLUE drones | steps | seed Table 5.2 ms |"),
    ("norms_check_size.py", "| file MB | bytes |"),
    ("guardian_step.py", "| grid | BLUE |"),
    ("guardian_step.py --parts", "| code | BLUE | red what-ifs | world | rewards |"),
    ("norm_activity.py", "| rule set | RED | grid | BLUE |"),
    ("poss_highway.py", "|"),
    ("poss_highway.py --climb", "| cars | escorts | W-A-M level |"),
    ("dews_simulated.py", "| seed | 3 |"),
    ("dews_runtime.py", "| what | min ms | median ms | target ms |"),
    ("fuzz.py", "| reader | inputs tried | documented errors | clean answers | failures |"),
    ("train_throughput.py", "| grid | BLUE | RED |"),
    ("why_infeasible.py", "| case | items | state facts |"),
    ("studio_timings.py", "| in the page: action until shown | min s |"),  # chromium: as the browser tests
])
def test_benchmark_quick_run_prints_its_table(script, header, tmp_path):
    name, *options = script.split()
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / name), *options, "--quick"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert header in result.stdout


def test_guardian_step_parts_refuses_a_baseline_without_the_code(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "guardian_step.py"),
                             "--parts", "--baseline", str(tmp_path)], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2 and "no learning/env.py there" in result.stderr
