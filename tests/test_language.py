"""The norm language: every diagnostic the issue lists, with file:line:col, caret and hint."""

from pathlib import Path
from textwrap import dedent

import pytest

import engine
from engine.diagnostics import NormSemanticError, NormSyntaxError


def load(text, **kw):
    return engine.load(dedent(text), **kw)


def diagnostic(text, error=engine.NormError, **kw):
    with pytest.raises(error) as info:
        load(text, **kw)
    return info.value


def test_full_example_of_the_issue_parses_and_counts(tmp_path):
    (tmp_path / "common.norms").write_text("param lambda_high = 2.0.\n")
    main = tmp_path / "main.norms"
    main.write_text(dedent('''
        include "common.norms".
        param lambda = 1.1.
        action fire_at_drone(D, E) for blue(D), red(E) requires in_fire_range(D, E), has_payload(D)
            adds fired(D) deletes payload(D, N) when payload(D, N).
        action deny(A, C) for agent(A), car(C).
        action req(C, A) for car(C), agent(A).
        action a(A) for agent(A).
        action b(A) for agent(A).
        norm dr2 "Human-readable title": forbid fire_at_drone(D, E) when blue(D), red(E), not immediate_threat(E).
        norm x: oblige deny(A, C) when agent(A), done req(C, A), not friend(C).
        invariant no_collision "Two cars never share a cell": never at(C1, X, Y), at(C2, X, Y), C1 != C2.
        invariant one_dest: L1 = L2 when dest(C, L1), dest(C, L2).
        constraint single_target: never do fire_at_drone(D, E1), do fire_at_drone(D, E2), E1 != E2.
        constraint pair: do b(A) when do a(A).
    '''))
    program = engine.load(main)
    counts = program.counts()
    assert (counts["actions"], counts["norms"], counts["constraints"], counts["invariants"]) == (5, 2, 2, 2)
    assert program.params == {"lambda": pytest.approx(1.1), "lambda_high": 2}


def test_syntax_error_names_position_and_expected_words():
    err = diagnostic("norm n: forbid a(X) when p(X)", NormSyntaxError)
    text = str(err)
    assert text.startswith("<string>:1:30: error: missing the final '.'")
    assert "^" in text and "hint:" in text


def test_unexpected_token_lists_expected_tokens_in_words():
    err = diagnostic("action a(X) for p(X) requires q(X)\nblah.", NormSyntaxError)
    assert "2:1" in str(err) and "expected" in str(err) and "'.'" in str(err)


def test_unsafe_variable_in_negation():
    err = diagnostic("action a(X) for p(X).\nnorm n: forbid a(X) when p(X), not q(Y).", NormSemanticError)
    assert "unsafe variable Y" in err.message and err.line == 2 and err.column > 1


def test_unsafe_variable_in_comparison_and_effect():
    assert "unsafe variable Z" in diagnostic("action a(X) for p(X).\nnorm n: forbid a(X) when p(X), Z > 1.").message
    assert "unsafe variable N" in diagnostic("action a(X) for p(X) adds q(N).").message


def test_atom_with_two_arities():
    err = diagnostic("action a(X) for p(X).\nnorm n: forbid a(X) when p(X), p(X, X).")
    assert "with 2 argument(s) here and with 1 elsewhere" in err.message
    assert err.notes and "<string>:1" in err.notes[0]


def test_unknown_param():
    err = diagnostic("action a(X) for v(X, V).\nnorm n: forbid a(X) when v(X, V), V < lam * 2.")
    assert "unknown param 'lam'" in err.message and "param lam" in err.hint


def test_unknown_param_override():
    err = diagnostic("param lambda = 1.1.\naction a(X) for p(X).", params={"lamda": 2})
    assert "unknown param 'lamda'" in err.message and "lambda" in err.hint


def test_include_cycle_and_missing_include(tmp_path):
    (tmp_path / "a.norms").write_text('include "b.norms".\n')
    (tmp_path / "b.norms").write_text('include "a.norms".\n')
    with pytest.raises(NormSemanticError, match="include cycle"):
        engine.load(tmp_path / "a.norms")
    (tmp_path / "c.norms").write_text('include "missing.norms".\n')
    with pytest.raises(NormSemanticError, match="included file not found: missing.norms") as info:
        engine.load(tmp_path / "c.norms")
    assert info.value.line == 1 and info.value.column == 1


