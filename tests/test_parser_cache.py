"""The parser's tables are cached between runs only in a folder that this user alone can write
to (Lark reads the cache with pickle): never in a shared or group-writable folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from engine.language.parser import _private_cache_file

ROOT = Path(__file__).resolve().parents[1]


def test_the_cache_file_is_in_a_private_folder(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("GUARDIAN_NO_PARSER_CACHE", raising=False)
    got = Path(_private_cache_file())
    assert got.parent == tmp_path / "guardian"
    assert got.parent.stat().st_mode & 0o777 == 0o700


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX permissions")
def test_a_folder_others_can_write_to_is_refused(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("GUARDIAN_NO_PARSER_CACHE", raising=False)
    (tmp_path / "guardian").mkdir(mode=0o700)
    (tmp_path / "guardian").chmod(0o777)
    assert _private_cache_file() is None


def test_the_cache_can_be_switched_off(monkeypatch) -> None:
    monkeypatch.setenv("GUARDIAN_NO_PARSER_CACHE", "1")
    assert _private_cache_file() is None


def test_a_damaged_cache_file_is_rebuilt(tmp_path) -> None:
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("GUARDIAN_NO_PARSER_CACHE", None)
    code = "import engine; print(engine.load('action a(x).').counts()['actions'])"
    for damage in (None, b"not a cache", b""):
        if damage is not None:
            for f in (tmp_path / "guardian").iterdir():
                f.write_bytes(damage)
        out = subprocess.run([sys.executable, "-P", "-c", code], cwd=ROOT, env=env, capture_output=True,
                             text=True, timeout=120, check=True)
        assert out.stdout.strip() == "1", out.stderr
    assert list((tmp_path / "guardian").iterdir())  # the tables were written
