"""highway.climbing: instances where the least status set is infeasible and W-A-M climbs levels.
The engine's front against an independent reference front (every CAS by the reference
``cas_enumerate``; the objectives speak of Do atoms only, so the front over CASs is the front over
status sets) and against W-A-M (Algorithm 3) on small instances."""

from __future__ import annotations

import pytest

from engine import reference as R
from engine import reference_pareto as RP
from engine.ground import parse_status
import highway as H
from highway import climbing


@pytest.fixture(scope="module")
def program():
    return climbing.program()


def engine_front(program, inst):
    answer = program.solve(inst.state, mode="front", agents=[inst.car])[inst.car]
    assert answer.feasible and answer.complete
    return answer.front


def reference_front(view, objectives) -> set[tuple]:
    vectors = {RP.utilities(objectives, {("Do", a) for a in cas}) for cas in R.cas_enumerate(view)}
    return set(RP.non_dominated(vectors))


def setup(program, cars, escorts, seed):
    inst = climbing.instance(cars, escorts, seed=seed)
    view = R.GroupView.of(program.ground(inst.state), inst.car)
    return inst, view, H.ground_objectives(inst.scenario, inst.car)


@pytest.mark.parametrize("cars, escorts, seed", [(1, 0, 0), (1, 0, 3), (1, 1, 1), (1, 1, 2)])
def test_engine_front_equals_the_reference_front(program, cars, escorts, seed) -> None:
    inst, view, objectives = setup(program, cars, escorts, seed)
    lss = R.least_status_set(view)
    assert lss is not None and not R.is_feasible(view, lss | R.derived_outside(view, lss))  # W-A-M must climb
    front = engine_front(program, inst)
    got = {RP.utilities(objectives, {parse_status(a) for a in p["status_set"]}) for p in front}
    assert got == reference_front(view, objectives)
    for p in front:  # each representative is a feasible status set that does what it must
        ss = frozenset(parse_status(a) for a in p["status_set"])
        assert R.is_feasible(view, ss)
        assert {f"req(g1,{e},go_right(g1))" for e in inst.escorts} | {"ok(g1,r1,go_left(r1))"} <= set(p["cas"])


@pytest.mark.parametrize("escorts, seed", [(0, 0), (0, 5), (1, 1)])
def test_wam_climbs_to_a_point_of_the_engine_front(program, escorts, seed) -> None:
    inst, view, objectives = setup(program, 1, escorts, seed)
    wam = RP.poss_wam(view, objectives, inst.car, time_limit=60)
    assert wam.status_set is not None
    lss = R.least_status_set(view)
    assert len(wam.status_set - lss - R.derived_outside(view, wam.status_set)) == inst.first_feasible_level
    assert wam.values in [p["objectives"] for p in engine_front(program, inst)]
    assert RP.check_poss(view, objectives, inst.car, wam.status_set).poss


def test_instance_refuses_what_it_cannot_build() -> None:
    with pytest.raises(ValueError, match="escorts"):
        climbing.instance(1, 5)
    with pytest.raises(ValueError, match="two lanes"):
        climbing.instance(1, 0, lanes=1)
