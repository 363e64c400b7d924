"""``guardian train``: one CSV row per episode, atomic checkpoints, resume after SIGKILL with
no lost or repeated row, the same CSV for the same seed, bad input -> exit 2 with nothing lost."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine.cli import main
from learning.train import CHECKPOINT, COLUMNS, CSV_NAME, REPLAY_DIR, TIMING_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
NORMS = str(ROOT / "norms" / "guardian.norms")
TINY = ["--grid", "6", "--blue", "2", "--max-steps", "8", "--batch-size", "2",
        "--target-update", "3", "--hidden", "8", "--norms", NORMS, "--no-progress"]


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / CSV_NAME, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _guardian(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "engine", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_rows_columns_and_same_seed_same_csv(tmp_path):
    for name in ("a", "b"):
        assert main(["train", *TINY, "--algo", "qmix", "--episodes", "5", "--seed", "4",
                     "--checkpoint-every", "2", "--out", str(tmp_path / name)]) == 0
    rows = _rows(tmp_path / "a")
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5]
    assert list(csv.DictReader(open(tmp_path / "a" / CSV_NAME)).fieldnames) == COLUMNS
    assert rows == _rows(tmp_path / "b")
    assert rows[-1]["loss"] != "" and (tmp_path / "a" / CHECKPOINT).exists()
    assert all(r["norm_violations"] == "0" for r in rows)
    assert (tmp_path / "a" / "config.toml").read_text().count("algo = \"qmix\"") == 1


def test_config_file_and_another_seed(tmp_path):
    cfg = tmp_path / "run.toml"
    cfg.write_text('algo = "iql"\nepisodes = 3\nseed = 5\nshared = false\ntd_lambda = 0.6\n')
    assert main(["train", "--config", str(cfg), *TINY, "--out", str(tmp_path / "c")]) == 0
    saved = (tmp_path / "c" / "config.toml").read_text()
    assert 'algo = "iql"' in saved and "shared = false" in saved and "td_lambda = 0.6" in saved
    assert len(_rows(tmp_path / "c")) == 3


def test_resume_after_sigkill_gives_the_uninterrupted_csv(tmp_path):
    common = [*TINY, "--algo", "qmix", "--episodes", "30", "--seed", "1",
              "--checkpoint-every", "4"]
    whole = _guardian("train", *common, "--out", str(tmp_path / "whole"))
    killed_run = tmp_path / "killed"
    victim = _guardian("train", *common, "--out", str(killed_run))
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and victim.poll() is None:
        if (killed_run / CSV_NAME).exists() and \
                (killed_run / CSV_NAME).read_text().count("\n") >= 9:
            break
        time.sleep(0.02)
    os.kill(victim.pid, signal.SIGKILL)
    assert victim.wait() == -signal.SIGKILL  # killed mid-run, not finished
    assert whole.wait() == 0, whole.stderr.read()[-1500:]
    resumed = _guardian("train", "--resume", str(killed_run), "--no-progress")
    assert resumed.wait() == 0, resumed.stderr.read()[-1500:]
    assert _rows(killed_run) == _rows(tmp_path / "whole")
    assert [int(r["episode"]) for r in _rows(killed_run)] == list(range(1, 31))


def _files(run: Path) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in run.rglob("*") if p.is_file()}


def _finished_run(tmp_path, name="r", seed="2"):
    run = tmp_path / name
    assert main(["train", *TINY, "--algo", "iql", "--episodes", "4", "--seed", seed,
                 "--checkpoint-every", "2", "--out", str(run)]) == 0
    return run


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupt_checkpoint_exits_2_and_changes_nothing(tmp_path, damage, capsys):
    run = _finished_run(tmp_path)
    ckpt = run / CHECKPOINT
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a checkpoint")
    before = _files(run)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unreadable" in err
    assert _files(run) == before


def test_checkpoint_holds_no_buffer_and_old_shards_are_pruned(tmp_path):
    sizes = []
    for name, episodes in (("short", "4"), ("long", "12")):
        run = tmp_path / name
        assert main(["train", *TINY, "--algo", "qmix", "--episodes", episodes,
                     "--buffer-size", "3", "--checkpoint-every", "2", "--out", str(run)]) == 0
        sizes.append((run / CHECKPOINT).stat().st_size)
    assert abs(sizes[0] - sizes[1]) < 2000  # the checkpoint does not grow with the episodes
    kept = sorted(p.name for p in (tmp_path / "long" / REPLAY_DIR).iterdir())
    assert kept == ["ep0000010.npz", "ep0000011.npz", "ep0000012.npz"]


@pytest.mark.parametrize("damage", ["missing", "truncated"])
def test_damaged_replay_shard_exits_2_and_changes_nothing(tmp_path, damage, capsys):
    run = _finished_run(tmp_path)
    shard = run / REPLAY_DIR / "ep0000004.npz"
    if damage == "missing":
        shard.unlink()
    else:
        shard.write_bytes(shard.read_bytes()[:200])
    before = _files(run)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "replay shard" in err and "unreadable" in err
    assert _files(run) == before


def test_windowed_updates_resume_like_an_uninterrupted_run(tmp_path, monkeypatch):
    """Resume from the checkpoint of episode 3 of a run that went on to 7 (its rows and shards
    past 3 are there, as after a kill): the CSV equals the uninterrupted run's."""
    import learning.train as train_module

    opts = [*TINY, "--algo", "iql", "--seed", "6", "--sample-window", "3", "--episodes", "7",
            "--updates-per-episode", "2", "--checkpoint-every", "3", "--reward-scale", "0.5"]
    real_save = train_module.save_checkpoint

    def save_and_keep(run, cfg, episode, *rest):
        real_save(run, cfg, episode, *rest)
        if episode == 3:
            (run / "episode3.pt").write_bytes((run / CHECKPOINT).read_bytes())

    monkeypatch.setattr(train_module, "save_checkpoint", save_and_keep)
    assert main(["train", *opts, "--out", str(tmp_path / "whole")]) == 0
    part = tmp_path / "whole"
    expected = _rows(part)
    os.replace(part / "episode3.pt", part / CHECKPOINT)
    assert main(["train", "--resume", str(part), "--no-progress"]) == 0
    assert _rows(part) == expected and expected[-1]["loss"] != ""


