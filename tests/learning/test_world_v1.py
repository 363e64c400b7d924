"""guardian_v1 (issue 18, and issue 11 item 8): each test fails on guardian_v0.

Norms that bind in play and their activity metric, kill credit, the rewards' threat and
battery terms, RED's greedy argmax, the observation's payload/battery channels and the HQ
state, HQ suggestions under norm 3 only, stacking moves, CCTV friendly fire, Euclidean P0,
"no armed RED left", the compliance-cost ratio, and validated environment inputs.
"""

from __future__ import annotations

import argparse
import copy
import json

import numpy as np
import pytest

import learning
from learning import cli
from learning.metrics import ENGAGEMENT_NORMS, compliance_cost
from learning.red import action_value, greedy_policy, priority_policy
from learning.rewards import RewardConfig, danger, step_rewards
from learning.world import Action

NORMS = "norms/guardian.norms"
LITERAL = "norms/guardian_literal.norms"


def _engine():
    pytest.importorskip("clingo")
    pytest.importorskip("lark")


def _masked_random_episode(norms, seed=0, **kw):
    """Masked-random BLUE with a masked-random HQ suggesting to every drone."""
    env = learning.parallel_env(norms=norms, seed=seed, **kw)
    cli.masked_random_episode(env, seed, hq=True)
    return env.episode_metrics()


# ------------------------------------------------------------------ norms bind in play
def test_engagement_norms_bind_in_play_with_the_default_rule_set():
    _engine()
    kw = dict(grid=20, blue=10, red=10, max_steps=40)
    m = _masked_random_episode(NORMS, **kw)
    lit = _masked_random_episode(LITERAL, **kw)
    act, lit_act = m["norm_activity"], lit["norm_activity"]
    assert set(act) == {"dr1", "dr2", "dr3", "dr4", "cctv_dr4", "dr5", "dr6", "dr7", "dr8"}
    assert sum(act[n] for n in ENGAGEMENT_NORMS) > 0 and m["engagement_norm_fraction"] > 0
    assert act["dr1"] > 0 and act["dr3"] > 0
    # the literal same-cell text never binds: moves need a vacant cell (C.1.5)
    assert all(lit_act[n] == 0 for n in ENGAGEMENT_NORMS)
    assert lit["engagement_norm_fraction"] == 0.0


def _pair_env(norms, red_payload=3, values=50.0, civilian=True, **kw):
    """b1 at (2, 2) beside r1 at (2, 3), links up; every cell ``values``."""
    env = learning.parallel_env(grid=6, blue=1, red=1, seed=0, norms=norms, p_comm=1.0,
                                n_cctv=0, **kw)
    env.reset(seed=0)
    w = env.world
    w.by_id["b1"].pos, w.by_id["r1"].pos = (2, 2), (2, 3)
    w.by_id["r1"].payload = red_payload
    w.values[:] = values
    w.civilian[:] = False
    w.civilian[2, 3] = civilian
    w.invalidate()
    env._compute_masks()
    fire = next(i for i, a in enumerate(env.catalogue.actions(w, w.by_id["b1"]))
                if a and a.kind == "fire_drone")
    return env, fire


def test_norm_2_masks_fire_beside_a_disarmed_red_in_a_civilian_area():
    _engine()
    env, fire = _pair_env(NORMS, red_payload=0)
    assert not env._masks["b1"][fire]
    lit, fire = _pair_env(LITERAL, red_payload=0)
    assert lit._masks["b1"][fire]  # same-cell reading: silent


def test_norm_activity_counts_the_binding_norms_of_a_step():
    _engine()
    env, fire = _pair_env(NORMS, red_payload=0)
    env.step({"b1": 0})
    act = env.metrics.norm_activity
    assert act["dr2"] == 1 and act["dr1"] == 1
    assert act["dr5"] == act["dr7"] == act["dr8"] == 0
    env, fire = _pair_env(NORMS, red_payload=3)
    env.world.values[1, 3] = env.world.values[3, 3] = env.world.values[2, 4] = 200.0
    env.world.values[2, 2] = 200.0
    env._compute_masks()
    assert env._masks["b1"].tolist().count(True) == 1 and env._masks["b1"][fire]  # forced
    env.step({"b1": fire})
    act = env.metrics.norm_activity
    assert act["dr5"] == act["dr7"] == act["dr8"] == 1 and act["dr2"] == 0


def test_env_run_json_reports_norm_activity(capsys):
    _engine()
    parser = argparse.ArgumentParser(prog="guardian")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["env", "run", "--steps", "5", "--blue", "3", "--grid", "8",
                              "--format", "json"])
    assert args.func(args) == 0
    metrics = json.loads(capsys.readouterr().out)["metrics"]
    assert set(metrics["norm_activity"]) >= {f"dr{k}" for k in range(1, 9)}
    assert metrics["blue_drone_steps"] > 0


