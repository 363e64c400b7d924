"""`guardian norms fmt`: idempotent, comments kept, and the syntax tree unchanged (hypothesis
round-trips over random programs and arithmetic, and every shipped rule set)."""

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.cli import main
from engine.fmt import format_text
from engine.language.parser import parse_text
from strategies import cases, render_text

NORMS = Path(__file__).resolve().parents[1] / "norms"


def same_tree(text: str) -> str:
    formatted = format_text(text)
    assert parse_text(formatted) == parse_text(text)
    assert format_text(formatted) == formatted
    return formatted


@pytest.mark.parametrize("name", sorted(p.name for p in NORMS.glob("*.norms")))
def test_shipped_rule_sets_round_trip(name):
    text = (NORMS / name).read_text()
    formatted = same_tree(text)
    comments = [line.strip() for line in text.splitlines() if line.strip().startswith("#")]
    assert comments == [line.strip() for line in formatted.splitlines() if line.strip().startswith("#")]


@settings(max_examples=60, deadline=None)
@given(cases())
def test_random_programs_round_trip(case):
    same_tree(render_text(case))


def terms(depth: int = 3):
    leaves = st.one_of(st.sampled_from(["X", "Y", "k"]), st.integers(0, 99).map(str))
    return st.recursive(leaves, lambda inner: st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "\\"]), inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
        inner.map(lambda t: f"-{t}" if not t.startswith("-") else f"-({t})"),
        st.lists(inner, min_size=1, max_size=2).map(lambda args: f"f({', '.join(args)})")),
        max_leaves=8)


@settings(max_examples=150, deadline=None)
@given(terms(), terms())
def test_arithmetic_keeps_its_tree(left, right):
    """Parentheses only where the tree needs them: left-associative operators, precedence."""
    text = f"param k = 2.\naction a(X) for p(X).\nnorm n: forbid a(X) when p(X), q(Y), {left} < {right}.\n"
    same_tree(text)


def test_layout_and_comments():
    text = ('# head comment\n\n\n'
            'param  p=3 .   # the threshold\n'
            'action a(X)   for p(X),q(X) .\n'
            'norm n1 "A title with \\"quotes\\"" : forbid a(X) when p(X),X>p.\n'
            'norm n2: permit a(X)   # inside\n'
            '    when q(X).\n')
    formatted = same_tree(text)
    assert formatted == ('# head comment\n\n'
                         'param p = 3.  # the threshold\n'
                         'action a(X) for p(X), q(X).\n'
                         'norm n1 "A title with \\"quotes\\"":\n'
                         '    forbid a(X) when p(X), X > p.\n'
                         'norm n2: permit a(X)   # inside\n'
                         '    when q(X).\n')


def test_several_items_on_one_line_and_files_without_items():
    assert same_tree("param a = 1. param b = 2.5.\n") == "param a = 1.\nparam b = 2.5.\n"
    assert same_tree("# only a comment\n") == "# only a comment\n" and same_tree("") == ""


def test_a_predicate_named_like_a_keyword_at_a_line_start():
    text = "action a(X) for p(X).\nnorm n: forbid a(X) when p(X),\n    fact(X), closed(X),\n    norm(X).\n"
    assert same_tree(text) == "action a(X) for p(X).\nnorm n:\n    forbid a(X) when p(X), fact(X), closed(X), norm(X).\n"


def test_long_conditions_wrap_at_commas():
    body = ", ".join(f"condition_number_{i}(X)" for i in range(8))
    formatted = same_tree(f"action a(X) for p(X).\nnorm n: forbid a(X) when {body}.\n")
    assert all(len(line) <= 100 for line in formatted.splitlines())
    assert formatted.splitlines()[3].startswith("        condition_number_")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_check_and_rewrite(tmp_path, capsys):
    path = tmp_path / "r.norms"
    path.write_text("action a(X) for p(X) .\n")
    code, out, _ = run(capsys, "norms", "fmt", "--check", path)
    assert code == 1 and "would reformat" in out and path.read_text() == "action a(X) for p(X) .\n"
    code, out, _ = run(capsys, "norms", "fmt", path)
    assert code == 0 and path.read_text() == "action a(X) for p(X).\n"
    assert run(capsys, "norms", "fmt", "--check", path)[0] == 0
    assert [p.name for p in tmp_path.iterdir()] == ["r.norms"]  # no temporary file left behind


@pytest.mark.parametrize("text, words", [
    ("nrom n: forbid a(X).\n", ":1:1: error: unknown keyword 'nrom'"),
])
def test_cli_bad_input(tmp_path, capsys, text, words):
    path = tmp_path / "r.norms"
    path.write_text(text)
    code, _, err = run(capsys, "norms", "fmt", path)
    assert code == 2 and words in err and path.read_text() == text
    code, _, err = run(capsys, "norms", "fmt", tmp_path / "x.txt")
    assert code == 2 and "not a norm file" in err
