"""``engine.load(..., only=[names])``: norm subsets selected on the syntax tree."""

from __future__ import annotations

from pathlib import Path

import pytest

import engine

RULES = ('action a(x).\naction b(x).\naction c(x).\n'
         'norm n1: forbid a(x).\n'
         'norm\n    n2 "its name on the next line":\n    forbid b(x).\n'
         '# norm n3: forbid c(x).  (a comment, not a norm)\n'
         'norm n3 "a dot. inside the title": forbid c(x).\n')


def _forbidden(program: engine.Program) -> list[str]:
    return sorted(s for s in program.solve(mode="lss")["x"].lss if s.startswith("F "))


def test_only_keeps_the_named_norms_and_every_other_item() -> None:
    program = engine.load(RULES, only=["n2"])
    assert [n.name for n in program.norms()] == ["n2"]
    assert _forbidden(program) == ["F b(x)"]
    assert program.counts()["actions"] == 3


def test_a_norm_whose_name_is_on_the_next_line_is_selected_and_left_out_alike() -> None:
    assert _forbidden(engine.load(RULES, only=["n1", "n3"])) == ["F a(x)", "F c(x)"]
    assert _forbidden(engine.load(RULES, only=["n2", "n3"])) == ["F b(x)", "F c(x)"]


def test_only_with_no_names_leaves_no_norm() -> None:
    assert engine.load(RULES, only=[]).norms() == []


@pytest.mark.parametrize("only", [["n9"], ["n1", "nope"]])
def test_an_unknown_name_is_an_error_listing_the_norms(only) -> None:
    with pytest.raises(engine.RequestError, match=r"no norm named .*; the norms are n1, n2, n3"):
        engine.load(RULES, only=only)


def test_a_string_is_not_a_list_of_names() -> None:
    with pytest.raises(engine.RequestError, match="list of norm names"):
        engine.load(RULES, only="n1")


def test_norms_from_an_include_are_selected_too(tmp_path: Path) -> None:
    (tmp_path / "more.norms").write_text("norm m1: forbid b(x).\n")
    main = tmp_path / "main.norms"
    main.write_text('include "more.norms".\naction a(x).\naction b(x).\nnorm n1: forbid a(x).\n')
    assert _forbidden(engine.load(main, only=["m1"])) == ["F b(x)"]
    assert _forbidden(engine.load(str(main), only=["n1"])) == ["F a(x)"]
