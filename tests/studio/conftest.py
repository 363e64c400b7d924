"""A studio workspace: a copy of the repository's rule sets and states in a temporary folder
(saving must not touch norms/), with a file outside it that no request may reach
(tests/studio/helpers.py makes it)."""

from __future__ import annotations

from pathlib import Path

import pytest
from studio.helpers import OUTSIDE_TEXT, prepare_folder


@pytest.fixture
def studio_folder(tmp_path: Path) -> Path:
    return prepare_folder(tmp_path)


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
