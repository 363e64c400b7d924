"""Exceptions (`norm e overrides n`) and closed-world actions against a brute-force reference:
random programs over four state atoms, every one of the 16 states at once (one agent per
state), the least status set compared with the semantics of docs/semantics.md computed here."""

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import engine
from engine import OutsideFragment
from engine.cli import main
from engine.fmt import format_text
from engine.language.parser import parse_text

ATOMS = ("q1", "q2", "q3", "q4")
STATES = [frozenset(s) for n in range(5) for s in itertools.combinations(ATOMS, n)]
WORDS = {"F": "forbid", "P": "permit", "O": "oblige"}


@st.composite
def programs(draw):
    count = draw(st.integers(1, 4))
    norms = []
    for index in range(count):
        op = draw(st.sampled_from("FPO"))
        body = draw(st.lists(st.tuples(st.booleans(), st.sampled_from(ATOMS)), max_size=2, unique_by=lambda l: l[1]))
        others = [f"n{j}" for j in range(count) if j != index]
        overrides = draw(st.lists(st.sampled_from(others), unique=True, max_size=2)) if others else []
        norms.append((f"n{index}", op, tuple(body), tuple(overrides)))
    return draw(st.booleans()), norms


def render(closed, norms) -> str:
    lines = [f"{'closed ' if closed else ''}action a(X) for agent(X)."]
    for name, op, body, overrides in norms:
        conditions = ", ".join(["agent(X)"] + [("" if positive else "not ") + f"{atom}(X)" for positive, atom in body])
        over = f" overrides {', '.join(overrides)}" if overrides else ""
        lines.append(f"norm {name}{over}: {WORDS[op]} a(X) when {conditions}.")
    return "\n".join(lines) + "\n"


def expected_lss(closed, norms, state) -> set[str] | None:
    """The reference: a norm fires when its body holds and no exception to it holds."""
    def holds(body):
        return all((atom in state) == positive for positive, atom in body)

    fires = {name for name, _, body, _ in norms if holds(body)
             and not any(name in over and holds(ebody) for _, _, ebody, over in norms)}
    ops = {op for name, op, _, _ in norms if name in fires}
    if closed and not ops & {"P", "O"}:
        ops.add("F")
    statuses = set(ops) | ({"P", "Do"} if "O" in ops else set())
    if "F" in statuses and "P" in statuses:
        return None  # the least status set is ⊥
    return {f"{op} a(x{index})" for op in statuses for index in [0]}


@settings(max_examples=60, deadline=None)
@given(programs())
def test_exceptions_and_closed_actions_match_the_reference(program):
    closed, norms = program
    compiled = engine.load(render(closed, norms))
    state = {"agent": [[f"x{i}"] for i in range(len(STATES))]}
    for atom in ATOMS:
        state[atom] = [[f"x{i}"] for i, s in enumerate(STATES) if atom in s]
    state = {k: v for k, v in state.items() if v}
    answer = compiled.solve(state, mode="lss")
    # the compiled-away forms are plain rules: every backend answers them alike
    try:
        vectorised = compiled.which_cas(state, backend="vectorised")
    except OutsideFragment:
        vectorised = None
    if vectorised is not None:
        assert vectorised == compiled.which_cas(state), render(closed, norms)
    for index, facts in enumerate(STATES):
        want = expected_lss(closed, norms, facts)
        got = answer[f"x{index}"].lss
        want = None if want is None else {a.replace("x0", f"x{index}") for a in want}
        assert (None if got is None else set(got)) == want, (render(closed, norms), sorted(facts))


def test_worked_example_exception_to_a_prohibition():
    program = engine.load(
        "action intercept(O, D) for operator(O), drone(D).\n"
        "norm police_only: forbid intercept(O, D) when operator(O), drone(D), not role(O, police).\n"
        "norm emergency overrides police_only: permit intercept(O, D) when emergency.\n")
    calm = program.solve("operator(m1). drone(d1).", mode="lss")["m1"]
    assert calm.lss == ["F intercept(m1,d1)"]
    urgent = program.solve("operator(m1). drone(d1). emergency.", mode="lss")["m1"]
    assert urgent.feasible and urgent.lss == ["P intercept(m1,d1)"]  # without `overrides`: ⊥


def test_worked_example_closed_action():
    program = engine.load("closed action jam(O, D) for operator(O), drone(D).\n"
                          "norm licensed: permit jam(O, D) when licensed(O).\n")
    answer = program.solve("operator(m1). operator(m2). drone(d1). licensed(m2).", mode="cas")
    assert answer["m1"].cas == [[]] and answer["m2"].cas == [[], ["jam(m2,d1)"]]
    assert "F jam(m1,d1)" in answer["m1"].lss


@pytest.mark.parametrize("text, words", [
    ("norm n: forbid a(X) when agent(X).\nnorm e overrides m: permit a(X).\n", "overrides 'm', which is no norm"),
    ("norm n: forbid a(X) when agent(X).\nnorm e overrides e: permit a(X).\n", "overrides itself"),
    ("action b(X) for agent(X).\nnorm n: forbid b(X).\nnorm e overrides n: permit a(X).\n", "is about a/1 but overrides"),
    ("norm n: forbid a(X).\nnorm e overrides n: permit a(X) when permitted b(X).\n", "conditions must read the state only"),
])
def test_bad_exceptions(tmp_path, capsys, text, words):
    path = tmp_path / "e.norms"
    path.write_text("action a(X) for agent(X).\naction b2(X) for agent(X).\n" + text.replace("permitted b(X)", "permitted b2(X)"))
    code = main(["norms", "check", str(path)])
    _, err = capsys.readouterr()
    assert code == 2 and words in err and f"{path}:" in err


def test_fmt_and_lint_know_the_new_forms(tmp_path, capsys):
    text = ("closed action a(X) for agent(X).\n"
            "norm n:\n    forbid a(X) when agent(X), q(X).\n"
            "norm e overrides n:\n    permit a(X) when agent(X), r(X).\n")
    assert format_text(text) == text and parse_text(format_text(text)) == parse_text(text)
    path = tmp_path / "e.norms"
    path.write_text(text)
    main(["norms", "lint", str(path), "--format", "json"])
    out, _ = capsys.readouterr()
    assert "permit-vs-forbid" not in out and "permit-no-effect" not in out