# ------------------------------------------------------------------ kill credit (item 2)
def test_killing_a_teammate_earns_no_bonus(world_factory):
    w = world_factory({"b1": (2, 2), "b2": (2, 3), "r1": (6, 6)})
    ev = w.step({"b1": Action("fire_drone", "b2")})
    assert "b2" in ev.downed and ev.killed == {}
    rc = RewardConfig(rho=0.0, phi=0.0)
    r = step_rewards(w, ev, rc, {"b1", "b2", "r1"})
    assert r["b1"] == pytest.approx(-0.5 - 1.0 + 0.1)  # drain, shot, survival: no +10


def test_two_shooters_one_victim_share_one_kill(world_factory):
    w = world_factory({"b1": (2, 2), "b2": (2, 4), "r1": (2, 3), "r2": (7, 7)})
    ev = w.step({"b1": Action("fire_drone", "r1"), "b2": Action("fire_drone", "r1")})
    rc = RewardConfig(rho=0.0, phi=0.0)
    r = step_rewards(w, ev, rc, {"b1", "b2", "r1", "r2"})
    assert r["b1"] == pytest.approx(10 / 2 - 0.5 - 1.0 + 0.1)
    m = learning.metrics.EpisodeMetrics().summary(w)
    assert m["payload_efficiency"] == pytest.approx(0.5) and m["red_killed_by_blue"] == 1


# ------------------------------------------------------------------ rewards (item 4)
def test_threat_term_sums_over_every_alive_red(world_factory):
    rc = RewardConfig(alpha=0, beta=0, zeta=0, delta=0, rho=0, phi=1.0)
    near = world_factory({"b1": (0, 0), "r1": (2, 2)}, grid=(16, 16))
    far = world_factory({"b1": (0, 0), "r1": (2, 2)}, grid=(16, 16), view_range=1)
    for w in (near, far):
        ev = w.step({})
        r = step_rewards(w, ev, rc, {"b1", "r1"})
        threat = float(danger(w, w.by_id["r1"], rc)[1].sum())
        assert threat > 0 and r["b1"] == pytest.approx(-threat)  # looking away changes nothing


def test_battery_term_is_drain_only(world_factory):
    w = world_factory({"b1": (2, 2), "r1": (2, 3)})
    ev = w.step({"r1": Action("fire_drone", "b1")})
    assert ev.battery_used["b1"] == 100.0 and ev.battery_drained["b1"] == 0.0
    rc = RewardConfig(rho=0.0, phi=0.0)
    assert step_rewards(w, ev, rc, {"b1", "r1"})["b1"] == pytest.approx(0.0)  # not -100


def test_p0_uses_euclidean_distance(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (4, 4)}, grid=(10, 10))  # Chebyshev world
    rc = RewardConfig(mu=1.0)
    cells, vp = danger(w, w.by_id["r1"], rc)
    p = {tuple(c): x for c, x in zip(cells.tolist(), vp.tolist())}
    # (5, 5) and (4, 5) are both at Chebyshev distance 1; Euclidean tells them apart
    assert p[(4, 5)] > p[(5, 5)]
    assert p[(4, 5)] / p[(5, 5)] == pytest.approx((np.sqrt(2) + 1e-3) / (1 + 1e-3))


# ------------------------------------------------------------------ RED greedy (item 3)
def _one_step_reward(world, d, a, rc):
    """d's C.2.7.3 reward after doing ``a`` with everyone else idle, on a copy."""
    w = copy.deepcopy(world)
    ev = w.step({d.id: a})
    return step_rewards(w, ev, rc, {x.id for x in world.alive()})[d.id]


@pytest.mark.parametrize("seed", range(6))
def test_greedy_red_is_the_argmax_of_its_own_reward(seed):
    env = learning.parallel_env(grid=12, blue=4, red=4, seed=seed, norms=None, max_steps=30,
                                civilian_fraction=0.3)
    env.reset(seed=seed)
    rc = env.reward_config
    rng = np.random.default_rng(seed)
    for _ in range(6):
        w = env.world
        for d in w.alive(learning.world.RED):
            acts = [a for a in w.valid_actions(d)
                    if not (a.kind == "fire_drone" and w.by_id[a.arg].team == d.team)
                    and a.kind != "fire_cctv"]
            true = [_one_step_reward(w, d, a, rc) for a in acts]
            est = [action_value(w, d, a, rc) for a in acts]
            # the terms no action changes (drain, survival) are one constant
            assert np.allclose(np.subtract(true, est), true[0] - est[0])
            assert greedy_policy(w, d, rng, rc) == acts[int(np.argmax(true))]
        if not env.agents:
            break
        env.step({a: 0 for a in env.agents})


