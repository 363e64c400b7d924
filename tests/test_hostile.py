"""Hostile and careless input to the engine's readers (issue 11, items 2, 3, 4, 6, 7, 8).

Each attack must end as a documented error (the GuardianError family; exit 2 with a message
and no traceback from the CLI), never as a silent change of the answer, a traceback or a dead
process. Anything that could crash clingo runs in a subprocess, so a crash fails the test
instead of killing the test run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from clingo import ast as cast

import engine
from engine.facts import MAX_TERM_DEPTH, facts_text, state_to_text
from engine.language.parser import MAX_NESTING
from engine.output import json_dumps as dumps
from engine.vocabulary import is_reserved

ROOT = Path(__file__).resolve().parent.parent
GUARDIAN = ROOT / "norms" / "guardian.norms"
FIG51 = ROOT / "norms" / "scenarios" / "figure_5_1.lp"

NORMS = """action a(X) for p(X).
action b(X) for p(X).
norm n1 "no b": forbid b(X) when p(X).
"""


def run(capsys, *argv):
    """The CLI in this process, for inputs that cannot crash clingo."""
    from engine.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(result, *words):
    code, _, err = result
    assert code == 2, err
    assert "Traceback" not in err and "PANIC" not in err
    assert err.strip(), "an error needs a message"
    for word in words:
        assert word in err, err


@pytest.fixture()
def program():
    return engine.load(NORMS)


# ---------------------------------------------------------------- item 2: a state cannot rewrite the semantics

ATTACKS = [
    "#program hidden.",
    "#false.",
    "#show.",
    "#show p/1.",
    '#include "other.lp".',
    "#external p(x).",
    "#const n = 3.",
    "#minimize { 1 : p(x) }.",
    ":- p(x).",
    "p(y) :- p(x).",
    "p(X).",
    "p(1..3).",
    "p(x;y).",
    "-p(x).",
    "{ p(y) }.",
    "_do(x,b(x)).",
    "_cand(x,0).",
    "_cand_do(x,0,b(x)).",
    "_act(x,b(x)).",
    "_lss(p,x,b(x)).",
]


@pytest.mark.parametrize("attack", ATTACKS)
def test_a_state_holds_ground_facts_over_the_vocabulary_only(program, attack):
    with pytest.raises(engine.StateError):
        program.solve("p(x).\n" + attack)


def test_program_hidden_cannot_make_check_call_anything_feasible(program):
    # On the old reader the appended facts ended the state's part, so `--mode check` called
    # the forbidden `Do b(x)` feasible.
    assert not program.check("p(x).", ["Do b(x)", "P b(x)"]).feasible
    with pytest.raises(engine.StateError, match="directives"):
        program.check("p(x).\n#program hidden.", ["Do b(x)", "P b(x)"])


def test_internal_do_facts_cannot_force_a_forbidden_action(capsys, tmp_path):
    state = tmp_path / "attack.lp"
    state.write_text(FIG51.read_text() + "\n_do(b1,fire_at_cell(b1,3,3)).\n")
    assert_bad_input(run(capsys, "solve", GUARDIAN, "--state", state, "--agent", "b1"), "attack.lp", "engine")


def test_json_states_refuse_internal_predicates_too(program, tmp_path):
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"p": [["x"]], "_do": [["x", "b(x)"]]}))
    with pytest.raises(engine.StateError, match="not a predicate name"):
        program.solve(state)


def _predicates(text: str) -> set[str]:
    names: set[str] = set()

    class Collect(cast.Transformer):
        def visit_SymbolicAtom(self, node):  # noqa: N802 - clingo's visitor naming
            if node.symbol.ast_type == cast.ASTType.Function:
                names.add(node.symbol.name)
            return node

    collect = Collect()
    cast.parse_string(text, lambda statement: collect(statement))
    return names


@pytest.mark.parametrize("path", sorted((ROOT / "norms").glob("*.norms")), ids=lambda p: p.name)
def test_every_name_the_engine_adds_is_reserved(path):
    """The one rule the state readers rely on: an internal predicate starts with the reserved
    prefix; every other predicate of the compiled program is the rule set's vocabulary."""
    program = engine.load(path)
    vocabulary = {atom for item in program.normfile.items for atom in _atom_names(item)}
    vocabulary |= {"done", "permitted", "forbidden", "obligatory"}  # state facts read by fss.lp
    for joint in (False, True):
        names = _predicates(program.asp(joint=joint, with_meta=True))
        foreign = {n for n in names if not is_reserved(n) and n not in vocabulary}
        assert not foreign, foreign


