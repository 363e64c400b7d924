"""``guardian studio``'s command line: bad input is one line and exit 2, never a traceback."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest

from engine import cli


def test_a_missing_folder_is_exit_2(tmp_path: Path, capsys) -> None:
    assert cli.main(["studio", str(tmp_path / "nowhere")]) == 2
    assert "no such folder or file" in capsys.readouterr().err


def test_a_port_in_use_is_exit_2(studio_folder: Path, capsys) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        assert cli.main(["studio", str(studio_folder), "--port", str(port)]) == 2
    assert f"cannot serve on 127.0.0.1:{port}" in capsys.readouterr().err


@pytest.mark.parametrize("port", ["0", "65536", "http"])
def test_a_bad_port_is_a_usage_error(port: str) -> None:
    with pytest.raises(SystemExit) as exited:
        cli.main(["studio", "--port", port])
    assert exited.value.code == 2


def test_without_the_studio_extra_it_names_the_extra(studio_folder: Path, monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "uvicorn", None)  # `import uvicorn` raises ModuleNotFoundError
    assert cli.main(["studio", str(studio_folder)]) == 2
    assert "pip install 'guardian[studio]'" in capsys.readouterr().err


def test_help_lists_the_studio() -> None:
    from engine.plugins import discover

    assert discover()["studio"].extra == "studio"


def test_env_run_saves_a_state_the_map_draws(tmp_path: Path, capsys) -> None:
    import learning.studio_view as guardian_map
    from engine.facts import read_facts, state_to_text

    saved = tmp_path / "episode.lp"
    norms = str(Path(__file__).resolve().parents[2] / "norms" / "guardian.norms")
    assert cli.main(["env", "run", "--grid", "6", "--blue", "2", "--red", "2", "--steps", "1", "--norms", norms,
                     "--save-state", str(saved)]) == 0
    facts = read_facts(state_to_text(saved))
    assert guardian_map.applies(facts)
    scene = guardian_map.scene(None, None, facts)
    assert (scene["rows"], scene["cols"]) == (6, 6) and all(c["value"] is not None for c in scene["cells"])
    assert sorted(m["kind"] for m in scene["markers"] if m["kind"] != "cctv") == ["blue", "blue", "red", "red"]


@pytest.mark.parametrize("target, says", [("episode.txt", "expected a .lp file"),
                                          ("nowhere/episode.lp", "does not exist")])
def test_env_run_refuses_a_bad_save_state_path(tmp_path: Path, capsys, target: str, says: str) -> None:
    with pytest.raises(SystemExit) as exited:
        cli.main(["env", "run", "--save-state", str(tmp_path / target)])
    assert exited.value.code == 2 and says in capsys.readouterr().err


def test_env_run_says_when_the_save_state_file_cannot_be_written(tmp_path: Path, capsys) -> None:
    too_long = tmp_path / ("s" * 300 + ".lp")  # past the file system's name length
    code = cli.main(["env", "run", "--grid", "6", "--blue", "1", "--steps", "2", "--save-state", str(too_long)])
    err = capsys.readouterr().err
    assert code == 2 and "cannot write" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing half-written
