"""``guardian experiments grid``: the presets' trials, the seed's compliance cost, a sweep on the
process pool and the same sweep on a local Ray giving the same result files, resume after a
trial dies midway, and bad input -> exit 2."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from engine.cli import main
from learning import experiments as ex
from learning.train import CSV_NAME, TIMING_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
NORMS = str(ROOT / "norms" / "guardian.norms")
TEST_TRIALS = ex.trials_of(ex.PRESETS["test"])


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / CSV_NAME, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(fh)]


def _result(out: Path, trial: ex.Trial) -> dict:
    data = ex.read_result(out, trial)
    assert data is not None, trial.name
    return {k: data[k] for k in ("trial", "name", "evaluation")}


@pytest.fixture(scope="module")
def pool_grid(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pool")
    assert main(["experiments", "grid", "--preset", "test", "--out", str(out), "--workers", "2",
                 "--no-progress"]) == 0
    return out


def test_presets_hold_the_seeds_grid():
    paper = ex.trials_of(ex.PRESETS["paper"])
    assert len(paper) == 3 * 2 * 5 * 2 and len({t.name for t in paper}) == len(paper)
    assert {t.cell for t in paper} == {(b, g, r) for b in (16, 32, 64) for g in (64, 128)
                                       for r in ex.RATIOS}
    small = ex.trials_of(ex.PRESETS["small"])
    assert {(t.blue, t.grid) for t in small} == {(16, 64)} and len(small) == 10
    combos = ex.trials_of(ex.PRESETS["small"], combinations=True)
    # C.7: 12 subsets at 1:1, of which "all" and "none" are already grid trials
    assert len(combos) == 10 + 10
    assert {t.norms for t in combos if t.ratio == "1:1"} >= {"1,2", "7,8", "1,2,3,4,5,6"}
    assert ex.trials_of(ex.PRESETS["small"], episodes=7)[0].episodes == 7


def test_norm_subset_reaches_the_rule_file():
    trial = ex.Trial(2, 8, "1:1", "1,2", episodes=1, eval_episodes=1)
    cfg = trial.train_config(NORMS)
    assert (cfg.norms, cfg.norm_subset) == (NORMS, "1,2")
    assert ex.Trial(2, 8, "1:1", "none", 1, 1).train_config(NORMS).norms == "none"
    assert ex.Trial.from_dict(TEST_TRIALS[0].as_dict()) == TEST_TRIALS[0]


def test_compliance_cost_is_the_seeds_per_episode_mean():
    on, off = np.array([1.0, 2.0, 3.0, np.nan]), np.array([2.0, 0.0, 1.0, 1.0])
    # episode 2 (no-norms value 0) and 4 (missing) are left out: (0.5 + 3) / 2
    assert ex.compliance_cost(on, off) == (pytest.approx(1.75), 2)
    assert ex.compliance_cost(np.array([1.0, 0.0]), np.array([1.0, 1.0]), rate=True) == (0.5, 2)
    assert ex.compliance_cost(np.array([1.0]), np.array([0.0]), rate=True)[0] is None
    assert ex.compliance_cost(np.array([]), np.array([]))[0] is None


def test_rolling_band_is_the_windowed_nanmean_and_sd():
    rng = np.random.default_rng(3)
    values = rng.normal(size=40)
    values[rng.random(40) < 0.3] = np.nan
    values[:3] = np.nan
    mean, sd = ex.rolling_band(values, 5)
    for i in range(40):
        window = values[max(0, i - 4):i + 1]
        window = window[~np.isnan(window)]
        if len(window):
            assert mean[i] == pytest.approx(window.mean())
            assert sd[i] == pytest.approx(window.std(), abs=1e-7)
        else:
            assert np.isnan(mean[i]) and np.isnan(sd[i])


def test_pool_grid_writes_results_tables_and_figures(pool_grid):
    for trial in TEST_TRIALS:
        rows = _rows(pool_grid / "trials" / trial.name)
        assert [int(r["episode"]) for r in rows] == list(range(1, trial.episodes + 1))
        assert _result(pool_grid, trial)["evaluation"]["episodes"] == trial.eval_episodes
    with open(pool_grid / "table_5_1.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [r["metric"] for r in table] == list(ex.TABLES["5_1"])
    on, off = (ex.episode_series(pool_grid, t, "city_protection") for t in TEST_TRIALS)
    ok = off != 0
    assert float(table[0]["ours_train"]) == pytest.approx(np.mean(on[ok] / off[ok]))
    assert "city_protection" in (pool_grid / "table_5_1.md").read_text()
    assert "mean_q" in (pool_grid / "table_C_1.md").read_text()
    for name in (*ex.CURVES, "compliance_cost_heatmap.png"):
        assert (pool_grid / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_5_4_draws_every_norm_subset(pool_grid, tmp_path):
    """With --norm-combinations: one curve per C.7 subset (their CSVs stand in as copies)."""
    import matplotlib

    matplotlib.use("Agg")
    trials = ex.trials_of(ex.PRESETS["test"], combinations=True)
    assert len(trials) == 2 + 10
    source = (pool_grid / "trials" / TEST_TRIALS[0].name / CSV_NAME).read_text()
    for trial in trials:
        (tmp_path / "trials" / trial.name).mkdir(parents=True)
        (tmp_path / "trials" / trial.name / CSV_NAME).write_text(source)
    path = ex.figure_norm_combinations(tmp_path, trials)
    assert path == tmp_path / "figure_5_4.png" and path.read_bytes()[:4] == b"\x89PNG"
    assert ex.figure_norm_combinations(tmp_path, TEST_TRIALS) is None  # none without subsets


def test_report_only_runs_nothing(pool_grid, tmp_path, capsys):
    (pool_grid / "table_5_1.csv").unlink()
    assert main(["experiments", "grid", "--preset", "test", "--out", str(pool_grid),
                 "--report-only"]) == 0
    assert (pool_grid / "table_5_1.csv").exists()
    assert main(["experiments", "grid", "--preset", "test", "--out", str(tmp_path),
                 "--report-only"]) == 2
    assert "no finished trial" in capsys.readouterr().err


def test_a_workers_files_reach_a_driver_on_another_disk(pool_grid, tmp_path):
    trial = TEST_TRIALS[0]
    result = {**ex.read_result(pool_grid, trial),
              "episodes_csv": (pool_grid / "trials" / trial.name / CSV_NAME).read_text()}
    ex.keep_result(tmp_path, trial, result)
    assert _result(tmp_path, trial) == _result(pool_grid, trial)
    assert _rows(tmp_path / "trials" / trial.name) == _rows(pool_grid / "trials" / trial.name)


def test_finished_trials_are_skipped(pool_grid):
    class Refuse:
        def run(self, fn, jobs):
            assert not jobs, "a finished trial was run again"
            return iter(())

    results = ex.run_grid(TEST_TRIALS, pool_grid, Refuse(), NORMS, progress=False)
    assert [r["name"] for r in results] == [t.name for t in TEST_TRIALS]


def test_a_trial_killed_midway_resumes_to_the_uninterrupted_result(pool_grid, tmp_path,
                                                                   monkeypatch):
    import learning.policies

    trial = TEST_TRIALS[0]
    real, calls = learning.policies.play_episode, []

    def dies_in_episode_3(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt  # stands for SIGKILL: nothing after this point runs
        return real(*args, **kwargs)

    monkeypatch.setattr(learning.policies, "play_episode", dies_in_episode_3)
    with pytest.raises(KeyboardInterrupt):
        ex.run_trial(trial.as_dict(), str(tmp_path), NORMS)
    assert ex.read_result(tmp_path, trial) is None
    monkeypatch.setattr(learning.policies, "play_episode", real)
    result = ex.run_trial(trial.as_dict(), str(tmp_path), NORMS)
    assert result["resumed"]
    assert _rows(tmp_path / "trials" / trial.name) == _rows(pool_grid / "trials" / trial.name)
    assert _result(tmp_path, trial) == _result(pool_grid, trial)


def test_ray_sweep_gives_the_pool_results(pool_grid, tmp_path):
    if importlib.util.find_spec("ray") is None:
        if os.environ.get("CI"):
            pytest.fail("ray is in the test extra; CI must run the Ray sweep")
        pytest.skip("ray is not installed (pip install 'guardian[cluster]')")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        executor = ex.RayExecutor(None)  # uses the Ray initialised above
        ex.run_grid(TEST_TRIALS, tmp_path, executor, NORMS, progress=False)
    finally:
        ray.shutdown()
    for trial in TEST_TRIALS:
        assert _rows(tmp_path / "trials" / trial.name) == _rows(pool_grid / "trials" / trial.name)
        assert _result(tmp_path, trial) == _result(pool_grid, trial)


@pytest.mark.parametrize("extra, message", [
    (["--workers", "0"], "--workers must be at least 1"),
    (["--workers", str(2**40)], "--workers must be at most 1024"),
    (["--episodes", "0"], "--episodes must be at least 1"),
    (["--norms", "no/such.norms"], "not found"),
    (["--ray", "nonsense"], "--ray expects auto, HOST:PORT"),
    (["--ray", "127.0.0.1:1"], "cannot reach the Ray cluster"),
])
def test_bad_input_exits_2(tmp_path, capsys, extra, message):
    assert main(["experiments", "grid", "--preset", "test", "--out", str(tmp_path / "g"),
                 "--no-progress", *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "g").exists()  # refused before anything was written


def test_a_run_of_another_configuration_is_refused(tmp_path, capsys):
    for trial in TEST_TRIALS:  # both, so that no trial trains in full
        run = tmp_path / "trials" / trial.name
        run.mkdir(parents=True)
        (run / "config.toml").write_text('episodes = 99\nnorms = "none"\n')
    assert main(["experiments", "grid", "--preset", "test", "--out", str(tmp_path),
                 "--workers", "1", "--no-progress"]) == 2
    assert "another configuration" in capsys.readouterr().err
    assert (run / "config.toml").read_text() == 'episodes = 99\nnorms = "none"\n'  # untouched


def test_decision_time_benchmark_quick_prints_its_table(tmp_path):
    """Table 5.2's benchmark end to end at CI size, every mask path labelled (no timed assert)."""
    result = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "decision_time.py"),
                             "--quick", "--json", str(tmp_path / "rows.json")], cwd=tmp_path,
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "| grid | BLUE | mask path |" in result.stdout
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert [r["path"] for r in rows] == ["fast", "clingo", "none"]
    assert all(r["steps"] > 0 and r["mask_ms"][0] >= 0 and r["qmix_ms"][0] > 0 for r in rows)
