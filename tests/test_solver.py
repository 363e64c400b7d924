"""Solver modes on small programs whose answers are worked out by hand (Definition 4.1)."""

from textwrap import dedent

import pytest

import engine

TWO_DRONES = dedent("""
    action fire(D, E) for blue(D), red(E) requires in_range(D, E).
    action move(D, Dir) for blue(D), dir(Dir) requires free(D, Dir).
    norm civ "No fire at civilians": forbid fire(D, E) when civilian(E).
    norm must "Engage a threat": oblige fire(D, E) when in_range(D, E), threat(E).
    constraint one_target: never do fire(D, E1), do fire(D, E2), E1 != E2.
    constraint one_move: never do move(D, X), do move(D, Y), X != Y.
""")

STATE = {"blue": [["b1"], ["b2"]], "red": [["r1"], ["r2"]], "dir": [["up"], ["down"]],
         "free": [["b1", "up"], ["b2", "up"], ["b2", "down"]],
         "in_range": [["b1", "r1"], ["b1", "r2"], ["b2", "r2"]], "civilian": [["r1"]], "threat": [["r2"]]}


@pytest.fixture(scope="module")
def program():
    return engine.load(TWO_DRONES)


def test_cas_mode_lists_each_distinct_do_projection(program):
    answer = program.solve(STATE, mode="cas")
    assert answer["b1"].cas == [["fire(b1,r2)"], ["fire(b1,r2)", "move(b1,up)"]]
    assert answer["b2"].cas == [["fire(b2,r2)"], ["fire(b2,r2)", "move(b2,down)"], ["fire(b2,r2)", "move(b2,up)"]]
    assert answer["b1"].lss == ["Do fire(b1,r2)", "F fire(b1,r1)", "O fire(b1,r2)", "P fire(b1,r2)"]


def test_cas_limit_reports_incomplete(program):
    answer = program.solve(STATE, mode="cas", agents=["b2"], limit=2)
    assert len(answer["b2"].cas) == 2 and not answer["b2"].complete
    assert set(answer.agents) == {"b2"}
    everyone = program.solve(STATE, mode="cas", limit=1)
    assert set(everyone.agents) == {"b1", "b2"} and all(len(a.cas) == 1 for a in everyone.agents.values())


def test_lss_limit_counts_answers_not_models(program):
    """lss shows no choice atom: a limit of 1 is reached by one answer, whatever the models."""
    answer = program.solve(STATE, mode="lss", limit=1)
    assert all(a.feasible and a.complete for a in answer.agents.values())


def test_full_mode_includes_non_minimal_status_sets(program):
    sets = program.solve(STATE, mode="full", agents=["b1"])["b1"].status_sets
    lss = {"Do fire(b1,r2)", "F fire(b1,r1)", "O fire(b1,r2)", "P fire(b1,r2)"}
    assert all(lss <= set(s) for s in sets)
    assert sorted(lss | {"P move(b1,up)"}) in sets       # permitted but not done: feasible
    assert sorted(lss | {"F move(b1,down)"}) in sets     # an extra prohibition: feasible
    assert not any("P move(b1,down)" in s for s in sets)  # its precondition is false
    # move(b1,up) may carry {}, {F}, {P}, {P, Do} or {P, Do, O} (O => P, Do; P => not F);
    # move(b1,down) (precondition false) only {} or {F}; fire(b1,r1) is forbidden by the LSS.
    assert len(sets) == 5 * 2


def test_full_mode_refuses_politely_above_the_limit(program):
    with pytest.raises(engine.SolveLimitError, match="more than 3 feasible status sets"):
        program.solve(STATE, mode="full", agents=["b1"], max_status_sets=3)


def test_one_agents_infeasibility_does_not_hide_the_others(program):
    state = dict(STATE, civilian=[["r1"], ["r2"]])  # b1 and b2 must fire at r2, which is forbidden
    state["in_range"] = [["b1", "r1"], ["b2", "r2"]]
    answer = program.solve(state, mode="cas")
    assert not answer["b2"].feasible and answer["b2"].lss is None
    assert "clash on fire(b2,r2)" in answer["b2"].reason and "civ" in answer["b2"].reason and "must" in answer["b2"].reason
    assert answer["b1"].feasible and answer["b1"].cas == [[], ["move(b1,up)"]]


