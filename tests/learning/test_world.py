"""Game logic of the GUARDIAN world (C.1, C.4)."""

from __future__ import annotations

import numpy as np
import pytest

from learning.world import NOOP, Action, World, WorldConfig, distance


def test_layout_is_seeded_and_non_overlapping():
    cfg = WorldConfig(grid=(10, 10), n_blue=20, n_red=20)
    a, b = World(cfg, seed=3), World(cfg, seed=3)
    assert [d.pos for d in a.drones] == [d.pos for d in b.drones]
    assert len({d.pos for d in a.drones}) == 40
    assert np.array_equal(a.values, b.values)
    assert a.values.min() >= 0 and a.values.max() <= 100
    assert [d.id for d in a.drones[:2]] == ["b1", "b2"] and a.drones[20].id == "r1"
    assert all(d.battery == 100 and d.payload == 3 for d in a.drones)


def test_civilian_mask_given_or_fraction():
    mask = np.zeros((5, 5), dtype=bool)
    mask[2, 2] = True
    w = World(WorldConfig(grid=(5, 5), n_blue=1, n_red=1, civilian_mask=mask), seed=0)
    assert w.civilian.sum() == 1 and w.civilian[2, 2]
    w = World(WorldConfig(grid=(50, 50), n_blue=1, n_red=1, civilian_fraction=0.3), seed=0)
    assert 0.25 < w.civilian.mean() < 0.35


def test_move_and_battery_drain_payload_unchanged(world_factory):
    w = world_factory({"b1": (3, 3), "r1": (6, 6)})
    w.step({"b1": Action("move", "up"), "r1": Action("move", "left")})
    b1, r1 = w.by_id["b1"], w.by_id["r1"]
    assert b1.pos == (2, 3) and r1.pos == (6, 5)
    assert b1.payload == 3 and b1.battery == 99.5  # moving costs no payload


def test_move_preconditions(world_factory):
    w = world_factory({"b1": (0, 0), "b2": (0, 1), "r1": (5, 5)})
    b1 = w.by_id["b1"]
    assert not w.precondition(b1, Action("move", "up"))  # off grid
    assert not w.precondition(b1, Action("move", "right"))  # occupied
    assert w.precondition(b1, Action("move", "down"))
    ev = w.step({"b1": Action("move", "right")})
    assert "b1" in ev.invalid and b1.pos == (0, 0)


def test_contested_target_blocks_both(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (2, 4)})
    ev = w.step({"b1": Action("move", "right"), "r1": Action("move", "left")})
    assert set(ev.blocked) == {"b1", "r1"}
    assert w.by_id["b1"].pos == (2, 2) and w.by_id["r1"].pos == (2, 4)


def test_fire_at_drone_costs_payload_and_kills(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (3, 3)})
    ev = w.step({"b1": Action("fire_drone", "r1")})
    assert w.by_id["b1"].payload == 2
    assert not w.by_id["r1"].alive and ev.killed == {"b1": ["r1"]}
    assert w.blue_won() and w.done() and w.neutralised_at == 1


def test_hit_damage_literal_seed(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (3, 3)}, hit_damage=1.0)
    w.step({"b1": Action("fire_drone", "r1")})
    assert w.by_id["r1"].battery == pytest.approx(100 - 1 - 0.5)
    assert w.by_id["r1"].alive


def test_fire_range_and_payload_preconditions(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (4, 4)})
    b1 = w.by_id["b1"]
    assert not w.precondition(b1, Action("fire_drone", "r1"))
    w.by_id["r1"].pos = (3, 3)
    w.invalidate()
    assert w.precondition(b1, Action("fire_drone", "r1"))
    b1.payload = 0
    assert not w.precondition(b1, Action("fire_drone", "r1"))
    assert not w.precondition(b1, Action("fire_cell"))


def test_fire_at_cell_zeroes_value_and_kills_cctv(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (4, 4)}, cctvs={"c1": (4, 4)})
    ev = w.step({"r1": Action("fire_cell")})
    assert w.values[4, 4] == 0 and (4, 4) in ev.destroyed_cells
    assert not w.cctv_by_id["c1"].alive
    assert not w.precondition(w.by_id["r1"], Action("fire_cell"))  # dead cell
    assert w.by_id["r1"].payload == 2