def _atom_names(node) -> set[str]:
    from dataclasses import fields, is_dataclass

    from engine.language import ast

    found: set[str] = set()
    stack = [node]
    while stack:
        item = stack.pop()
        if isinstance(item, ast.Atom):
            found.add(item.name)
        if is_dataclass(item):
            stack.extend(getattr(item, f.name) for f in fields(item))
        elif isinstance(item, (tuple, list)):
            stack.extend(item)
    return found


# ---------------------------------------------------------------- items 3 and 4: integers and characters


@pytest.mark.parametrize("text", ["p(x, 4294967301).", "p(2147483648).", "p(-2147483649)."])
def test_lp_integers_outside_clingo_range_are_refused(program, text):
    with pytest.raises(engine.StateError, match="outside clingo's integers"):
        program.solve("p(x).\n" + text)


def test_lp_integers_at_the_range_ends_are_kept():
    assert facts_text("p(2147483647). p(-2147483648).") == "p(2147483647).\np(-2147483648)."


def test_json_strings_that_read_as_big_integers_are_refused(tmp_path):
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"p": [["x"]], "q": [["x", "4294967301"]]}))
    with pytest.raises(engine.StateError, match="outside clingo's integers"):
        state_to_text(state)


_BATCH = """
import contextlib, io, json, sys
from engine.cli import main
for argv in json.loads(sys.stdin.read()):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    print(json.dumps([code, out.getvalue(), err.getvalue()]), flush=True)
"""


def cli_batch(*argvs):
    """Several CLI calls in one fresh process: a crash (clingo's PANIC) fails the test, not the run."""
    done = subprocess.run([sys.executable, "-c", _BATCH], input=json.dumps([[str(a) for a in v] for v in argvs]),
                          capture_output=True, text=True, timeout=300)
    results = [tuple(json.loads(line)) for line in done.stdout.splitlines()]
    assert done.returncode == 0 and len(results) == len(argvs), done.stderr[-2000:]
    return results


def test_non_ascii_and_bom_in_states_agents_and_status_sets_do_not_crash(tmp_path):
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    bad_states = []
    for i, content in enumerate(["p(x).\nq(é).\n", "p(x).\n\ufeffq(x).\n", "p(x).\nq(x)\u00a0.\n"]):
        bad_states.append(tmp_path / f"s{i}.lp")
        bad_states[-1].write_text(content, encoding="utf-8")
    good = tmp_path / "good.lp"
    good.write_text("\ufeffp(x). label(x, \"Zürich\").\n", encoding="utf-8")  # a leading BOM is dropped
    status = tmp_path / "ss.txt"
    status.write_text("Do b(é)\n", encoding="utf-8")
    results = cli_batch(*[["solve", norms, "--state", s] for s in bad_states],
                        ["solve", norms, "--state", good, "--agent", "é"],
                        ["solve", norms, "--state", good, "--mode", "check", "--status-set", status],
                        ["solve", norms, "--state", good, "--format", "json"])
    for i, result in enumerate(results[:3]):
        assert_bad_input(result, f"s{i}.lp:2:")
    for result in results[3:5]:
        assert_bad_input(result)
    code, out, err = results[5]
    assert code == 0 and json.loads(out)["agents"]["x"]["feasible"], err


def test_nul_in_json_strings_is_refused(tmp_path):
    state = tmp_path / "s.json"
    state.write_text(json.dumps({"p": [["x"]], "label": [["x", "x\u0000y"]]}))
    with pytest.raises(engine.StateError, match="NUL"):
        state_to_text(state)