def test_joint_mode_is_one_group(program):
    answer = program.solve(STATE, mode="cas", joint=True)
    assert set(answer.agents) == {"joint"}
    # b1 has 2 CASs and b2 has 3; jointly they combine freely.
    assert len(answer["joint"].cas) == 6


def test_lss_mode_reports_feasibility(program):
    answer = program.solve(STATE, mode="lss")
    assert answer["b1"].feasible and answer["b1"].cas == []


def test_precondition_false_obligation_is_bottom():
    program = engine.load("action a(X) for p(X) requires q(X).\nnorm n: oblige a(X) when p(X).")
    answer = program.solve({"p": [["x"]]}, mode="cas")
    assert not answer["x"].feasible and "precondition is false" in answer["x"].reason


def test_definite_action_constraint_and_infeasible_explanation():
    program = engine.load(dedent("""
        action a(X) for p(X).
        action b(X) for p(X) requires q(X).
        constraint pair "a needs b": do b(X) when do a(X).
        norm n: oblige a(X) when p(X).
    """))
    answer = program.solve({"p": [["x"]]}, mode="cas")
    assert not answer["x"].feasible and answer["x"].lss is not None
    assert "pair" in answer["x"].reason
    assert program.solve({"p": [["x"]], "q": [["x"]]}, mode="cas")["x"].cas == [["a(x)", "b(x)"]]


def test_status_literals_in_bodies_chain_and_read_other_agents_from_the_state():
    program = engine.load(dedent("""
        action req(C, A) for car(C), car(A), C != A.
        action deny(A, C) for car(A), car(C), A != C.
        action ok(A, C) for car(A), car(C), A != C.
        norm selfish: oblige deny(A, C) when selfish(A), done req(C, A).
        norm polite: forbid ok(A, C) when obligatory deny(A, C).
    """))
    state = {"car": [["red"], ["green"]], "selfish": [["red"]], "done": [["req(green,red)"]]}
    answer = program.solve(state, mode="cas", agents=["red"])
    assert answer["red"].cas == [["deny(red,green)"], ["deny(red,green)", "req(red,green)"]]
    assert "F ok(red,green)" in answer["red"].lss
    # Jointly, green's request is a choice: without it red need not deny.
    joint = program.solve({"car": [["red"], ["green"]], "selfish": [["red"]]}, mode="cas", joint=True)
    assert ["req(green,red)"] not in joint["joint"].cas
    assert ["deny(red,green)", "req(green,red)"] in joint["joint"].cas


def test_invariants_are_checked_on_conc():
    program = engine.load(dedent("""
        action go(C, X) for car(C), cell(X) adds at(C, X) deletes at(C, Y) when at(C, Y).
        invariant no_collision: never at(C1, X), at(C2, X), C1 != C2.
        constraint one_go: never do go(C, X), do go(C, Y), X != Y.
    """))
    state = {"car": [["a"], ["b"]], "cell": [[1], [2]], "at": [["a", 1], ["b", 2]]}
    answer = program.solve(state, mode="cas", agents=["a"])
    assert answer["a"].cas == [[], ["go(a,1)"]]  # go(a,2) would collide with b (per-agent conc)
    colliding = dict(state, at=[["a", 1], ["b", 1]])  # already violated: condition 8 is vacuous
    assert program.solve(colliding, mode="cas", agents=["a"])["a"].cas == [[], ["go(a,1)"], ["go(a,2)"]]


def test_check_names_the_failing_condition_atom_and_norm(program):
    result = program.check(STATE, ["Do fire(b1,r1)", "P fire(b1,r1)"])
    conditions = {v.condition for v in result.violations}
    assert not result.feasible and conditions == {6}
    messages = " ".join(v.message for v in result.violations)
    assert "F fire(b1,r1) is required by civ" in messages and "O fire(b1,r2)" in messages
    result = program.check(STATE, ["Do fire(b1,r2)", "P fire(b1,r2)", "O fire(b1,r2)", "F fire(b1,r1)",
                                   "Do fire(b1,r1)", "P fire(b1,r1)"])
    assert {v.condition for v in result.violations} == {4, 7}
    ok = program.check(STATE, ["Do fire(b1,r2)", "P fire(b1,r2)", "O fire(b1,r2)", "F fire(b1,r1)"])
    assert ok.feasible and ok.violations == []


