"""docs/tutorial.md is true: its files are written in a fresh folder, in document order, and
each `$ guardian ...` command is run there, its output and exit status compared with the page."""

import re
import shlex
from pathlib import Path

from engine.cli import main

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"
BLOCK = re.compile(r"^```(\w+)(?: file=(\S+))?\n(.*?)^```$", re.S | re.M)
TIMING = re.compile(r" in \d+\.\d+s ====")


def steps():
    """("file", name, text) and ("run", command line, expected output, expected exit) in order."""
    for kind, name, body in BLOCK.findall(TUTORIAL.read_text()):
        if name:
            yield "file", name, body
        elif kind == "console":
            for chunk in re.split(r"^(?=\$ )", body, flags=re.M):
                if chunk.strip():
                    command, _, output = chunk.partition("\n")
                    line, _, status = command[2:].partition("# exit ")
                    yield "run", line.strip(), output, int(status or 0)


def test_every_tutorial_command_does_what_the_page_says(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ran = 0
    for step in steps():
        if step[0] == "file":
            (tmp_path / step[1]).write_text(step[2])
            continue
        _, line, expected, status = step
        argv = shlex.split(line)
        assert argv[0] == "guardian", line
        code = main(argv[1:])
        out, err = capsys.readouterr()
        assert (code, TIMING.sub(" ====", out + err)) == (status, TIMING.sub(" ====", expected)), line
        ran += 1
    assert ran >= 10