def test_nested_terms_are_bounded():
    deep = "p(" + "f(" * (MAX_TERM_DEPTH + 1) + "a" + ")" * (MAX_TERM_DEPTH + 2) + "."
    with pytest.raises(engine.StateError, match="nested deeper"):
        facts_text(deep)
    assert facts_text("p(" + "f(" * (MAX_TERM_DEPTH - 2) + "a" + ")" * (MAX_TERM_DEPTH - 1) + ".")


def test_json_state_nested_100000_deep(tmp_path):
    state = tmp_path / "s.json"
    state.write_text('{"p": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(engine.StateError):
        state_to_text(state)


def test_non_utf8_state_and_status_set_files(capsys, tmp_path, program):
    state = tmp_path / "s.lp"
    state.write_bytes(b"p(x).\nq(\xff).\n")
    with pytest.raises(engine.StateError, match="not UTF-8"):
        program.solve(state)
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    good = tmp_path / "g.lp"
    good.write_text("p(x).\n")
    status = tmp_path / "ss.txt"
    status.write_bytes(b"Do b(x)\xff\n")
    assert_bad_input(run(capsys, "solve", norms, "--state", good, "--mode", "check", "--status-set", status), "UTF-8")


# ---------------------------------------------------------------- item 7: rule files


@pytest.mark.parametrize("text", [
    "define q(X) when p(X), X = " + "f(" * 400 + "1" + ")" * 400 + ".",
    "define q(X) when p(X), X = " + " + ".join(["1"] * 1000) + ".",
    "define q(X) when p(X), X = " + "-" * 1000 + "1.",
])
def test_deep_rule_text_is_a_norm_error_not_a_recursion_error(text):
    with pytest.raises(engine.NormError, match="nested deeper"):
        engine.load("action a(X) for p(X).\n" + text)


def test_redundant_parentheses_do_not_nest():
    text = "action a(X) for p(X).\ndefine q(X) when p(X), X = " + "(" * 1000 + "1" + ")" * 1000 + "."
    assert engine.load(text).solve({"p": [[1]]}, mode="lss")["1"].feasible


def test_nesting_just_under_the_bound_solves():
    depth = MAX_NESTING - 10
    text = ("action a(X) for p(X).\n"
            f"define q(X) when p(X), X = {' + '.join(['0'] * depth)}.\n"
            f"define r(X) when p(X), X = {'-' * depth}0.\n"
            f"define s(Y) when p(X), Y = {'f(' * depth}X{')' * depth}.\n")
    answer = engine.load(text).solve({"p": [[0]]}, mode="lss")
    assert answer["0"].feasible


@pytest.mark.parametrize("text, where", [
    ('norm n "bad \\x title": forbid a(X) when p(X).', ":2:13"),
    ('norm n: forbid a(X) when p(X), X != "a\\tb".', ":2:39"),
    ('norm n: forbid a(X) when p(X), X != "a\\qb".', ":2:39"),
])
def test_escapes_clingo_refuses_are_refused_by_check(capsys, tmp_path, text, where):
    norms = tmp_path / "t.norms"
    norms.write_text("action a(X) for p(X).\n" + text + "\n")
    assert_bad_input(run(capsys, "norms", "check", norms), where, "unknown escape")


def test_clingo_escapes_in_strings_check_and_solve_alike():
    program = engine.load('action a(X) for p(X).\nnorm n "a \\"quoted\\" title": forbid a(X) when p(X), '
                          'X != "a\\nb", X != "c\\\\d".')
    assert program.solve({"p": [["x"]]}, mode="lss")["x"].lss == ["F a(x)"]


def test_non_utf8_rule_file(tmp_path):
    norms = tmp_path / "t.norms"
    norms.write_bytes(b"action a(X) for p(X).\n# caf\xe9\n")
    with pytest.raises(engine.NormError, match="not UTF-8"):
        engine.load(norms)


@pytest.mark.parametrize("name", ["rules.txt", "/etc/passwd"])
def test_a_path_not_ending_in_norms_is_never_read_as_rules(tmp_path, name):
    path = Path(name) if name.startswith("/") else tmp_path / name
    if not path.exists():
        path.write_text("secret line\naction a(X).\n")
    for source in (path, str(path)):
        with pytest.raises(engine.NormError, match="not a norm file") as caught:
            engine.load(source)
        assert "s3cr3t" not in str(caught.value) and "root:" not in str(caught.value)


# ---------------------------------------------------------------- item 6: includes


@pytest.mark.parametrize("target", ["/proc/self/environ", "/etc/passwd", "../outside.norms", "/etc/hostname"])
def test_includes_cannot_read_outside_the_tree(capsys, tmp_path, target):
    folder = tmp_path / "rules"
    folder.mkdir()
    (tmp_path / "outside.norms").write_text("action secret_outside(X) for p(X).\n")
    main = folder / "main.norms"
    main.write_text(f'include "{target}".\naction a(X) for p(X).\n')
    code, _, err = run(capsys, "norms", "check", main)
    assert_bad_input((code, "", err), "main.norms:1:1")
    assert "root:" not in err and "PATH=" not in err and "secret_outside" not in err


def test_include_roots_widen_the_tree(capsys, tmp_path):
    folder = tmp_path / "rules"
    folder.mkdir()
    shared = tmp_path / "shared"
    shared.mkdir()
    (shared / "common.norms").write_text("action b(X) for p(X).\n")
    main = folder / "main.norms"
    main.write_text('include "../shared/common.norms".\naction a(X) for p(X).\n')
    with pytest.raises(engine.NormError, match="outside"):
        engine.load(main)
    assert engine.load(main, include_roots=[shared]).counts()["actions"] == 2
    code, out, err = run(capsys, "norms", "check", main, "--include-root", shared)
    assert code == 0, err


def test_include_root_must_be_a_folder(capsys, tmp_path):
    rules = tmp_path / "main.norms"
    rules.write_text("action a(X) for p(X).\n")
    for not_a_folder in (rules, tmp_path / "missing"):
        with pytest.raises(SystemExit) as exit_:  # argparse refuses it before any work
            run(capsys, "norms", "check", rules, "--include-root", not_a_folder)
        err = capsys.readouterr().err
        assert exit_.value.code == 2 and "not a folder" in err and "Traceback" not in err


def test_includes_in_subfolders_still_work(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "base.norms").write_text('include "more.norms".\naction b(X) for p(X).\n')
    (tmp_path / "lib" / "more.norms").write_text("action c(X) for p(X).\n")
    main = tmp_path / "main.norms"
    main.write_text('include "lib/base.norms".\naction a(X) for p(X).\n')
    assert engine.load(main).counts()["actions"] == 3


def test_symlinks_out_of_the_tree_and_loops_are_errors(capsys, tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "secret.norms").write_text("action secret_outside(X) for p(X).\n")
    folder = tmp_path / "rules"
    folder.mkdir()
    (folder / "link.norms").symlink_to(outside / "secret.norms")
    (folder / "loop.norms").symlink_to(folder / "loop2.norms")
    (folder / "loop2.norms").symlink_to(folder / "loop.norms")
    for name in ("link.norms", "loop.norms", "x" * 5000 + ".norms"):
        main = folder / "main.norms"
        main.write_text(f'include "{name}".\naction a(X) for p(X).\n')
        code, _, err = run(capsys, "norms", "check", main)
        assert_bad_input((code, "", err), "main.norms:1:1")
        assert "secret_outside" not in err and len(err.splitlines()[0]) < 500


def test_nul_in_rule_text_and_non_utf8_includes(tmp_path):
    with pytest.raises(engine.NormError, match="NUL"):
        engine.load('include "a\x00b.norms".\naction a(X).\n')
    (tmp_path / "bad.norms").write_bytes(b"action b(X) for p(X). # \xff\n")
    main = tmp_path / "main.norms"
    main.write_text('include "bad.norms".\n')
    with pytest.raises(engine.NormError, match="not UTF-8") as caught:
        engine.load(main)
    assert caught.value.line == 1  # points at the include


# ---------------------------------------------------------------- status sets and arguments


@pytest.mark.parametrize("entry", ["Do f", "Do 3", "Do \"s\"", "Do (a,b)", "Q a(x)", "Do"])
def test_status_set_entries_that_are_not_actions(program, entry):
    with pytest.raises(engine.GuardianError):
        program.check("p(x).", [entry], agent="x")


def test_status_set_file_entries_exit_2(capsys, tmp_path):
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    state = tmp_path / "s.lp"
    state.write_text("p(x).\n")
    for entry in ("Do f", "Do 3"):
        status = tmp_path / "ss.txt"
        status.write_text(entry + "\n")
        assert_bad_input(run(capsys, "solve", norms, "--state", state, "--mode", "check", "--status-set", status))


@pytest.mark.parametrize("limit", [1e23, 2.5, True, "3"])
def test_api_counts_must_be_positive_integers(program, limit):
    with pytest.raises(engine.RequestError):
        program.solve("p(x).", limit=limit)


@pytest.mark.parametrize("spec", ["random:abc", "random:-1", "centrality:foo", "weighted:x=nan", "bogus"])
def test_choose_specs_are_checked_before_solving(spec):
    program = engine.load(ROOT / "norms" / "highway_objectives.norms")
    with pytest.raises(engine.GuardianError):
        program.solve(ROOT / "norms" / "scenarios" / "example_4_2.lp", mode="poss", choose=spec)


def test_choose_random_abc_exits_2(capsys):
    assert_bad_input(run(capsys, "solve", ROOT / "norms" / "highway_objectives.norms", "--state",
                         ROOT / "norms" / "scenarios" / "example_4_2.lp", "--mode", "poss",
                         "--choose", "random:abc"), "random")


# ---------------------------------------------------------------- item 8: wrong-looking answers


def test_unknown_agent_is_an_error(program):
    with pytest.raises(engine.UnknownAgentError, match="nobody"):
        program.solve("p(x).", agents=["nobody"])
    # An agent the state names but that has no action here still gets its (empty) answer.
    assert program.solve("p(x). drone(idle).", agents=["idle"])["idle"].cas == [[]]


def test_unknown_agent_exits_2(capsys):
    assert_bad_input(run(capsys, "solve", GUARDIAN, "--state", FIG51, "--agent", "nobody"), "nobody")


@pytest.mark.parametrize("name", ["state.txt", "state", "state.yaml"])
def test_state_files_with_other_names_are_errors(capsys, tmp_path, name):
    state = tmp_path / name
    state.write_text("p(x).\n")
    norms = tmp_path / "t.norms"
    norms.write_text(NORMS)
    assert_bad_input(run(capsys, "solve", norms, "--state", state), "unknown state format")


@pytest.mark.parametrize("name", ["state.txt", "s.yaml", "/tmp"])
def test_api_state_texts_that_name_files_are_paths(program, name):
    with pytest.raises(engine.StateError, match="unknown state format|not found"):
        program.solve(name)


def test_api_inline_facts_stay_facts(program):
    assert program.solve("p(x).", mode="lss")["x"].feasible


def test_json_output_never_carries_nan():
    text = dumps({"a": float("nan"), "b": [float("inf"), 1.5], "c": {"d": -float("inf")}})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {"a": None, "b": [None, 1.5],
                                                                         "c": {"d": None}}


def test_cli_json_output_is_strict_json(capsys, tmp_path):
    code, out, err = run(capsys, "solve", ROOT / "norms" / "highway_objectives.norms", "--state",
                         ROOT / "norms" / "scenarios" / "example_4_2.lp", "--mode", "front", "--format", "json")
    assert code == 0, err
    json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in JSON output"))


# ---------------------------------------------------------------- the keyword `not` where a name stands

@pytest.mark.parametrize("ask", [
    lambda p: p.which_cas({"p": [["x"]]}, agents=["not"]),
    lambda p: p.which_cas({"p": [["x"]]}, agents=["f(not)"]),
    lambda p: p.which_cas({"p": [["x"]]}, candidates={"x": [["a(not)"]]}),
    lambda p: p.check({"p": [["x"]]}, ["Do a(not)"], agent="x"),
    lambda p: p.session().which_cas({"p": [["x"]]}, agents=["not"]),
])
def test_not_as_an_agent_or_action_name_is_refused_in_words(program, ask):
    # clingo reads `not` as negation wherever a name could stand: the engine's program text
    # failed to parse (a bare RuntimeError) before these were refused.
    with pytest.raises(engine.GuardianError, match="not"):
        ask(program)


@pytest.mark.parametrize("text", ["p(not).", "not(1).", "p(f(not)).", "p(x). q(x, not)."])
def test_not_as_a_name_in_an_lp_state_is_refused_with_its_place(program, text):
    with pytest.raises(engine.StateError, match=r":1:\d+: `not` is a keyword"):
        program.solve(text)


def test_a_json_string_not_is_the_string_and_every_path_reads_it_alike(program):
    # check() writes the state as program text, which_cas() adds it as symbols: both must read
    # "not" as the string "not" (the text path failed clingo's parse before).
    state = {"p": [["x"], ["not"]]}
    assert state_to_text(state) == 'p(x).\np("not").'
    assert program.which_cas(state) == program.which_cas('p(x). p("not").')
    assert program.check(state, ["F b(x)", "P a(x)", "Do a(x)"], agent="x").feasible
    assert program.which_cas({"p": [["not_a"]]}, agents=["not_a"]) == {"not_a": [[], ["a(not_a)"]]}


# ---------------------------------------------------------------- arguments of the wrong shape or type

@pytest.mark.parametrize("ask", [
    lambda p: p.which_cas({"p": [["x"]]}, agents="xy"),  # was the agents x and y
    lambda p: p.which_cas({"p": [["x"]]}, agents=3),
    lambda p: p.which_cas({"p": [["x"]]}, agents=[["x"]]),  # an unhashable agent: was a TypeError
    lambda p: p.which_cas({"p": [["x"]]}, agents=[1.5]),
    lambda p: p.which_cas({"p": [["x"]]}, agents=[True]),
    lambda p: p.which_cas({"p": [["x"]]}, agents=["x"], backend="vectorised") and
    p.which_cas({"p": [["x"]]}, agents=[None], backend="vectorised"),
    lambda p: p.which_cas({"p": [["x"]]}, candidates="x"),
    lambda p: p.which_cas({"p": [["x"]]}, candidates={"x": "a(x)"}),
    lambda p: p.which_cas({"p": [["x"]]}, candidates={"x": ["a(x)"]}),  # a set that is a string
    lambda p: p.which_cas({"p": [["x"]]}, candidates={"x": [[1]]}),
    lambda p: p.which_cas({"p": [["x"]]}, candidates={"x": 3}),
    lambda p: p.session().which_cas({"p": [["x"]]}, agents="x"),
    lambda p: p.session().which_cas({"p": [["x"]]}, candidates=["x"]),
    lambda p: p.session("fast"),
    lambda p: p.which_cas({"p": [["x"]]}, limits={"max_answers": 3}),
    lambda p: p.solve({"p": [["x"]]}, limits=3),
    lambda p: p.solve({"p": [["x"]]}, mode=3),
    lambda p: p.solve({"p": [["x"]]}, agents=[{"a": 1}]),
    lambda p: p.check({"p": [["x"]]}, "Do a(x)", agent="x"),  # was read letter by letter
    lambda p: p.check({"p": [["x"]]}, [1], agent="x"),
    lambda p: p.check({"p": [["x"]]}, [None], agent="x"),
    lambda p: p.check({"p": [["x"]]}, 5, agent="x"),
    lambda p: p.check({"p": [["x"]]}, ["Do a(x)"], agent=["x"]),
    lambda p: p.check_poss({"p": [["x"]]}, [("Do", "a(x)")], agent="x"),
    lambda p: engine.load(NORMS, params="k=1"),
    lambda p: engine.load(NORMS, only=5),
    lambda p: engine.load(NORMS, include_roots="norms"),  # was the folders n, o, r, m, s
    lambda p: engine.load(NORMS, include_roots=[1]),
])
def test_api_arguments_of_the_wrong_shape_are_refused_in_words(program, ask):
    # each raised a TypeError or AttributeError ('str' object has no attribute 'items', unhashable
    # type: 'list'), or iterated a string as its letters, before
    with pytest.raises(engine.GuardianError) as refused:
        ask(program)
    assert "object" not in str(refused.value) and "unhashable" not in str(refused.value)


def test_api_an_agent_given_as_an_integer_is_its_number(program):
    state = {"p": [[1], ["x"]]}
    assert program.which_cas(state, agents=[1]) == program.which_cas(state, agents=["1"]) == {"1": [[], ["a(1)"]]}


@pytest.mark.parametrize("agent", ["é", "a b", "not", "f(", "x. y"])
def test_cli_explain_why_infeasible_refuses_a_bad_agent_name_without_crashing_clingo(tmp_path, agent):
    # the agent went into program text unchecked: "é" aborted the process (clingo PANIC), so
    # this runs in a subprocess
    norms, state = tmp_path / "t.norms", tmp_path / "s.lp"
    norms.write_text(NORMS)
    state.write_text("p(x).\n")
    done = subprocess.run([sys.executable, "-m", "engine", "explain", str(norms), "--state", str(state),
                           "--why-infeasible", "--agent", agent], capture_output=True, text=True, timeout=60)
    assert_bad_input((done.returncode, done.stdout, done.stderr), "not an agent name")


def test_api_explain_why_infeasible_reads_the_agent_in_normal_form(program):
    from engine.explain import why_infeasible

    assert why_infeasible(program, {"p": [["a b"]]}, '"a b"').holds
    assert why_infeasible(program, {"p": [["x"]]}, "x ").agent == "x"


@pytest.mark.parametrize("ask", ["why", "why_not"])
@pytest.mark.parametrize("value", [1, None, ["F b(x)"], b"F b(x)"])
def test_api_explain_questions_that_are_no_text_are_refused_in_words(program, ask, value):
    from engine import explain

    with pytest.raises(engine.RequestError, match="a text such as"):  # was an AttributeError
        getattr(explain, ask)(program, {"p": [["x"]]}, value)


DATED = 'norm n with valid_from "2027-01-01": forbid a(x).\naction a(x).'


@pytest.mark.parametrize("day", [1, "x", "2027-13-01", 2027.5, ["2027-01-01"]])
def test_api_valid_on_that_is_no_date_is_refused_in_words(day):
    # compared with a norm's valid_from it was a TypeError ('<=' not supported between
    # instances of 'datetime.date' and 'str'), and silently ignored on a file without dates
    with pytest.raises(engine.RequestError, match="valid_on= takes a date"):
        engine.load(DATED, valid_on=day)
    with pytest.raises(engine.RequestError, match="valid_on= takes a date"):
        engine.load("action a(x).", valid_on=day)


def test_api_valid_on_reads_a_datetime_and_an_iso_text_as_their_day():
    from datetime import date, datetime

    before = engine.load(DATED, valid_on=date(2026, 12, 31)).solve()["x"].cas
    after = engine.load(DATED, valid_on=date(2027, 1, 1)).solve()["x"].cas
    assert before == [[], ["a(x)"]] and after == [[]]
    assert engine.load(DATED, valid_on="2026-12-31").solve()["x"].cas == before
    assert engine.load(DATED, valid_on=datetime(2027, 1, 1, 23, 59)).solve()["x"].cas == after


def test_api_an_agent_given_as_a_clingo_symbol_or_a_numpy_integer_is_read_as_its_text(program):
    import clingo
    import numpy as np

    state = {"p": [["x"], [3]]}
    assert program.which_cas(state, agents=[clingo.Function("x"), np.int64(3)]) == \
        program.which_cas(state, agents=["x", "3"])
