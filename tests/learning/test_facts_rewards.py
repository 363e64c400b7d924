"""State facts, rewards and metrics."""

from __future__ import annotations

import numpy as np
import pytest

from learning.facts import PREDICATES, action_term, facts_to_text, state_facts
from learning.metrics import city_protection
from learning.rewards import RewardConfig, danger, responsibility, step_rewards
from learning.world import Action


def test_state_facts_vocabulary(world_factory):
    w = world_factory({"b1": (0, 0), "b2": (0, 1), "r1": (1, 1), "r2": (6, 6)},
                      cctvs={"c1": (1, 0)})
    w.civilian[1, 1] = True
    w.values[0, 1] = 12.345
    w.by_id["r2"].payload = 0
    w.comm["b2"] = False
    f = state_facts(w, {"b1": "move_to(b1,down)", "b2": Action("fire_drone", "r1")})
    assert set(f) == set(PREDICATES)
    assert ("b1",) in f["blue"] and ("r1",) in f["red"] and len(f["drone"]) == 4
    assert ("b1", 1, 1) in f["position"]  # 1-based
    assert ("b1", "r1") in f["in_fire_range"] and ("b1", "b2") in f["in_fire_range"]
    assert ("b1", "r2") not in f["in_fire_range"]
    assert f["same_team"] == [("b1", "b2"), ("b2", "b1")]
    assert ("b1", "c1") in f["cctv_in_fire_range"] and ("c1",) in f["cctv"]
    assert ("r2",) not in f["immediate_threat"] and ("r1",) in f["immediate_threat"]
    assert ("r2",) not in f["has_payload"]
    assert set(f["occupied"]) == {(1, 1), (1, 2), (2, 2), (7, 7)}
    assert f["civilian_area"] == [(2, 2)]
    assert (1, 2, 1234) in f["utility"] or (1, 2, 1235) in f["utility"]
    assert (1, 1, 2, 1) in f["adjacent"] and (1, 1, 0, 1) not in f["adjacent"]
    utility_cells = {(i, j) for i, j, _ in f["utility"]}
    # neighbourhoods of BLUE drones and of the RED drones in a BLUE fire range only:
    # (3, 2) is next to r1 (in b1's range), (7, 7) is r2's alone
    assert (1, 3) in utility_cells and (3, 2) in utility_cells and (7, 7) not in utility_cells
    assert (2, 2, 3, 2) in f["adjacent"]
    assert f["move_blocked"] == [("b1", 1, 2), ("b2", 2, 2), ("b2", 1, 1)]
    assert not any(r[:2] == (7, 7) for r in f["adjacent"])
    assert {r[0] for r in f["move_target"]} == {"b1", "b2"}
    assert ("b1", "down", 2, 1) in f["move_target"]
    assert not any(r[0] == "b1" and r[1] == "up" for r in f["move_target"])
    assert ("b1",) in f["comm_consistent"] and ("b2",) not in f["comm_consistent"]
    assert ("b1", "move_to(b1,down)") in f["assigned_action"]
    assert ("b2", "fire_at_drone(b2,r1)") in f["assigned_action"]
    assert "position(b1,1,1)." in facts_to_text(f)


def test_dead_drones_leave_the_facts(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (1, 1)})
    w.step({"b1": Action("fire_drone", "r1")})
    f = state_facts(w)
    assert f["red"] == [] and f["in_fire_range"] == []


def test_action_terms(world_factory):
    w = world_factory({"b1": (2, 3), "r1": (5, 5)})
    assert action_term("b1", Action("noop")) == "noop(b1)"
    assert action_term("b1", Action("move", "left")) == "move_to(b1,left)"
    assert action_term("b1", Action("fire_cctv", "c2")) == "fire_at_cctv(b1,c2)"
    assert action_term("b1", Action("fire_cell"), w) == "fire_at_cell(b1,3,4)"


def test_responsibility_voronoi(world_factory):
    w = world_factory({"b1": (0, 0), "b2": (0, 4), "r1": (7, 7)}, view_range=3)
    own = responsibility(w)
    assert own[0, 1] == 0 and own[0, 3] == 1
    assert own[0, 2] == 0  # tie -> lower index
    assert own[7, 7] == -1  # outside every view range


def test_attack_probability_is_a_distribution(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (4, 4)})
    rc = RewardConfig(mu=0.05)
    cells, vp = danger(w, w.by_id["r1"], rc)
    e = w.by_id["r1"]
    ii, jj = np.mgrid[0:8, 0:8]
    assert len(cells) == int(((abs(ii - 4) + abs(jj - 4)) <= 5).sum())  # Manhattan ball
    p = vp / w.values[cells[:, 0], cells[:, 1]]
    assert p.sum() == pytest.approx(1 - np.exp(-0.05 * e.battery))
    assert p[np.all(cells == [4, 4], axis=1)][0] == p.max()  # closest cell most likely
    e.payload = 0
    assert len(danger(w, e, rc)[0]) == 0


def test_step_rewards_terms(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (3, 3)})
    rc = RewardConfig(alpha=2.0, beta=1.0, zeta=1.0, kappa=0.5, delta=1.0, sigma=0.1,
                      rho=0.0, phi=0.0)
    ev = w.step({"b1": Action("fire_drone", "r1")})
    r = step_rewards(w, ev, rc, {"b1", "r1"})
    assert r["b1"] == pytest.approx(2.0 * 10 - 0.5 - 0.5 + 0.1)
    # the battery term is drain only: the hit took the whole battery, so nothing was left to
    # drain; death is priced by the lost survival bonus (v1; v0 charged the 100 of damage)
    assert r["r1"] == pytest.approx(0.0)
    with pytest.raises(ValueError):
        RewardConfig.from_mapping({"gamma": 1})


def test_city_protection_normalisation():
    v0 = np.full((4, 4), 10.0)
    assert city_protection(v0, v0, red_payload=3) == 1.0
    v = v0.copy()
    v[0, :3] = 0  # RED's optimum with 3 rounds: L = 1 - 30/160
    assert city_protection(v0, v, 3) == 0.0
    v = v0.copy()
    v[0, 0] = 0
    low = 1 - 30 / 160
    assert city_protection(v0, v, 3) == pytest.approx((150 / 160 - low) / (1 - low))