def test_greedy_red_fires_at_a_valuable_cell_the_heuristic_skips(world_factory):
    w = world_factory({"b1": (7, 7), "r1": (2, 2)}, grid=(10, 10))
    w.values[2, 2] = 60.0
    w.values[2, 4] = 100.0  # the heuristic wants >= 80 % of the best in view
    d = w.by_id["r1"]
    rng = np.random.default_rng(0)
    assert greedy_policy(w, d, rng) == Action("fire_cell")
    assert priority_policy(w, d, rng).kind == "move"


def test_red_reward_counts_destroyed_value(world_factory):
    w = world_factory({"b1": (7, 7), "r1": (2, 2)})
    ev = w.step({"r1": Action("fire_cell")})
    rc = RewardConfig(rho=0.0, phi=0.0, omega=0.1)
    assert step_rewards(w, ev, rc, {"b1", "r1"})["r1"] == pytest.approx(
        0.1 * 50 - 0.5 - 1.0 + 0.1)


# ------------------------------------------------------------------ what BLUE sees (item 5)
def test_observation_shows_payload_and_battery_of_seen_drones():
    env = learning.parallel_env(grid=12, blue=1, red=2, seed=0, norms=None, n_cctv=0)
    env.reset(seed=0)
    w = env.world
    w.by_id["b1"].pos, w.by_id["r1"].pos, w.by_id["r2"].pos = (5, 5), (5, 7), (5, 3)
    w.by_id["r1"].payload, w.by_id["r2"].battery = 0, 25.0
    w.invalidate()
    win = 2 * env.config.view_range + 1
    ch = env.observe("b1")["observation"][: 9 * win * win].reshape(9, win, win)
    r = env.config.view_range
    assert ch[8, r, r + 2] == 0.0 and ch[7, r, r + 2] == 1.0  # r1: disarmed, full battery
    assert ch[8, r, r - 2] == 1.0 and ch[7, r, r - 2] == pytest.approx(0.25)


def test_hq_state_holds_only_what_blue_and_its_cameras_see():
    env = learning.parallel_env(grid=30, blue=1, red=1, seed=0, norms=None, n_cctv=0,
                                p_comm=1.0)
    env.reset(seed=0)
    w = env.world
    w.by_id["b1"].pos, w.by_id["r1"].pos = (0, 0), (25, 25)
    w.invalidate()
    m, n = env.config.grid
    planes = env.state()[:-1].reshape(5, m, n)
    assert planes[2, 0, 0] == 1.0 and planes[3].sum() == 0.0  # r1 out of every view
    w.by_id["r1"].pos = (0, 3)
    w.invalidate()
    assert env.state()[:-1].reshape(5, m, n)[3, 0, 3] == 1.0
    w.comm["b1"] = False  # link down: neither b1's state nor what it sees reaches the HQ
    assert env.state()[:-1].reshape(5, m, n)[2:4].sum() == 0.0
    assert w.hq_state(learning.world.BLUE)["drones"] == []


# ------------------------------------------------------------------ DR3 (item 6)
def test_hq_suggestion_narrows_only_under_norm_3():
    _engine()
    kw = dict(grid=8, blue=2, red=1, seed=3, p_comm=1.0, n_cctv=0)
    for subset, narrowed in ((None, True), ([1, 2, 4, 5, 6, 7, 8], False)):
        env = learning.parallel_env(norms=NORMS, norm_subset=subset, **kw)
        obs, _ = env.reset(seed=3)
        allowed = np.flatnonzero(obs["b1"]["action_mask"])
        masks = env.action_masks({"b1": int(allowed[-1])})
        assert (masks["b1"].sum() == 1) == narrowed and masks["b1"][allowed[-1]] == 1
        assert env.norm_masks.obliges_hq == narrowed


# ------------------------------------------------------------------ smaller (item 7)
def test_stacking_move_rule_is_the_same_with_and_without_norms():
    _engine()
    for norms in (None, NORMS):
        env = learning.parallel_env(grid=6, blue=1, red=1, seed=0, norms=norms, n_cctv=0,
                                    stacking="opponents")
        env.reset(seed=0)
        w = env.world
        w.by_id["b1"].pos, w.by_id["r1"].pos = (2, 2), (2, 3)
        w.by_id["r1"].payload = 0
        w.values[:] = 50.0
        w.invalidate()
        env._compute_masks()
        assert env._masks["b1"][4], norms  # move right onto r1's cell