def test_negated_status_literal_is_rejected():
    err = diagnostic("action a(X) for p(X).\naction b(X) for p(X).\nnorm n: forbid a(X) when p(X), not done b(X).")
    assert "negated status literal" in err.message and err.line == 3


def test_action_without_agent_argument():
    err = diagnostic("action stop.\n")
    assert "no agent argument" in err.message and "first argument is the acting agent" in err.hint


def test_norm_about_undeclared_action_suggests_the_close_name():
    err = diagnostic("action fire(X) for p(X).\nnorm n: forbid fyre(X) when p(X).")
    assert "'fyre/1' is not a declared action" in err.message and "fire" in err.hint
    err = diagnostic("action fire(X) for p(X).\nnorm n: forbid fire(X, Y) when p(X), p(Y).")
    assert "declared with 1 argument" in err.hint


def test_fractional_param_compiles_to_an_exact_integer_comparison():
    program = load("""
        param lambda = 1.1.
        action a(X) for v(X, V).
        norm n: forbid a(X) when v(X, V), w(X, W), W >= lambda * V.
    """)
    assert "10*W>=11*V" in program.asp()
    # 11 >= 1.1 * 10 holds exactly; a float comparison of 1.1*10 would give 11.000000000000002.
    state = {"v": [["x", 10]], "w": [["x", 11]]}
    assert program.solve(state, mode="lss")["x"].lss == ["F a(x)"]


def test_fractional_param_outside_a_comparison_is_an_error():
    program = load("param half = 0.5.\naction a(X) for p(X, half).")
    with pytest.raises(NormSemanticError, match="fractional"):
        program.asp()


def test_param_override_changes_the_answer():
    text = "param t = 5.\naction a(X) for v(X, V).\nnorm n: forbid a(X) when v(X, V), V > t."
    state = {"v": [["x", 7]]}
    assert load(text).solve(state, mode="lss")["x"].lss == ["F a(x)"]
    assert load(text, params={"t": 9}).solve(state, mode="lss")["x"].lss == []


def test_duplicate_names_and_actions():
    assert "used twice" in diagnostic("action a(X) for p(X).\nnorm n: forbid a(X) when p(X).\n"
                                      "norm n: permit a(X) when p(X).").message
    assert "declared twice" in diagnostic("action a(X) for p(X).\naction a(Y) for q(Y).").message


def test_status_literals_only_where_they_belong():
    assert "status literal in an invariant" in diagnostic(
        "action a(X) for p(X).\ninvariant i: never p(X), done a(X).").message
    assert "only test `do`" in diagnostic(
        "action a(X) for p(X).\nconstraint c: never do a(X), forbidden a(X).").message
    assert "no `do` literal" in diagnostic("action a(X) for p(X).\nconstraint c: never p(X), q(X).").message


def test_action_used_as_state_condition():
    err = diagnostic("action a(X) for p(X).\nnorm n: forbid a(X) when a(X).")
    assert "is an action" in err.message and "done a" in err.hint


def test_unstratified_definitions_are_rejected():
    err = diagnostic("define p(X) when q(X), not r(X).\ndefine r(X) when q(X), not p(X).\naction a(X) for q(X).")
    assert "depend on each other through `not`" in err.message


def test_missing_file_is_a_clear_error():
    with pytest.raises(NormSemanticError, match="no such norm file"):
        engine.load(Path("does/not/exist.norms"))


def test_compiled_program_is_readable_and_names_the_meta_predicates():
    program = load("action a(X) for p(X) requires q(X).\nnorm n \"t\": oblige a(X) when r(X).")
    text = program.asp()
    assert "_act(X,a(X)) :- p(X), not _some_want." in text
    assert "_pre(a(X)) :- _act(_,a(X)), q(X)." in text
    assert "_fire(n,X,o,a(X),(X,)) :- r(X), _solving(X)." in text