def test_check_rejects_malformed_and_mixed_status_sets(program):
    with pytest.raises(engine.StatusSetError):
        program.check(STATE, ["Maybe fire(b1,r1)"])
    with pytest.raises(engine.StatusSetError, match="mixes agents"):
        program.check(STATE, ["P fire(b1,r1)", "P fire(b2,r2)"])


def test_state_errors_are_clear(program, tmp_path):
    with pytest.raises(engine.StateError, match="not found"):
        program.solve(tmp_path / "missing.json")
    bad = tmp_path / "bad.lp"
    bad.write_text("p(X) :- q(X).\n")
    with pytest.raises(engine.StateError, match="facts only"):
        program.solve(bad)
    with pytest.raises(engine.StateError, match="not an integer"):
        program.solve({"p": [[1.5]]})
    with pytest.raises(engine.StateError, match="outside clingo's integers"):
        program.solve({"p": [[2**31]]})  # clingo would wrap it to a different number silently
    broken = tmp_path / "broken.json"
    broken.write_text("{\"p\": [[1]")
    with pytest.raises(engine.StateError, match="invalid JSON"):
        program.solve(broken)


def test_repeated_solves_reuse_the_compiled_program(program):
    first = program.compiled()
    program.solve(STATE)
    assert program.compiled() is first


def test_defined_predicates_in_invariants_are_recomputed_on_conc():
    program = engine.load(dedent("""
        define q(X) when p(X).
        action a(X) for agent(X) adds p(X).
        invariant i: never q(X), r(X).
    """))
    assert program.solve({"agent": [["x"]], "r": [["x"]]})["x"].cas == [[]]
    assert program.solve({"agent": [["x"]]})["x"].cas == [[], ["a(x)"]]


def test_anonymous_variables_in_invariants_ground_for_the_reference():
    program = engine.load(dedent("""
        action a(X) for agent(X) adds at(X, 1, 1).
        invariant one_lane: never at(C, X1, _), at(C, X2, _), X1 != X2.
    """))
    state = {"agent": [["x"]], "at": [["x", 2, 1]]}
    assert program.solve(state)["x"].cas == [[]]
    (invariant,) = program.ground(state).invariants
    assert invariant.pos == {"at(x,1,1)", "at(x,2,1)"}


def test_check_says_when_the_missing_permission_is_forbidden(program):
    result = program.check(STATE, ["Do fire(b1,r1)"])
    (three,) = [v for v in result.violations if v.condition == 3]
    assert "cannot be added" in three.message and "civ" in three.message and three.source == "civ"


def test_the_public_clingo_api_path_gives_the_same_answers(program, monkeypatch):
    """The solver reads symbols through clingo's cffi layer when it can; without it (another
    clingo build) the public API must give identical answers, explanations included."""
    from engine import solver

    bottom = {**STATE, "civilian": [["r1"], ["r2"]]}  # b1, b2: obliged to fire at a civilian
    fast = [program.solve(s, mode=m, explain=True).to_dict() for s in (STATE, bottom) for m in ("cas", "lss")]
    monkeypatch.setattr(solver, "_ffi", None)
    monkeypatch.setattr(solver, "_CACHE", {})
    plain = [program.solve(s, mode=m, explain=True).to_dict() for s in (STATE, bottom) for m in ("cas", "lss")]
    assert plain == fast
    assert "⊥" in fast[2]["agents"]["b2"]["reason"] and "must" in fast[2]["agents"]["b2"]["reason"]
    for answer in fast:
        for agent in answer["agents"].values():
            assert all(len(set(origins)) == len(origins) for origins in agent["sources"].values())


def test_a_mapping_state_gives_the_answers_of_its_fact_text(program):
    """Mappings reach clingo through its backend, texts through its parser: same answers."""
    from engine.facts import mapping_to_text

    state = {**STATE, "assigned": [["b1", "move(b1,up)"], ["b2", "say(\"hi there\")"], ["b2", "café"]], "level": [[-3], [7]],
             "flag": [[]]}
    for mode in ("cas", "lss", "full"):
        assert program.solve(state, mode=mode).to_dict() == program.solve(mapping_to_text(state), mode=mode).to_dict()


