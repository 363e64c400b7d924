"""A studio workspace: a copy of the repository's rule sets and states in a temporary folder
(saving must not touch norms/), with a file outside it that no request may reach."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

NORMS = Path(__file__).resolve().parents[2] / "norms"
OUTSIDE_TEXT = "norm secret: forbid a(x).\naction a(x).\n"
# Two objectives that pull apart: the Pareto front has a point per task, so a scatter shows two.
TASKS_NORMS = """# Two objectives that pull apart: the Pareto front has a point per task.
action work(A, T) for agent(A), task(T).
norm may_work "Any task may be worked": permit work(A, T) when agent(A), task(T).
constraint one_task "One task at a time": never do work(A, T1), do work(A, T2), T1 != T2.
objective money "Paid tasks done": maximize count { done work(A, T), paid(T) }.
objective fun "Fun tasks done": maximize count { done work(A, T), fun(T) }.
"""
TASKS_STATE = "agent(a). task(t1). task(t2). paid(t1). fun(t2).\n"
MAP_STATE = "scenarios/figure_5_1_map.lp"  # Figure 5.1 with its CCTV placed, as --save-state writes it


@pytest.fixture
def studio_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "rules"
    shutil.copytree(NORMS, folder, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    (tmp_path / "outside.norms").write_text(OUTSIDE_TEXT, encoding="utf-8")
    (folder / "tasks.norms").write_text(TASKS_NORMS, encoding="utf-8")
    (folder / "tasks.lp").write_text(TASKS_STATE, encoding="utf-8")
    figure = (folder / "scenarios" / "figure_5_1.lp").read_text(encoding="utf-8")
    (folder / MAP_STATE).write_text(figure + "cctv_position(c1,4,4).\n", encoding="utf-8")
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
