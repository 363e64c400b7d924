"""Numbers in rule files: clingo's integers are 32-bit and wrap silently, so every integer of a
rule file is range-checked at load time, and comparisons with fractional params are exact."""

from __future__ import annotations

from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine import NormSemanticError, load
from engine.cli import main

INT_MAX = 2**31 - 1
LAMBDA_RULES = """param lam = {lam}.
action fire(X) for v(X, V).
norm n: forbid fire(X) when v(X, V), w(X, W), W < lam * V.
"""


@pytest.mark.parametrize("text, line, what", [
    ("param big = 3000000000.\naction a(X) for v(X, V), V < big.", 1, "param 'big' = 3000000000"),
    ("action a(X) for v(X, V), V < 2147483648.", 1, "the integer 2147483648"),
    ("action a(X) for v(X, V),\n    V > -2147483648.", 2, "2147483648"),
    ("action a(X) for v(X, V), V < 2000000000 + 2000000000.", 1, "arithmetic gives 4000000000"),
    ("param k = 70000.\naction a(X) for v(X, V), V < k * k.", 2, "arithmetic gives 4900000000"),
    ("action a(X) for v(X, V).\nnorm n: forbid a(X) when v(X, V), V = 99999999999.", 2, "99999999999"),
])
def test_an_integer_outside_clingos_range_is_refused_at_its_line(text, line, what):
    with pytest.raises(NormSemanticError) as caught:
        load(text)
    assert what in caught.value.message and "outside clingo's integer range" in caught.value.message
    assert caught.value.line == line


def test_integers_at_the_edge_of_the_range_are_accepted():
    program = load(f"param top = {INT_MAX}.\naction a(X) for v(X, V), V < top, V > -{INT_MAX}.")
    assert program.solve({"v": [["x", INT_MAX - 1]]}, mode="cas")["x"].cas == [[], ["a(x)"]]


def test_an_override_outside_the_range_is_refused():
    with pytest.raises(NormSemanticError, match="as overridden"):
        load("param t = 5.\naction a(X) for v(X, V), V < t.", params={"t": 3_000_000_000})


@pytest.mark.parametrize("value", ["1e999999999", "1" * 2000, "nan", "inf", "1.5.2", "0x10", True])
def test_an_override_that_is_no_reasonable_number_is_refused_at_once(value):
    with pytest.raises(NormSemanticError, match="param 't'"):
        load("param t = 5.\naction a(X) for v(X, V), V < t.", params={"t": value})


def test_cli_reports_the_file_and_line_and_exits_2(tmp_path, capsys):
    rules = tmp_path / "big.norms"
    rules.write_text("action a(X) for v(X, V).\nparam big = 3000000000.\n")
    assert main(["norms", "check", str(rules)]) == 2
    assert f"{rules}:2:" in capsys.readouterr().err


def _lss(program, v, w, text_state: bool):
    state = f"v(x,{v}). w(x,{w})." if text_state else {"v": [["x", v]], "w": [["x", w]]}
    return program.solve(state, mode="lss")["x"].lss


@pytest.mark.parametrize("text_state", [False, True])
def test_the_issue_example_is_decided_exactly(text_state, tmp_path):
    """1000000000*W < 1000000001*V overflowed clingo's integers: on main, v=10000, w=9000 allowed
    fire through a mapping state (and v=10000, w=10001 forbade it)."""
    program = load(LAMBDA_RULES.format(lam="1.000000001"))
    if text_state:  # a .lp state goes through clingo's parser, a mapping through its backend
        path = tmp_path / "s.lp"
        path.write_text("v(x,10000). w(x,9000).")
        assert program.solve(path, mode="lss")["x"].lss == ["F fire(x)"]
    assert _lss(program, 10000, 9000, False) == ["F fire(x)"]
    assert _lss(program, 10000, 10001, False) == []
    assert _lss(program, 10000, 10000, False) == ["F fire(x)"]  # 10000 < 10000.00001


_ints = st.integers(-INT_MAX, INT_MAX) | st.integers(-50, 50)
_lambdas = st.one_of(
    st.fractions(min_value=-10, max_value=10, max_denominator=10**12),
    st.builds(lambda i, f: Fraction(f"{i}.{f}"), st.integers(0, 3), st.text("0123456789", min_size=1, max_size=30)),
    st.builds(lambda n: Fraction(n, 10**9), st.integers(-(10**12), 10**12)),
)


@settings(max_examples=60, deadline=None)
@given(_lambdas, _ints, _ints, st.booleans())
def test_scaled_comparisons_equal_exact_arithmetic(lam, v, w, text_state):
    program = load(LAMBDA_RULES.format(lam=_decimal(lam)))
    lam = program.params["lam"]
    want = ["F fire(x)"] if w < lam * v else []
    assert _lss(program, v, w, text_state) == want


def _decimal(value: Fraction) -> str:
    """A rule-file literal of the fraction, to 40 digits (the test reads the param back)."""
    sign = "-" if value < 0 else ""
    value = abs(value)
    whole = value.numerator // value.denominator
    digits = (value - whole) * 10**40
    return f"{sign}{whole}.{int(digits):040d}".rstrip("0").rstrip(".") + ("" if digits else ".0")


@settings(max_examples=60, deadline=None)
@given(st.integers(-(10**6), 10**6), _ints, _ints)
def test_products_with_integer_params_do_not_wrap(k, v, w):
    """`W < k * V` with an integer param: 235755 * 10000 wrapped in clingo (the fast mask path,
    exact, disagreed with it on three drones); now it is decided exactly like a fraction."""
    program = load(LAMBDA_RULES.format(lam=k))
    want = ["F fire(x)"] if w < k * v else []
    assert _lss(program, v, w, False) == want


def test_a_product_of_two_state_values_does_not_wrap():
    program = load("action fire(X) for v(X, V).\nnorm n: forbid fire(X) when v(X, V), w(X, W), W < V * V.")
    assert _lss(program, 70000, 5, False) == ["F fire(x)"]  # 70000 * 70000 wraps to 605032704... > 5 either way
    assert _lss(program, 70000, 2**31 - 1, False) == ["F fire(x)"]  # exact: 4.9e9 > 2147483647