def test_obligations_that_violate_a_denial_constraint_make_the_lss_bottom():
    """Algorithm 1 checks denial action constraints on the LSS; definite ones are not its concern."""
    program = engine.load(dedent("""
        action fire(D, E) for blue(D), red(E).
        action move(D) for blue(D).
        norm must "Engage every threat": oblige fire(D, E) when blue(D), red(E), threat(E).
        constraint one_target "One target at a time": never do fire(D, E1), do fire(D, E2), E1 != E2.
        constraint escort "Move when firing": do move(D) when do fire(D, E).
    """))
    state = {"blue": [["b1"]], "red": [["r1"], ["r2"]], "threat": [["r1"], ["r2"]]}
    for mode, kwargs in [("cas", {}), ("lss", {}), ("full", {}), ("cas", {"limit": 1}), ("cas", {"joint": True})]:
        answer = next(iter(program.solve(state, mode=mode, **kwargs).agents.values()))
        assert not answer.feasible and answer.lss is None, (mode, kwargs)
        assert "⊥" in answer.reason and "one_target" in answer.reason and "escort" not in answer.reason
    one_threat = {**state, "threat": [["r1"]]}  # the definite constraint alone: feasible, LSS not ⊥
    answer = program.solve(one_threat, mode="cas")["b1"]
    assert answer.feasible and answer.cas == [["fire(b1,r1)", "move(b1)"]]


def test_which_cas_tests_single_actions_and_given_sets(program):
    """The grounding-only CAS test equals the enumeration of cas mode, for the default
    candidates (the empty set and each single action) and for explicit ones."""
    answer = program.solve(STATE, mode="cas")
    singles = program.which_cas(STATE)
    assert singles == {a: [c for c in answer[a].cas if len(c) <= 1] for a in ("b1", "b2")}
    assert singles["b1"] == [["fire(b1,r2)"]]  # obliged to engage r2: no empty set, no move alone
    given = {"b1": [["move(b1,up)", "fire(b1,r2)"], ["fire(b1,r1)"], ["fly(b1)"], []]}
    assert program.which_cas(STATE, candidates=given) == {"b1": [["fire(b1,r2)", "move(b1,up)"]]}
    assert program.which_cas(STATE, agents=["b2"]) == {"b2": singles["b2"]}
    with pytest.raises(engine.StatusSetError, match="not an action term"):
        program.which_cas(STATE, candidates={"b1": [["fire(b1,"]]})


def test_which_cas_with_status_rules_filters_the_search():
    program = engine.load(dedent("""
        action a(X) for agent(X).
        action b(X) for agent(X).
        norm n1: oblige b(X) when agent(X), done a(X).
        constraint c1: never do a(X), do b(X).
    """))
    state = {"agent": [["x"]]}
    assert program.which_cas(state) == {"x": [c for c in program.solve(state)["x"].cas if len(c) <= 1]}
    assert program.which_cas(state)["x"] == [[], ["b(x)"]]  # a(x) obliges b(x), which c1 forbids with it


def test_state_values_are_checked_even_after_the_same_rows_were_seen(program):
    """Mapping states skip conversion for values met before; a boolean (True == 1), an integer
    outside clingo's range or a numpy integer must still take the checked path."""
    import numpy as np

    base = program.solve({**STATE, "level": [[1]]}).to_dict()
    with pytest.raises(engine.StateError, match="booleans"):
        program.solve({**STATE, "level": [[True]]})
    with pytest.raises(engine.StateError, match="outside clingo's integers"):
        program.solve({**STATE, "level": [[1], [2**31]]})
    with pytest.raises(engine.StateError, match="list of arguments"):
        program.solve({**STATE, "level": ["b1"]})
    assert program.solve({**STATE, "level": [[np.int64(1)]]}).to_dict() == base
    assert program.solve({**STATE, "level": ((1,),)}).to_dict() == base


def test_the_shown_reader_reads_models_bigger_than_its_array():
    """solver.ShownReader sizes its array on the first model; later, bigger models must grow it
    and every model must read as solver.shown reads it."""
    import clingo

    from engine import solver

    control = clingo.Control(["0"])
    control.add("base", [], "n(1..12). {a(X) : n(X)} 1. b(X) :- n(X), a(Y), X <= Y. #show a/1. #show b/1.")
    control.ground([("base", [])])
    read, sizes = solver.ShownReader(), []
    with control.solve(yield_=True) as handle:
        for model in handle:
            got = read(model)
            assert sorted(got) == sorted(solver.shown(model))
            sizes.append(len(got))
    assert sizes[0] < max(sizes) and len(sizes) == 13
