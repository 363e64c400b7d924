"""A studio workspace: a copy of the repository's rule sets and states in a temporary folder
(saving must not touch norms/), with a file outside it that no request may reach."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

NORMS = Path(__file__).resolve().parents[2] / "norms"
OUTSIDE_TEXT = "norm secret: forbid a(x).\naction a(x).\n"


@pytest.fixture
def studio_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "rules"
    shutil.copytree(NORMS, folder, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    (tmp_path / "outside.norms").write_text(OUTSIDE_TEXT, encoding="utf-8")
    return folder


BROKEN_NORM = "norm broken: forbid fire_at_drone(D, E) when blue(D),, red(E)."


@pytest.fixture
def outside_text() -> str:
    return OUTSIDE_TEXT


@pytest.fixture
def with_syntax_error():
    def broken(text: str, line: int) -> str:
        """``text`` with line ``line`` (1-based) replaced by a norm that does not parse."""
        lines = text.split("\n")
        lines[line - 1] = BROKEN_NORM
        return "\n".join(lines)
    return broken
