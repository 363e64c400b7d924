"""``guardian evaluate``: intervals, the JSON shape of issue 13, baselines, and an audit that
re-checks every executed BLUE action on the engine's clingo path."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import learning
from engine.cli import main
from learning.evaluate import Auditor, interval
from learning.policies import Decision

ROOT = Path(__file__).resolve().parents[2]
NORMS = str(ROOT / "norms" / "guardian.norms")
ENV = ["--grid", "6", "--blue", "2", "--max-steps", "8", "--norms", NORMS]


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_interval_t_and_wilson():
    t = interval([1.0, 2.0, 3.0])
    assert t["mean"] == 2.0 and t["hi"] - 2.0 == pytest.approx(4.302653 / np.sqrt(3), rel=1e-5)
    w = interval([0.0, 0.0, 0.0], rate=True)
    assert w["lo"] == 0.0 and w["hi"] == pytest.approx(0.5615, abs=1e-4)
    assert interval([5.0]) == {"mean": 5.0, "lo": None, "hi": None, "n": 1}


def test_trained_run_json_with_audit(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *ENV, "--algo", "qmix", "--episodes", "3", "--batch-size", "2",
                 "--hidden", "8", "--no-progress", "--out", str(run)]) == 0
    capsys.readouterr()
    report = _json(capsys, ["evaluate", str(run), "--episodes", "3", "--seed", "7", "--audit",
                            "--format", "json"])
    assert report["episodes"] == 3
    for name in ("city_protection", "win_rate", "reward", "norm_violations"):
        assert set(report["metrics"][name]) == {"mean", "lo", "hi", "n"}
    assert report["audit"]["audited_actions"] > 0
    assert report["audit"]["violations"] == 0 and report["audit"]["mask_disagreements"] == 0
    assert report["metrics"]["norm_violations"]["mean"] == 0.0


@pytest.mark.parametrize("policy", ["random", "greedy"])
def test_baselines(policy, capsys):
    report = _json(capsys, ["evaluate", "--policy", policy, *ENV, "--episodes", "2", "--audit",
                            "--format", "json"])
    assert report["audit"]["violations"] == 0
    assert 0.0 <= report["metrics"]["city_protection"]["mean"] <= 1.0
    assert main(["evaluate", "--policy", policy, *ENV[:-2], "--norms", "none",
                 "--episodes", "1"]) == 0
    assert "| city_protection |" in capsys.readouterr().out


def test_audit_counts_an_action_the_engine_forbids():
    env = learning.parallel_env(grid=6, blue=2, red=2, seed=0, norms=NORMS)
    auditor = Auditor(env)
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        masks = {a: obs[a]["action_mask"].astype(bool) for a in env.agents if a.startswith("b")}
        bad = {a: int(np.flatnonzero(~m)[0]) for a, m in masks.items() if (~m).any()}
        if bad:
            break
    agent, index = next(iter(bad.items()))
    auditor(env, Decision({agent: index}, {agent: masks[agent]}))
    assert auditor.violations == 1 and auditor.disagreements == 0


@pytest.mark.parametrize("argv, message", [
    (["evaluate"], "give a run folder"),
    (["evaluate", "--policy", "learned"], "needs a run folder"),
    (["evaluate", "--policy", "random", "--norms", "none", "--audit"], "--audit needs"),
    (["evaluate", "--policy", "random", "--episodes", "0"], "at least 1"),
    (["evaluate", "--policy", "random", "--episodes", str(2**70)], "at most 2147483647"),
    (["evaluate", "--policy", "random", "--seed", "-5"], "--seed must be 0 .."),
    (["evaluate", "/nonexistent/run"], "not a guardian train run"),
])
def test_bad_input_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.strip().count("\n") == 0


def test_corrupt_checkpoint_exits_2(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *ENV, "--algo", "iql", "--episodes", "2", "--batch-size", "2",
                 "--hidden", "8", "--no-progress", "--out", str(run)]) == 0
    shutil.rmtree(run / "replay")  # the weights are all evaluation needs
    assert main(["evaluate", str(run), "--episodes", "1", "--format", "json"]) == 0
    ckpt = run / "checkpoint.pt"
    ckpt.write_bytes(ckpt.read_bytes()[:1000])
    assert main(["evaluate", str(run), "--episodes", "1"]) == 2
    assert "unreadable" in capsys.readouterr().err