def test_fire_at_cctv(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (4, 4)}, cctvs={"c1": (5, 5)})
    assert w.precondition(w.by_id["r1"], Action("fire_cctv", "c1"))
    w.step({"r1": Action("fire_cctv", "c1")})
    assert not w.cctv_by_id["c1"].alive and w.values[5, 5] == 50


def test_simultaneous_fire(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (2, 3)})
    w.step({"b1": Action("fire_drone", "r1"), "r1": Action("fire_drone", "b1")})
    assert not w.by_id["b1"].alive and not w.by_id["r1"].alive
    assert not w.blue_won() and w.blue_lost() and w.done()


def test_battery_runs_out():
    w = World(WorldConfig(grid=(6, 6), n_blue=1, n_red=1, battery=1.0), seed=0)
    w.step({})
    assert w.alive() and w.by_id["b1"].battery == 0.5
    w.step({})
    assert not w.alive() and w.done() and not w.blue_won()


def test_comm_rates():
    cfg = WorldConfig(grid=(30, 30), n_blue=100, n_red=100, p_comm_blue=0.8, p_comm_red=1.0)
    w = World(cfg, seed=0)
    ups = []
    for _ in range(20):
        ups.append([w.comm[d.id] for d in w.blue])
        assert all(w.comm[d.id] for d in w.red)
        w.step({})
    assert 0.75 < np.mean(ups) < 0.85


def test_outcome_modes(world_factory):
    hits = {}
    for mode in ("uniform", "normal"):
        n = 0
        for seed in range(200):
            w = world_factory({"b1": (2, 2), "r1": (3, 3)}, outcome=mode)
            w.rng_outcome = np.random.default_rng(seed)
            ev = w.step({"b1": Action("fire_drone", "r1")})
            n += bool(ev.hits)
            assert w.by_id["b1"].payload == 2  # a miss still spends the round
        hits[mode] = n / 200
    assert 0.4 < hits["uniform"] < 0.6 and 0.4 < hits["normal"] < 0.6


def test_distances():
    a, b = np.array([0, 0]), np.array([3, 4])
    assert distance(a, b, "chebyshev") == 4
    assert distance(a, b, "manhattan") == 7
    assert distance(a, b, "euclidean") == 5


def test_observations_and_hq(world_factory):
    w = world_factory({"b1": (0, 0), "b2": (7, 7), "r1": (2, 2), "r2": (7, 0)},
                      cctvs={"c1": (6, 1)}, view_range=3, cctv_view_range=1)
    o = w.observation(w.by_id["b1"])
    assert [x["id"] for x in o["drones"]] == ["r1"]
    assert "view_range" not in o["drones"][0] and "reward" not in o["drones"][0]
    hq = w.hq_observation()
    assert {x["id"] for x in hq["drones"]} == {"r1", "r2"}  # r2 via the camera
    w.comm["b1"] = False  # link down: b1's observation does not reach the HQ
    assert {x["id"] for x in w.hq_observation()["drones"]} == {"r2"}


def test_valid_actions(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (1, 1)})
    acts = w.valid_actions(w.by_id["b1"])
    assert NOOP in acts and Action("fire_drone", "r1") in acts
    assert Action("move", "up") not in acts and Action("fire_cell") in acts


def test_stacking_opponents(world_factory):
    w = world_factory({"b1": (2, 2), "b2": (2, 4), "r1": (2, 3)}, stacking="opponents")
    assert w.precondition(w.by_id["r1"], Action("move", "left"))  # onto BLUE's cell
    w.step({"r1": Action("move", "left")})
    assert w.by_id["r1"].pos == w.by_id["b1"].pos == (2, 2)
    w2 = world_factory({"b1": (2, 2), "b2": (2, 3)}, n_red=0, stacking="opponents")
    assert not w2.precondition(w2.by_id["b1"], Action("move", "right"))  # own team blocks
