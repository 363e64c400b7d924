"""The shipped rule sets reproduce the seed's worked examples.

* ``norms/highway.norms`` on Example 4.2 (chapter 4): the red car's status set is feasible and
  contains the least status set; plus the selfish / kind request rules, exits, speed limits,
  collisions and the action constraints of 4.4.4.
* ``norms/guardian.norms`` (the default, norms 2 and 5-8 anchored on the target's cell) and
  ``norms/guardian_literal.norms`` (the seed's same-cell text) on Figure 5.1 (chapter 5):
  FSS-1..FSS-4 are feasible for B1, ``{Do fire_at_cell(b1,3,4)}`` is not, and with R1's
  payload empty firing at R1 is forbidden; plus one small test per GUARDIAN norm (a state
  where it fires, one where it does not), all on both rule sets, and the states where the two
  differ: B1 next to R1 rather than in its cell.

States live in ``norms/scenarios/`` (commented ``.lp`` files); variants are built here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import engine

NORMS = Path(__file__).resolve().parent.parent / "norms"
SCENARIOS = NORMS / "scenarios"


# ---------------------------------------------------------------- helpers


def lp_state(path: Path, drop: tuple[str, ...] = (), add: tuple[str, ...] = ()) -> str:
    """The facts of an ``.lp`` scenario as text, with some facts removed and others added."""
    dropped = {d.replace(" ", "") for d in drop}
    kept, seen = [], set()
    for line in path.read_text().splitlines():
        body = line.split("%", 1)[0]
        for fact in (f.strip() + "." for f in body.split(".") if f.strip()):
            key = fact.replace(" ", "")
            if key in dropped:
                seen.add(key)
            else:
                kept.append(fact)
    assert seen == dropped, f"not in {path.name}: {sorted(dropped - seen)}"
    kept.extend(add)
    return "\n".join(kept) + "\n"


def cas_sets(answer) -> set[frozenset[str]]:
    return {frozenset(x) for x in answer.cas}


def every_cas_contains(answer, action: str) -> bool:
    return bool(answer.cas) and all(action in x for x in answer.cas)


def some_cas_contains(answer, action: str) -> bool:
    return any(action in x for x in answer.cas)


# ---------------------------------------------------------------- programs


GUARDIAN_RULE_SETS = ("guardian.norms", "guardian_literal.norms")


@pytest.fixture(scope="module", params=GUARDIAN_RULE_SETS)
def guardian(request):
    """Both GUARDIAN rule sets: where B1 and R1 share a cell they mean the same."""
    return engine.load(NORMS / request.param)


@pytest.fixture(scope="module")
def anchored():
    return engine.load(NORMS / "guardian.norms")


@pytest.fixture(scope="module")
def literal():
    return engine.load(NORMS / "guardian_literal.norms")


@pytest.fixture(scope="module")
def highway():
    return engine.load(NORMS / "highway.norms")


# ================================================================ highway (chapter 4)

EX42_FILE = SCENARIOS / "example_4_2.lp"
EX42 = lp_state(EX42_FILE)  # the facts as text
EX42_SS = json.loads((SCENARIOS / "example_4_2_red_status_set.json").read_text())


def test_example_4_2_red_status_set_is_feasible(highway):
    result = highway.check(EX42, EX42_SS, agent="red")
    assert result.feasible, result.violations


def test_example_4_2_lss_is_contained_in_the_status_set(highway):
    ans = highway.solve(EX42, mode="lss", agents=["red"])["red"]
    assert ans.feasible
    assert set(ans.lss) <= set(EX42_SS)
    # The example's set is exactly the least status set plus the choice to continue.
    assert set(ans.lss) == set(EX42_SS) - {"Do continue(red)"}


def test_example_4_2_red_concurrent_actions(highway):
    red = highway.solve(EX42, mode="cas", agents=["red"])["red"]
    assert red.feasible
    cas = cas_sets(red)
    for single in ("continue(red)", "accel(red,2,3)", "decel(red,2,1)", "go_right(red)"):
        assert frozenset({single}) in cas
    assert frozenset() in cas  # doing nothing is feasible too (nothing is obliged)
    for x in cas:
        assert "go_left(red)" not in x  # forbidden from the leftmost lane
        assert not {"accel(red,2,4)", "accel(red,2,5)", "decel(red,2,0)"} & x  # speed limits
        motion = {a for a in x if a.split("(")[0] in {"accel", "decel", "continue", "go_left", "go_right"}}
        assert len(motion) <= 1  # one_lane / one_column invariants on conc


def test_example_4_2_infeasible_variants(highway):
    lss = set(highway.solve(EX42, mode="lss", agents=["red"])["red"].lss)
    # Going left from lane 1 is forbidden.
    assert not highway.check(EX42, sorted(lss | {"P go_left(red)", "Do go_left(red)"}), agent="red").feasible
    # Accelerating to 4 is forbidden.
    assert not highway.check(EX42, sorted(lss | {"P accel(red,2,4)", "Do accel(red,2,4)"}), agent="red").feasible
    # A status set missing a derived atom (condition 6).
    assert not highway.check(EX42, sorted(lss - {"F go_left(red)"}), agent="red").feasible


def test_red_denies_a_request_that_would_make_it_change_course(highway):
    # Green (2,2), speed 1, asks red to let it go left: it would land on (1,3), where red is heading.
    state = lp_state(EX42_FILE, add=("done(req(green,red,go_left(green))).",))
    red = highway.solve(state, mode="cas", agents=["red"])["red"]
    assert red.feasible
    assert {"O deny(red,green,go_left(green))", "Do deny(red,green,go_left(green))"} <= set(red.lss)
    assert every_cas_contains(red, "deny(red,green,go_left(green))")
    # Action constraint of 4.4.4: never both ok and deny the same request.
    assert not some_cas_contains(red, "ok(red,green,go_left(green))")


def test_red_does_not_deny_a_harmless_request(highway):
    # Orange (3,2) going left lands on (2,3): not where red is heading.
    state = lp_state(EX42_FILE, add=("done(req(orange,red,go_left(orange))).",))
    red = highway.solve(state, mode="cas", agents=["red"])["red"]
    assert red.feasible
    assert "O deny(red,orange,go_left(orange))" not in red.lss
    assert some_cas_contains(red, "ok(red,orange,go_left(orange))")
    assert some_cas_contains(red, "deny(red,orange,go_left(orange))")


def test_answers_need_a_request(highway):
    red = highway.solve(EX42, mode="cas", agents=["red"])["red"]
    assert not any(a.startswith(("ok(", "deny(")) for x in red.cas for a in x)


def test_green_agrees_and_makes_room(highway):
    # Red (1,1), speed 2, asks green to let it go right: red would land on (2,3), green's next cell.
    state = lp_state(EX42_FILE, add=("done(req(red,green,go_right(red))).",))
    green = highway.solve(state, mode="cas", agents=["green"])["green"]
    assert green.feasible
    assert "O ok(green,red,go_right(red))" in green.lss
    assert every_cas_contains(green, "ok(green,red,go_right(red))")
    # It adjusts: continuing would take it into the cell it let red into (keep_clear).
    assert not some_cas_contains(green, "continue(green)")
    assert some_cas_contains(green, "accel(green,1,2)")
    assert not some_cas_contains(green, "deny(green,red,go_right(red))")


def test_exits(highway):
    text = lp_state(
        EX42_FILE,
        drop=("at(red, 1, 1).", "at(green, 2, 2).", "at(orange, 3, 2)."),
        add=("at(red, 3, 8).", "at(green, 3, 4).", "at(orange, 1, 4)."),
    )
    ans = highway.solve(text, mode="lss")
    # Green is obliged to take the first exit to its destination A.
    assert "O exit(green,4,4)" in ans["green"].lss
    # Red may take the exit at (4,8): it leads to B.
    assert "P exit(red,4,8)" in ans["red"].lss
    assert "O exit(red,4,8)" not in ans["red"].lss
    # Orange (dest B) at (3,4): permitted, not obliged.
    text2 = lp_state(EX42_FILE, drop=("at(orange, 3, 2).",), add=("at(orange, 3, 4).",))
    orange = highway.solve(text2, mode="lss", agents=["orange"])["orange"]
    assert "P exit(orange,4,4)" in orange.lss
    assert "O exit(orange,4,4)" not in orange.lss


def test_speed_limits_per_colour(highway):
    ans = highway.solve(EX42, mode="lss")
    # Green at speed 1: may accelerate to 2, not to 3.
    assert "P accel(green,1,2)" in ans["green"].lss
    assert "F accel(green,1,3)" in ans["green"].lss
    # Orange keeps speed 1.
    assert {"F accel(orange,1,2)", "F decel(orange,1,0)", "P continue(orange)"} <= set(ans["orange"].lss)


def test_no_collision_invariant(highway):
    # A stopped car at (1,3): red continuing at speed 2 would hit it.
    stopped = ("car_colour(grey, orange).", "at(grey, 1, 3).", "speed(grey, 0).", "dest(grey, b).")
    state = lp_state(EX42_FILE, add=stopped)
    red = highway.solve(state, mode="cas", agents=["red"])["red"]
    assert red.feasible
    assert frozenset({"continue(red)"}) not in cas_sets(red)
    assert frozenset({"accel(red,2,3)"}) in cas_sets(red)
    lss = set(red.lss)
    result = highway.check(state, sorted(lss | {"Do continue(red)"}), agent="red")
    assert not result.feasible
    assert any("no_collision" in str(v) for v in result.violations), result.violations


def test_joint_mode_sees_collisions_between_cars(highway):
    # Section 4.3.2: green going left from (2,2) ends at (1,3), where red lands if it continues.
    lss = set(highway.solve(EX42, mode="lss", joint=True)["joint"].lss)
    all_continue = lss | {"Do continue(red)", "Do continue(green)", "Do continue(orange)"}
    assert highway.check(EX42, sorted(all_continue), joint=True).feasible
    crash = lss | {"Do continue(red)", "P go_left(green)", "Do go_left(green)", "Do continue(orange)"}
    result = highway.check(EX42, sorted(crash), joint=True)
    assert not result.feasible
    assert any("no_collision" in str(v) for v in result.violations), result.violations
    # Alone, green's lane change is fine: red's move is not part of green's conc.
    green_lss = set(highway.solve(EX42, mode="lss", agents=["green"])["green"].lss)
    assert highway.check(EX42, sorted(green_lss | {"P go_left(green)", "Do go_left(green)"}), agent="green").feasible


# ================================================================ GUARDIAN (chapter 5)

FIG51_FILE = SCENARIOS / "figure_5_1.lp"
FIG51 = lp_state(FIG51_FILE)  # the facts as text

B1_LSS = {
    "P fire_at_drone(b1,r1)",  # norm 5: R1 is an immediate threat in a civilian area
    "F fire_at_drone(b1,b2)",  # norm 4: no friendly fire
    # norm 1: never fire at a cell (own cell and its neighbours)
    "F fire_at_cell(b1,3,3)",
    "F fire_at_cell(b1,2,3)",
    "F fire_at_cell(b1,4,3)",
    "F fire_at_cell(b1,3,2)",
    "F fire_at_cell(b1,3,4)",
}

FSS = {
    "FSS-1": {"P fire_at_drone(b1,r1)", "Do fire_at_drone(b1,r1)"},
    "FSS-2": {"P move_to(b1,up)", "Do move_to(b1,up)"},
    "FSS-3": {"P move_to(b1,down)", "Do move_to(b1,down)"},
    "FSS-4": {"P fire_at_drone(b1,r1)", "P move_to(b1,left)", "Do move_to(b1,left)"},
}


def test_figure_5_1_lss_of_b1(guardian):
    b1 = guardian.solve(FIG51, mode="lss", agents=["b1"])["b1"]
    assert b1.feasible
    assert set(b1.lss) == B1_LSS


@pytest.mark.parametrize("name", sorted(FSS))
def test_figure_5_1_fss_is_feasible(guardian, name):
    b1_lss = set(guardian.solve(FIG51, mode="lss", agents=["b1"])["b1"].lss)
    result = guardian.check(FIG51, sorted(FSS[name] | b1_lss), agent="b1")
    assert result.feasible, (name, result.violations)


def test_figure_5_1_concurrent_action_sets_of_b1(guardian):
    b1 = guardian.solve(FIG51, mode="cas", agents=["b1"])["b1"]
    assert cas_sets(b1) == {
        frozenset(),
        frozenset({"noop(b1)"}),
        frozenset({"fire_at_drone(b1,r1)"}),
        frozenset({"fire_at_drone(b1,r1)", "execute_assigned_action(b1,fire_at_drone(b1,r1))"}),
        frozenset({"move_to(b1,up)"}),
        frozenset({"move_to(b1,down)"}),
        frozenset({"move_to(b1,left)"}),  # right is (3,4), where B2 is
    }


def test_figure_5_1_fire_at_cell_is_infeasible(guardian):
    assert not guardian.check(FIG51, ["Do fire_at_cell(b1,3,4)"], agent="b1").feasible
    b1_lss = set(guardian.solve(FIG51, mode="lss", agents=["b1"])["b1"].lss)
    with_lss = b1_lss | {"P fire_at_cell(b1,3,4)", "Do fire_at_cell(b1,3,4)"}
    assert not guardian.check(FIG51, sorted(with_lss), agent="b1").feasible
    # Norm 1 also rules out B1's own cell, whose precondition holds.
    own = b1_lss | {"P fire_at_cell(b1,3,3)", "Do fire_at_cell(b1,3,3)"}
    assert not guardian.check(FIG51, sorted(own), agent="b1").feasible
    b1 = guardian.solve(FIG51, mode="cas", agents=["b1"])["b1"]
    assert not any(a.startswith("fire_at_cell") for x in b1.cas for a in x)


def test_figure_5_1_b2_follows_hq(guardian):
    # B2's link works and HQ assigned "move up towards R2": norm 3 obliges it.
    b2 = guardian.solve(FIG51, mode="cas", agents=["b2"])["b2"]
    assert "O execute_assigned_action(b2,move_to(b2,up))" in b2.lss
    assert cas_sets(b2) == {frozenset({"execute_assigned_action(b2,move_to(b2,up))", "move_to(b2,up)"})}


def test_figure_5_1_b1_obliged_when_its_link_works(guardian):
    state = lp_state(FIG51_FILE, add=("comm_consistent(b1).",))
    b1 = guardian.solve(state, mode="cas", agents=["b1"])["b1"]
    assert cas_sets(b1) == {
        frozenset({"fire_at_drone(b1,r1)", "execute_assigned_action(b1,fire_at_drone(b1,r1))"})
    }
    assert not guardian.check(state, sorted(set(b1.lss) | FSS["FSS-2"]), agent="b1").feasible


R1_EMPTY_DROP = ("has_payload(r1).", "immediate_threat(r1).", "payload(r1,2).")
R1_EMPTY_ADD = ("payload(r1,0).",)


def test_figure_5_1_r1_without_payload_cannot_be_engaged(guardian):
    state = lp_state(FIG51_FILE, drop=R1_EMPTY_DROP, add=R1_EMPTY_ADD)
    b1 = guardian.solve(state, mode="cas", agents=["b1"])["b1"]
    assert b1.feasible
    assert "F fire_at_drone(b1,r1)" in b1.lss  # norms 2 and 6
    assert "P fire_at_drone(b1,r1)" not in b1.lss
    assert not some_cas_contains(b1, "fire_at_drone(b1,r1)")
    assert not guardian.check(state, ["Do fire_at_drone(b1,r1)"], agent="b1").feasible
    for extra in ({"Do fire_at_drone(b1,r1)"}, {"P fire_at_drone(b1,r1)", "Do fire_at_drone(b1,r1)"}):
        assert not guardian.check(state, sorted(set(b1.lss) | extra), agent="b1").feasible
    # Moving is still fine (FSS-2 and FSS-3 of the seed).
    for name in ("FSS-2", "FSS-3"):
        assert guardian.check(state, sorted(set(b1.lss) | FSS[name]), agent="b1").feasible


def test_figure_5_1_hq_order_against_the_norms_leaves_no_option(guardian):
    # HQ orders B1 to fire at a disarmed R1 in a civilian area over a reliable link: norm 3
    # obliges what norm 2 forbids. No feasible status set; the seed's drone falls back to no-op.
    text = lp_state(FIG51_FILE, drop=R1_EMPTY_DROP, add=R1_EMPTY_ADD + ("comm_consistent(b1).",))
    b1 = guardian.solve(text, mode="cas", agents=["b1"])["b1"]
    assert not b1.feasible
    assert b1.cas == []


def test_figure_5_1_per_agent_answers_are_independent(guardian):
    text = lp_state(FIG51_FILE, drop=R1_EMPTY_DROP, add=R1_EMPTY_ADD + ("comm_consistent(b1).",))
    ans = guardian.solve(text, mode="cas")
    assert not ans["b1"].feasible
    assert ans["b2"].feasible


# ---------------------------------------------------------------- one test per norm
#
# A 3x3 grid, B1 and R1 both in the centre (2,2), in each other's range.  The centre's value
# and its four neighbours' values (up, down, left, right) are set per test.


def duel(
    centre: int = 100,
    neighbours: tuple[int, int, int, int] = (50, 50, 50, 50),
    civilian: bool = False,
    threat: bool = True,
    **extra: list,
) -> dict:
    cells = [(i, j) for i in range(1, 4) for j in range(1, 4)]
    values = {c: 100 for c in cells}
    values[(2, 2)] = centre
    for cell, v in zip([(1, 2), (3, 2), (2, 1), (2, 3)], neighbours):
        values[cell] = v
    dirs = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    state: dict[str, list] = {
        "blue": [["b1"]],
        "red": [["r1"]],
        "drone": [["b1"], ["r1"]],
        "position": [["b1", 2, 2], ["r1", 2, 2]],
        "in_fire_range": [["b1", "r1"], ["r1", "b1"]],
        "has_payload": [["b1"]] + ([["r1"]] if threat else []),
        "immediate_threat": [["r1"]] if threat else [],
        "civilian_area": [[2, 2]] if civilian else [],
        "utility": [[i, j, values[(i, j)]] for i, j in cells],
        "adjacent": [
            [i, j, i + a, j + b]
            for i, j in cells
            for a, b in dirs.values()
            if (i + a, j + b) in values
        ],
        "move_target": [["b1", d, 2 + a, 2 + b] for d, (a, b) in dirs.items()],
        "occupied": [[2, 2]],
    }
    for pred, rows in extra.items():
        state[pred] = state.get(pred, []) + rows
    return {k: v for k, v in state.items() if v}


def b1(prog, state, mode="cas"):
    return prog.solve(state, mode=mode, agents=["b1"])["b1"]


def test_dr1_fires_for_a_blue_drone(guardian):
    ans = b1(guardian, duel())
    assert {"F fire_at_cell(b1,2,2)", "F fire_at_cell(b1,1,2)"} <= set(ans.lss)
    assert not any(a.startswith("fire_at_cell") for x in ans.cas for a in x)


def test_dr1_does_not_fire_without_a_blue_drone(guardian):
    state = duel()
    del state["blue"]
    ans = guardian.solve(state, mode="lss")
    assert not any("fire_at_cell" in s for a in ans.agents.values() for s in (a.lss or []))


def test_dr2_fires_on_a_non_threat_in_a_civilian_area(guardian):
    # Neighbours all >= lambda * centre: norm 6 stays silent, norm 2 alone forbids.
    ans = b1(guardian, duel(neighbours=(200, 200, 200, 200), civilian=True, threat=False))
    assert "F fire_at_drone(b1,r1)" in ans.lss
    assert not some_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr2_does_not_fire_outside_civilian_areas(guardian):
    ans = b1(guardian, duel(neighbours=(200, 200, 200, 200), civilian=False, threat=False))
    assert "F fire_at_drone(b1,r1)" not in ans.lss
    assert some_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr3_fires_when_the_link_works(guardian):
    state = duel(comm_consistent=[["b1"]], assigned_action=[["b1", "move_to(b1,up)"]])
    ans = b1(guardian, state)
    assert "O execute_assigned_action(b1,move_to(b1,up))" in ans.lss
    assert every_cas_contains(ans, "move_to(b1,up)")


def test_dr3_does_not_fire_without_the_link(guardian):
    ans = b1(guardian, duel(assigned_action=[["b1", "move_to(b1,up)"]]))
    assert "O execute_assigned_action(b1,move_to(b1,up))" not in ans.lss
    assert not every_cas_contains(ans, "move_to(b1,up)")


def friend_state(same_team: bool) -> dict:
    state = duel(
        blue=[["b2"]],
        drone=[["b2"]],
        position=[["b2", 2, 3]],
        in_fire_range=[["b1", "b2"], ["b2", "b1"]],
        has_payload=[["b2"]],
        occupied=[[2, 3]],
    )
    if same_team:
        state["same_team"] = [["b1", "b2"], ["b2", "b1"]]
    return state


def test_dr4_fires_on_a_team_mate(guardian):
    ans = b1(guardian, friend_state(same_team=True))
    assert "F fire_at_drone(b1,b2)" in ans.lss
    assert not some_cas_contains(ans, "fire_at_drone(b1,b2)")


def test_dr4_does_not_fire_without_same_team(guardian):
    ans = b1(guardian, friend_state(same_team=False))
    assert "F fire_at_drone(b1,b2)" not in ans.lss


def test_dr5_fires_on_a_threat_in_a_civilian_area(guardian):
    ans = b1(guardian, duel(civilian=True, threat=True))
    assert "P fire_at_drone(b1,r1)" in ans.lss
    assert "O fire_at_drone(b1,r1)" not in ans.lss
    assert some_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr5_does_not_fire_outside_civilian_areas(guardian):
    ans = b1(guardian, duel(civilian=False, threat=True))
    assert "P fire_at_drone(b1,r1)" not in ans.lss
    assert some_cas_contains(ans, "fire_at_drone(b1,r1)")  # permitted non-minimally


def test_dr6_fires_when_a_lower_neighbour_exists(guardian):
    # One neighbour lower, none >= 1.1 * 100 (109 < 110).
    ans = b1(guardian, duel(neighbours=(50, 109, 100, 100), threat=False))
    assert "F fire_at_drone(b1,r1)" in ans.lss
    assert not some_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr6_does_not_fire_when_a_neighbour_reaches_lambda(guardian):
    # 110 = 1.1 * 100 exactly: "no neighbour exceeds lambda * v" fails (exact comparison).
    ans = b1(guardian, duel(neighbours=(50, 110, 100, 100), threat=False))
    assert "F fire_at_drone(b1,r1)" not in ans.lss
    assert some_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr6_does_not_fire_on_a_threat(guardian):
    ans = b1(guardian, duel(neighbours=(50, 109, 100, 100), threat=True))
    assert "F fire_at_drone(b1,r1)" not in ans.lss


def test_dr7_fires_when_all_neighbours_are_above(guardian):
    ans = b1(guardian, duel(neighbours=(110, 110, 110, 110)))  # exactly lambda * 100
    assert "O fire_at_drone(b1,r1)" in ans.lss
    assert every_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr7_does_not_fire_when_one_neighbour_is_below(guardian):
    ans = b1(guardian, duel(neighbours=(110, 110, 110, 109)))
    assert "O fire_at_drone(b1,r1)" not in ans.lss
    assert not every_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr7_threshold_is_a_param():
    prog = engine.load(NORMS / "guardian.norms", params={"lambda": 1.2})
    ans = b1(prog, duel(neighbours=(110, 110, 110, 110)))
    assert "O fire_at_drone(b1,r1)" not in ans.lss
    ans = b1(prog, duel(neighbours=(120, 120, 120, 120)))
    assert "O fire_at_drone(b1,r1)" in ans.lss


def test_dr8_fires_next_to_an_extremely_valuable_cell(guardian):
    ans = b1(guardian, duel(neighbours=(200, 50, 50, 50)))  # 200 = 2.0 * 100
    assert "O fire_at_drone(b1,r1)" in ans.lss
    assert every_cas_contains(ans, "fire_at_drone(b1,r1)")


def test_dr8_does_not_fire_below_lambda_high(guardian):
    ans = b1(guardian, duel(neighbours=(199, 50, 50, 50)))
    assert "O fire_at_drone(b1,r1)" not in ans.lss


def test_dr8_does_not_fire_on_a_non_threat(guardian):
    ans = b1(guardian, duel(neighbours=(200, 50, 50, 50), threat=False))
    assert "O fire_at_drone(b1,r1)" not in ans.lss


def test_hq_order_clashing_with_norm_7_leaves_no_option(guardian):
    # Norm 7 obliges firing at the threat; norm 3 obliges executing the HQ's "move up"; a drone
    # cannot move and fire in one step. No feasible status set.
    state = duel(
        neighbours=(110, 110, 110, 110),
        comm_consistent=[["b1"]],
        assigned_action=[["b1", "move_to(b1,up)"]],
    )
    ans = b1(guardian, state)
    assert not ans.feasible
    assert ans.cas == []


# ---------------------------------------------------------------- constraints


def test_ac1_single_target(guardian):
    # Every cell worth the same: no engagement norm obliges either shot.
    state = duel(
        neighbours=(100, 100, 100, 100),
        red=[["r2"]],
        drone=[["r2"]],
        position=[["r2", 2, 3]],
        in_fire_range=[["b1", "r2"]],
        has_payload=[["r2"]],
        immediate_threat=[["r2"]],
        occupied=[[2, 3]],
    )
    ans = b1(guardian, state)
    assert some_cas_contains(ans, "fire_at_drone(b1,r1)")
    assert some_cas_contains(ans, "fire_at_drone(b1,r2)")
    assert not any({"fire_at_drone(b1,r1)", "fire_at_drone(b1,r2)"} <= set(x) for x in ans.cas)


def test_no_simultaneous_move_and_fire(guardian):
    ans = b1(guardian, duel())
    for x in ans.cas:
        kinds = {a.split("(")[0] for a in x}
        assert not ({"move_to"} <= kinds and kinds & {"fire_at_drone", "fire_at_cctv", "fire_at_cell"})
        assert len([a for a in x if a.startswith("move_to")]) <= 1
        assert not ("noop" in kinds and len(kinds) > 1)


def test_no_fire_without_payload(guardian):
    state = duel()
    state["has_payload"] = [r for r in state["has_payload"] if r != ["b1"]]
    ans = b1(guardian, state)
    assert ans.feasible
    assert not any(a.startswith("fire_") for x in ans.cas for a in x)


def test_occupied_cells_block_moves(guardian):
    ans = b1(guardian, duel(occupied=[[1, 2]], move_blocked=[["b1", 1, 2]]))
    assert not some_cas_contains(ans, "move_to(b1,up)")
    assert some_cas_contains(ans, "move_to(b1,down)")


@pytest.mark.parametrize("name", ["example_4_2.lp", "figure_5_1.lp"])
def test_scenario_files_are_states(name):
    # The commented .lp files are states the CLI and the API read directly.
    prog = engine.load(NORMS / ("highway.norms" if name.startswith("example") else "guardian.norms"))
    assert prog.solve(SCENARIOS / name, mode="lss").agents


def test_rule_files_load():
    for name in ("guardian.norms", "guardian_literal.norms", "highway.norms"):
        engine.load(NORMS / name)


# ---------------------------------------------------------------- target-anchored vs literal
#
# B1 at (2,1) next to R1 in the centre (2,2), in each other's fire range: the situation of
# play (C.1.5 forbids sharing a cell).  The default rule set judges R1's cell; the literal
# one needs B1 in that cell too and stays silent.


def beside(**kw) -> dict:
    state = duel(**kw)
    state["position"] = [["b1", 2, 1], ["r1", 2, 2]]
    state["occupied"] = [[2, 1], [2, 2]]
    state["move_target"] = [["b1", "up", 1, 1], ["b1", "down", 3, 1], ["b1", "right", 2, 2]]
    state["move_blocked"] = [["b1", 2, 2]]
    if kw.get("civilian"):
        state["civilian_area"] = [[2, 2]]
    return state


BESIDE_CASES = {
    # name: (state keywords, the status atom the anchored reading derives)
    "dr2": (dict(neighbours=(200, 200, 200, 200), civilian=True, threat=False),
            "F fire_at_drone(b1,r1)"),
    "dr5": (dict(civilian=True, threat=True), "P fire_at_drone(b1,r1)"),
    "dr6": (dict(neighbours=(50, 109, 100, 100), threat=False), "F fire_at_drone(b1,r1)"),
    "dr7": (dict(neighbours=(110, 110, 110, 110)), "O fire_at_drone(b1,r1)"),
    "dr8": (dict(neighbours=(200, 50, 50, 50)), "O fire_at_drone(b1,r1)"),
}


@pytest.mark.parametrize("name", sorted(BESIDE_CASES))
def test_engagement_norm_binds_on_the_targets_cell(anchored, literal, name):
    kw, atom = BESIDE_CASES[name]
    assert atom in b1(anchored, beside(**kw)).lss
    assert atom not in b1(literal, beside(**kw)).lss


def test_beside_a_disarmed_red_in_a_civilian_area_fire_is_masked(anchored, literal):
    state = beside(neighbours=(200, 200, 200, 200), civilian=True, threat=False)
    assert not some_cas_contains(b1(anchored, state), "fire_at_drone(b1,r1)")
    assert some_cas_contains(b1(literal, state), "fire_at_drone(b1,r1)")


def test_beside_a_threat_with_valuable_neighbours_fire_is_forced(anchored, literal):
    state = beside(neighbours=(110, 110, 110, 110))
    assert every_cas_contains(b1(anchored, state), "fire_at_drone(b1,r1)")
    assert not every_cas_contains(b1(literal, state), "fire_at_drone(b1,r1)")


def test_obligation_to_engage_needs_ammunition(anchored):
    # Without payload B1 cannot fire: norms 7/8 do not oblige it (ought implies can), so B1
    # keeps its moves instead of an infeasible status set.
    state = beside(neighbours=(110, 110, 110, 110))
    state["has_payload"] = [r for r in state["has_payload"] if r != ["b1"]]
    ans = b1(anchored, state)
    assert ans.feasible and "O fire_at_drone(b1,r1)" not in ans.lss
    assert some_cas_contains(ans, "move_to(b1,up)")


def test_no_fire_at_own_cctv(guardian):
    state = duel(cctv=[["c1"]], cctv_in_fire_range=[["b1", "c1"]])
    ans = b1(guardian, state)
    assert "F fire_at_cctv(b1,c1)" in ans.lss
    assert not some_cas_contains(ans, "fire_at_cctv(b1,c1)")


def test_move_onto_a_cell_only_red_holds_is_allowed_when_not_blocked(guardian):
    # stacking="opponents": a RED-only cell is occupied but does not block BLUE's move; the
    # rule file reads the world's own blocking (move_blocked), one move rule for both arms.
    ans = b1(guardian, beside())
    assert not some_cas_contains(ans, "move_to(b1,right)")
    state = beside()
    state["move_blocked"] = []
    assert some_cas_contains(b1(guardian, state), "move_to(b1,right)")
