"""The highway testbed (highway/, norms/highway_objectives.norms): the Table 4.1 generator, conc
steps, rendering, the reference algorithms on ``Program.ground`` with the plain-Python objectives
against the engine, the ``guardian highway`` subcommand."""

from __future__ import annotations

import argparse
import io
import random

import pytest

import engine
from engine import reference as R
from engine import reference_pareto as RP
import highway as H
from engine.ground import format_status, parse_status


@pytest.fixture(scope="module")
def program():
    return engine.load(H.OBJECTIVES)


# ------------------------------------------------------------------ generator (Table 4.1)


@pytest.mark.parametrize("kw", [dict(), dict(red=30), dict(green=1), dict(lanes=10), dict(length=40),
                                dict(length=100), dict(orange=20, lanes=8)])
def test_generator_follows_section_4_7(kw) -> None:
    params = dict(H.DEFAULTS) | kw
    sc = H.generate(**params, seed=3)
    cars = list(sc.cars.values())
    for colour in H.COLOURS:
        assert sum(c.colour == colour for c in cars) == params[colour]
    assert len({(c.lane, c.col) for c in cars}) == len(cars)  # two cars are not in the same cell
    assert all(1 <= c.col <= 9 and 1 <= c.lane <= params["lanes"] for c in cars)  # before the 10th cell
    assert all(c.speed in H.SPEEDS[c.colour] for c in cars)
    assert all(c.dest in H.DESTINATIONS for c in cars)
    assert sorted(sc.exits) == list(range(10, params["length"] + 1, 10))  # a tenth of the length
    assert len(sc.exits) == params["length"] // 10
    assert set().union(*sc.exits.values()) == set(H.DESTINATIONS)  # every destination reachable


def test_generator_is_seeded_and_validates() -> None:
    assert H.generate(seed=5).state() == H.generate(seed=5).state()
    assert H.generate(seed=5).state() != H.generate(seed=6).state()
    with pytest.raises(ValueError):
        H.generate(red=30, green=30, orange=30, lanes=6)  # 90 cars, 54 cells before cell 10


def test_state_mapping_vocabulary() -> None:
    sc = H.generate(1, 1, 1, lanes=3, length=20, seed=0)
    st = sc.state()
    assert set(st) == {"car_colour", "at", "speed", "dest", "exit_at", "lanes"}
    assert st["lanes"] == [[3]] and len(st["at"]) == 3
    sc.messages = ["req(r1,g1,go_left(r1))"]
    assert sc.state()["done"] == [["req(r1,g1,go_left(r1))"]]


# ------------------------------------------------------------------ step and render


def small() -> H.Scenario:
    cars = {"r1": H.Car("r1", "red", 1, 1, 2, "a"), "g1": H.Car("g1", "green", 2, 1, 1, "a"),
            "o1": H.Car("o1", "orange", 3, 10, 1, "a")}
    return H.Scenario(lanes=3, length=20, cars=cars, exits={10: ("a",), 20: ("b", "c", "d", "e")})


def test_step_inertia_motion_exit_and_messages() -> None:
    sc = small()
    nxt = H.step(sc, {"r1": ["accel(r1,2,3)"], "g1": ["req(g1,r1,go_left(g1))"], "o1": ["exit(o1,4,10)"]})
    assert (nxt.cars["r1"].col, nxt.cars["r1"].speed) == (4, 3)
    assert (nxt.cars["g1"].lane, nxt.cars["g1"].col) == (2, 2)  # no motion: inertia
    assert "o1" not in nxt.cars and nxt.exited["o1"] == (1, True)
    assert nxt.messages == ["req(g1,r1,go_left(g1))"]
    assert sc.cars["r1"].col == 1  # the input is not changed


def test_step_never_puts_two_cars_in_one_cell() -> None:
    sc = small()
    # r1 would land on (2, 3): g1 goes there too by accelerating to 2
    nxt = H.step(sc, {"r1": ["go_right(r1)"], "g1": ["accel(g1,1,2)"]})
    cells = [(c.lane, c.col) for c in nxt.cars.values()]
    assert len(cells) == len(set(cells)) and nxt.collisions_avoided >= 1
    rng = random.Random(0)
    sc = H.generate(10, 10, 10, 6, 40, seed=1)
    for _ in range(5):
        choice = {n: [rng.choice([f"continue({n})", f"go_left({n})", f"go_right({n})"])] for n in sc.cars}
        sc = H.step(sc, choice)
        cells = [(c.lane, c.col) for c in sc.cars.values()]
        assert len(cells) == len(set(cells))


