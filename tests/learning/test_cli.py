"""``guardian env run|render`` through :func:`learning.cli.register`."""

from __future__ import annotations

import argparse
import json

import pytest
from PIL import Image

from learning import cli


def _run(argv):
    parser = argparse.ArgumentParser(prog="guardian")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_env_run_json(capsys):
    rc = _run(["env", "run", "--steps", "20", "--blue", "4", "--ratio", "1:1", "--grid", "12",
               "--norms", "none", "--format", "json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"]["steps"] <= 20 and out["config"]["red"] == 4
    assert {"city_protection", "win", "blue_reward", "masked_out_actions"} <= set(out["metrics"])


def test_env_run_text_ratio(capsys):
    assert _run(["env", "run", "--steps", "5", "--blue", "4", "--ratio", "2:1", "--grid", "10",
                 "--norms", "none"]) == 0
    assert "4 BLUE vs 2 RED" in capsys.readouterr().out


def test_env_render_png_and_gif(tmp_path):
    png, gif = tmp_path / "a.png", tmp_path / "a.gif"
    base = ["--steps", "4", "--blue", "2", "--grid", "8", "--norms", "none"]
    assert _run(["env", "render", "--out", str(png), *base]) == 0
    assert _run(["env", "render", "--out", str(gif), *base]) == 0
    assert Image.open(png).size[0] > 0
    assert Image.open(gif).n_frames >= 2


def test_bad_input_exits_2(tmp_path, capsys):
    assert _run(["env", "run", "--norms", str(tmp_path / "missing.norms"), "--grid", "8",
                 "--blue", "2"]) == 2
    assert "not found" in capsys.readouterr().err
    assert _run(["env", "render", "--out", str(tmp_path / "x.bmp")]) == 2
    with pytest.raises(SystemExit):
        _run(["env", "run", "--grid", "abc"])