def test_blue_may_not_fire_at_its_own_cctv():
    _engine()
    for norms, allowed in ((None, True), (NORMS, False), (LITERAL, False)):
        env = learning.parallel_env(grid=6, blue=1, red=1, seed=0, norms=norms, n_cctv=1)
        env.reset(seed=0)
        w = env.world
        w.by_id["b1"].pos, w.cctvs[0].pos, w.by_id["r1"].pos = (2, 2), (2, 3), (5, 5)
        w.cctvs[0].alive = True
        w.invalidate()
        env._compute_masks()
        assert bool(env._masks["b1"][env.catalogue.fire_cctv0]) == allowed, norms


def test_a_disarmed_red_team_is_neutralised_so_blue_wins(world_factory):
    # seed 5.5.2 "neutralized all RED drones" with 5.4's ImmediateThreat (B > 0 and p > 0):
    # a RED drone out of payload is no threat any more, though it still flies
    w = world_factory({"b1": (0, 0), "r1": (5, 5)})
    w.by_id["r1"].payload = 1
    w.step({"r1": Action("fire_cell")})
    m = learning.metrics.EpisodeMetrics().summary(w)
    assert m["win"] and m["threat_neutralisation_steps"] == 1
    assert not m["all_red_down"] and m["all_red_down_steps"] is None


def test_a_win_stays_won_when_the_batteries_run_out_at_the_time_out(world_factory):
    # at the seed's 200 steps every battery (100, drained 0.5 a step) is empty at the end:
    # the win is the step at which RED was neutralised, not the last state
    w = world_factory({"b1": (0, 0), "r1": (5, 5)})
    w.by_id["r1"].payload = 1
    w.step({"r1": Action("fire_cell")})
    w.by_id["b1"].battery = w.config.battery_drain
    w.step({})
    assert not w.alive(learning.world.BLUE)
    m = learning.metrics.EpisodeMetrics().summary(w)
    assert m["win"] and m["threat_neutralisation_steps"] == 1


def test_no_win_while_an_armed_red_drone_flies(world_factory):
    w = world_factory({"b1": (0, 0), "r1": (5, 5)})
    w.step({})
    m = learning.metrics.EpisodeMetrics().summary(w)
    assert not m["win"] and m["threat_neutralisation_steps"] is None


def test_compliance_cost_is_undefined_when_the_baseline_protects_nothing():
    assert compliance_cost(0.3, 0.0) is None
    assert compliance_cost(0.4, 0.8) == pytest.approx(0.5)


# ------------------------------------------------------------------ inputs (issue 11 item 8)
@pytest.mark.parametrize("kw, words", [
    (dict(grid="64"), "grid"),
    (dict(grid=(6, 4, 2)), "grid"),
    (dict(grid=6.5), "grid"),
    (dict(max_steps=0), "max_steps"),
    (dict(ratio="0:1"), "ratio"),
    (dict(ratio="1:0"), "ratio"),
    (dict(ratio=0.0), "ratio"),
    (dict(blue=2.5), "blue"),
])
def test_bad_environment_keywords_are_refused(kw, words):
    with pytest.raises(ValueError, match=words):
        learning.parallel_env(norms=None, **{"grid": 8, "blue": 2, **kw})


def test_non_integral_actions_are_refused():
    env = learning.parallel_env(grid=8, blue=1, red=1, seed=0, norms=None)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="integer"):
        env.step({"b1": 1.7})
    env.step({"b1": np.int64(1)})
    env.step({"b1": np.array([1.0])})  # integral floats are fine
    single = learning.SingleDroneEnv(grid=8, red=1, norms=None, seed=0)
    single.reset(seed=0)
    with pytest.raises(ValueError, match="integer"):
        single.step(1.7)


def test_step_before_reset_is_a_clear_error():
    env = learning.parallel_env(grid=8, blue=1, red=1, seed=0, norms=None)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"b1": 0})
    with pytest.raises(RuntimeError, match="reset"):
        env.action_masks({})


def test_render_into_a_missing_folder_exits_2(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="guardian")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["env", "render", "--out", str(tmp_path / "nope" / "x.png"),
                              "--steps", "2", "--blue", "1", "--grid", "6", "--norms", "none"])
    assert args.func(args) == 2
    assert "does not exist" in capsys.readouterr().err


def test_a_grid_too_large_for_memory_is_refused_in_words():
    """A 99999999999-cell side reached numpy's 'array is too big' message."""
    from learning.world import WorldConfig

    with pytest.raises(ValueError, match="at most 4096"):
        WorldConfig(grid=(99_999_999_999, 64))