def test_render() -> None:
    text = H.render(small())
    rows = text.splitlines()
    assert len(rows) == 2 + 3 + 1 + 1  # header, ruler, 3 lanes, exit lane, exit list
    assert rows[2].split()[1][0] == "R" and "E" in rows[5] and "10->A" in rows[-1]


# ------------------------------------------------------------------ ground programs vs the engine


def scenarios():
    for seed in range(3):
        sc = H.generate(2, 2, 2, lanes=3, length=30, seed=seed)
        cars = sorted(sc.cars)
        rng = random.Random(seed)
        sc.messages = sorted({f"req({a},{b},{rng.choice(['go_left', 'go_right'])}({a}))"
                              for a in cars for b in cars if a != b and rng.random() < 0.3})
        yield sc


def test_reference_on_program_ground_agrees_with_the_engine(program) -> None:
    """The reference algorithms on ``Program.ground`` (what the benchmark gives them) answer as
    the engine's clingo path does: the same LSS, the same feasibility of random closures."""
    rng = random.Random(7)
    checked = 0
    for sc in scenarios():
        st = sc.state()
        lss_all = program.solve(st, mode="lss")
        gp = program.ground(st)
        for car in sorted(sc.cars):
            v = R.GroupView.of(gp, car)
            lss = R.least_status_set(v)
            assert (None if lss is None else sorted(format_status(a) for a in lss)) == lss_all[car].lss
            if lss is None:
                continue
            acts = sorted(v.actions)
            for _ in range(4):
                c = R.closure(v, lss | {("Do", a) for a in rng.sample(acts, rng.choice([1, 2]))})
                if c is None:
                    continue
                got = program.check(st, [format_status(a) for a in c], agent=car).feasible
                assert R.is_feasible(v, c) == got
                checked += 1
    assert checked > 10


def test_ground_objectives_agree_with_the_engine(program) -> None:
    """LSP, EMP, CSP values of single-motion closures, reference vs the engine's check-poss."""
    compared = 0
    for seed in range(4):
        sc = H.generate(1, 1, 1, lanes=3, length=30, seed=seed)
        # put cars near exits to reach the EMP / CSP branches
        for i, car in enumerate(sc.cars.values()):
            car.col = 6 + 2 * i
        st = sc.state()
        gp = program.ground(st)
        for car in sorted(sc.cars):
            objs = H.ground_objectives(sc, car)
            lss = R.least_status_set(gp, car)
            if lss is None:
                continue
            own = R.GroupView.of(gp, car).actions
            for a in sorted(x for x in own if x.split("(")[0] in H.MOTIONS and x in gp.pre):
                c = R.closure(gp, lss | {("Do", a)}, car)
                if c is None or not R.is_feasible(gp, c, car):
                    continue
                engine_values = program.check_poss(st, [format_status(s) for s in c], agent=car).objectives
                assert RP.values(objs, c) == engine_values, (car, a)
                compared += 1
    assert compared > 10


def test_objectives_are_anti_monotonic() -> None:
    sc = H.generate(seed=0)
    for car in list(sc.cars)[:5]:
        for o in H.ground_objectives(sc, car):
            m = RP.monotonicity(o)
            assert m.weakly_anti_monotonic and m.strongly_anti_monotonic
            assert RP.monotonicity(RP.flip(o)).strongly_monotonic


def test_reference_and_engine_poss_agree(program) -> None:
    sc = H.generate(1, 1, 1, lanes=3, length=30, seed=2)
    answer = program.solve(sc.state(), mode="poss")
    gp = program.ground(sc.state())
    for car in sc.cars:
        r = RP.poss_wam(gp, H.ground_objectives(sc, car), car, time_limit=5)
        if r.status_set is None:
            assert not answer[car].feasible
            continue
        assert answer[car].poss["objectives"] == r.values
        engine_ss = frozenset(parse_status(a) for a in answer[car].poss["status_set"])
        assert RP.check_poss(gp, H.ground_objectives(sc, car), car, engine_ss).poss


# ------------------------------------------------------------------ the subcommand


def test_register_and_run() -> None:
    parser = argparse.ArgumentParser()
    H.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["highway", "--cars", "1", "--lanes", "3", "--length", "20", "--steps", "2"])
    assert (args.cars, args.lanes, args.length, args.steps) == (1, 3, 20, 2)
    out = io.StringIO()
    sc = H.run(H.generate(1, 1, 1, 3, 20, seed=0), 2, out=out)
    text = out.getvalue()
    assert sc.tick == 2 and "tick 2" in text and "engine poss" in text and "lsp=" in text


def test_guardian_cli_has_highway_when_wired() -> None:
    from engine import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert "highway" in sub.choices
    assert cli.main(["highway", "--cars", "1", "--lanes", "3", "--length", "20", "--steps", "1"]) == 0