def test_checkpoint_of_another_format_exits_2(tmp_path, capsys):
    import torch

    run = _finished_run(tmp_path)
    torch.save({"format": 1, "buffer": {}}, run / CHECKPOINT)
    before = _files(run)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    assert "format 1" in capsys.readouterr().err
    assert _files(run) == before


def test_checkpoint_from_another_configuration_exits_2(tmp_path, capsys):
    a, b = _finished_run(tmp_path, "a", "2"), _finished_run(tmp_path, "b", "3")
    (b / CHECKPOINT).write_bytes((a / CHECKPOINT).read_bytes())
    before = (b / CSV_NAME).read_bytes()
    assert main(["train", "--resume", str(b), "--no-progress"]) == 2
    assert "another configuration" in capsys.readouterr().err
    assert (b / CSV_NAME).read_bytes() == before


@pytest.mark.parametrize("args, message", [
    (["--algo", "ppo"], "unknown algorithm"),
    (["--episodes", "0"], "episodes must be at least 1"),
    (["--norms", "missing.norms"], "cannot build the environment"),
    (["--episodes", str(2**70)], "episodes is out of range"),
    (["--seed", "-1"], "seed and epsilon_anneal_steps must be at least 0"),
    (["--hidden", "100000000"], "hidden must be at most 4096"),
    (["--lr", "nan"], "lr must be a finite number"),
])
def test_bad_options_exit_2(tmp_path, args, message, capsys):
    assert main(["train", *TINY, *args, "--out", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x" / CSV_NAME).exists()


def test_bad_config_file_and_existing_run_exit_2(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("episodes = 'ten'\n")
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "y")]) == 2
    cfg.write_text("warp_drive = 1\n")
    assert main(["train", "--config", str(cfg), "--out", str(tmp_path / "y")]) == 2
    run = _finished_run(tmp_path)
    before = (run / CSV_NAME).read_bytes()
    assert main(["train", *TINY, "--out", str(run)]) == 2
    assert (run / CSV_NAME).read_bytes() == before
    err = capsys.readouterr().err
    assert "must be int" in err and "unknown configuration keys" in err and "already holds" in err


def test_cuda_without_a_device_exits_2(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("a CUDA device is present")
    assert main(["train", *TINY, "--device", "cuda", "--out", str(tmp_path / "g")]) == 2
    assert "no CUDA device" in capsys.readouterr().err
