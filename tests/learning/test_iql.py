"""Masked deep IQL (seed Algorithms 9/13): choices inside the mask, the TD target's masked max,
TD(lambda), the replay buffer, the baselines."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import learning
from learning.iql import (IQL, AgentNet, LearnerConfig, epsilon_greedy, lambda_returns,
                          masked_argmax)
from learning.policies import (GreedyPolicy, LearnedPolicy, RandomPolicy, blue_agents,
                               play_episode)
from learning.replay import (KEYS, EpisodeBuffer, compact, expand, pad_and_stack, read_shard,
                             write_shard)

torch.set_num_threads(1)
N_ACTIONS = 7


@st.composite
def q_and_masks(draw):
    rows = draw(st.integers(1, 6))
    q = draw(arrays(np.float64, (rows, N_ACTIONS),
                    elements=st.floats(-1e6, 1e6, allow_nan=False)))
    masks = draw(arrays(np.bool_, (rows, N_ACTIONS)))
    masks[np.arange(rows), draw(st.integers(0, N_ACTIONS - 1))] = True  # never empty (fallback)
    return q, masks


@settings(max_examples=200, deadline=None)
@given(q_and_masks(), st.floats(0.0, 1.0), st.integers(0, 2**32 - 1))
def test_epsilon_greedy_never_leaves_the_mask(qm, epsilon, seed):
    q, masks = qm
    picks = epsilon_greedy(q, masks, epsilon, np.random.default_rng(seed))
    assert masks[np.arange(len(q)), picks].all()


def test_random_action_is_drawn_from_the_mask_only():
    """epsilon = 1: every draw is a masked entry and every masked entry is drawn (uniform over
    the mask, not over the catalogue then rejected)."""
    q = np.zeros((1, N_ACTIONS))
    q[0, 2] = 1e9  # the greedy pick, unavailable
    mask = np.zeros((1, N_ACTIONS), dtype=bool)
    mask[0, [0, 3, 5]] = True
    rng = np.random.default_rng(0)
    draws = [int(epsilon_greedy(q, mask, 1.0, rng)[0]) for _ in range(600)]
    assert set(draws) == {0, 3, 5}
    assert min(draws.count(k) for k in (0, 3, 5)) > 150  # about 200 each


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.booleans())
def test_learner_never_picks_a_masked_action(seed, shared):
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed % 1000)
    learner = IQL(obs_dim=5, n_actions=N_ACTIONS, n_agents=3, state_dim=4,
                  config=LearnerConfig(shared=shared, hidden=8))
    obs = rng.normal(size=(3, 5)).astype(np.float32)
    masks = rng.random((3, N_ACTIONS)) < 0.3
    masks[:, 0] = True
    for epsilon in (0.0, 0.5, 1.0):
        picks, _ = learner.act(obs, masks, epsilon, rng)
        assert masks[np.arange(3), picks].all()


def _one_step_batch(n_actions=4, bad=2):
    """One step of one drone; at t+1 only the no-op and action 1 are available."""
    avail = np.zeros((1, 2, 1, n_actions), dtype=bool)
    avail[0, :, 0, [0, 1]] = True
    return {"obs": np.ones((1, 2, 1, 3), np.float32), "state": np.zeros((1, 2, 2), np.float32),
            "avail": avail, "acted": avail[:, :1], "actions": np.zeros((1, 1, 1), np.int64),
            "reward": np.zeros((1, 1, 1), np.float32), "comply": np.zeros((1, 1, 1), np.float32),
            "alive": np.ones((1, 1, 1), bool), "done": np.zeros((1, 1, 1), bool),
            "team_comply": np.zeros((1, 1), np.float32), "terminated": np.zeros((1, 1), bool),
            "filled": np.ones((1, 1), bool)}


@pytest.mark.parametrize("double_q", [True, False])
def test_td_target_masked_max_ignores_unavailable_actions(double_q):
    """The unavailable action 2 has Q = 100 in both networks; the target must not see it
    (this fails if the mask is dropped from the max)."""
    from learning.iql import to_tensors

    learner = IQL(obs_dim=3, n_actions=4, n_agents=1, state_dim=2,
                  config=LearnerConfig(hidden=4, double_q=double_q, shared=False))
    for net in (learner.agent, learner.target_agent):
        last = net.bodies[0][-1]
        with torch.no_grad():
            last.weight.zero_()
            last.bias.copy_(torch.tensor([1.0, 3.0, 100.0, 50.0, 0, 0, 0, 0]))
    b = to_tensors(_one_step_batch(), "cpu")
    _, _, next_p, _ = learner.head_targets(b)
    assert next_p.item() == pytest.approx(3.0)  # max over {0: 1, 1: 3}, not 100 nor 50


def test_masked_argmax_prefers_available():
    q = torch.tensor([[5.0, 1.0, 9.0]])
    assert masked_argmax(q, torch.tensor([[True, True, False]])).item() == 0


def test_lambda_returns_one_step_and_monte_carlo():
    reward = torch.tensor([[1.0, 2.0, 3.0]])
    done = torch.tensor([[False, False, True]])
    next_q = torch.tensor([[10.0, 20.0, 30.0]])
    filled_next = torch.tensor([[True, True, False]])
    one = lambda_returns(reward, done, next_q, filled_next, 0.5, 0.0)
    assert one.tolist() == [[1 + 0.5 * 10, 2 + 0.5 * 20, 3.0]]
    mc = lambda_returns(reward, done, next_q, filled_next, 0.5, 1.0)
    assert mc.tolist() == [[1 + 0.5 * (2 + 0.5 * 3), 2 + 0.5 * 3, 3.0]]


def _episode(length, n=2, n_actions=4, value=0.0):
    ep = pad_and_stack([{
        "obs": np.full((length + 1, n, 3), value, np.float16),
        "state": np.zeros((length + 1, 2), np.float16),
        "avail": np.ones((length + 1, n, n_actions), bool),
        "acted": np.ones((length, n, n_actions), bool),
        "actions": np.zeros((length, n), np.int64), "reward": np.full((length, n), value, np.float32),
        "comply": np.zeros((length, n), np.float32), "alive": np.ones((length, n), bool),
        "done": np.zeros((length, n), bool), "team_comply": np.zeros(length, np.float32),
        "terminated": np.zeros(length, bool)}])
    # as the recorder stores them (a sample widens observations and states to float32)
    return {k: v[0].astype(np.float16) if k in ("obs", "state") else v[0]
            for k, v in ep.items() if k != "filled"}


def test_buffer_ring_sample_and_compact_round_trip(tmp_path):
    buf = EpisodeBuffer(capacity=3)
    episodes = [_episode(2 + i, value=float(i)) for i in range(5)]
    for ep in episodes:
        buf.add(ep)
    assert len(buf) == 3 and buf.next_slot == 2
    assert sorted(float(buf.episode(i)["reward"][0, 0]) for i in range(3)) == [2, 3, 4]
    for slot, ep in ((0, episodes[3]), (1, episodes[4]), (2, episodes[2])):
        back = buf.episode(slot)
        assert all(np.array_equal(back[k], ep[k]) for k in KEYS)
        write_shard(tmp_path / "s.npz", ep)
        shard = read_shard(tmp_path / "s.npz")
        assert all(np.array_equal(shard[k], ep[k]) and shard[k].dtype == ep[k].dtype for k in KEYS)
    # the same slots put back in another buffer sample alike (what resume relies on)
    again = EpisodeBuffer(capacity=3, horizon=6)
    for slot in range(3):
        again.put(slot, buf.episode(slot))
    again.added = buf.added
    s1 = buf.sample(2, np.random.default_rng(7))
    s2 = again.sample(2, np.random.default_rng(7))
    assert all(np.array_equal(s1[k], s2[k]) for k in s1)
    horizon = s1["actions"].shape[1]
    assert s1["obs"].shape[1] == horizon + 1 and s1["filled"].sum() < s1["filled"].size
    padded = ~s1["filled"]
    assert not s1["alive"][padded].any() and s1["avail"][:, 1:][padded].sum(-1).max() == 1


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 40), st.integers(1, 300), st.integers(0, 2**31 - 1))
def test_compact_form_is_exact(length, n_actions, seed):
    rng = np.random.default_rng(seed)
    ep = _episode(length, n=3, n_actions=n_actions)
    ep["avail"] = rng.random(ep["avail"].shape) < 0.5
    ep["acted"] = rng.random(ep["acted"].shape) < 0.5
    ep["actions"] = rng.integers(0, n_actions, ep["actions"].shape)
    ep["obs"] = rng.random(ep["obs"].shape).astype(np.float16)
    back = expand(compact(ep))
    assert all(np.array_equal(back[k], ep[k]) and back[k].dtype == ep[k].dtype for k in KEYS)


def test_windowed_sample_cuts_consecutive_steps():
    buf = EpisodeBuffer(capacity=4, horizon=12)
    for i in range(4):
        ep = _episode(12)
        ep["reward"] = np.repeat(np.arange(12, dtype=np.float32)[:, None], 2, 1)
        buf.add(ep)
    s = buf.sample(4, np.random.default_rng(3), window=5)
    assert s["reward"].shape == (4, 5, 2) and s["obs"].shape[1] == 6 and s["filled"].all()
    assert (np.diff(s["reward"][..., 0], axis=1) == 1).all()


def test_shard_damage_is_a_value_error(tmp_path):
    path = tmp_path / "s.npz"
    write_shard(path, _episode(3))
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="unreadable"):
        read_shard(path)
    with pytest.raises(ValueError, match="unreadable"):
        read_shard(tmp_path / "missing.npz")


@pytest.mark.parametrize("policy", ["random", "greedy", "iql", "iql-unshared"])
def test_policies_act_inside_the_enforced_masks(policy):
    env = learning.parallel_env(grid=8, blue=3, red=3, seed=3, max_steps=25)
    if policy.startswith("iql"):
        obs_dim = env.observation_space("b1")["observation"].shape[0]
        chosen = LearnedPolicy(IQL(obs_dim, len(env.catalogue), 3, 4,
                                   LearnerConfig(hidden=8, shared=policy == "iql")))
    else:
        chosen = GreedyPolicy() if policy == "greedy" else RandomPolicy()
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=3)
    while env.agents:
        d = chosen.decide(env, obs, 0.3, rng)
        assert set(d.actions) == {a for a in env.agents if a in blue_agents(env)}
        assert all(d.masks[a][k] for a, k in d.actions.items())
        obs, _, _, _, infos = env.step(d.actions)
        assert not any(infos[a]["masked_out"] for a in d.actions)


def test_greedy_engages_a_red_drone_in_fire_range():
    env = learning.parallel_env(grid=8, blue=4, red=4, seed=1, max_steps=60, norms=None)
    rng = np.random.default_rng(0)
    policy, fired = GreedyPolicy(), 0
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        while env.agents:
            d = policy.decide(env, obs, 0.0, rng)
            for a, k in d.actions.items():
                entries = env.catalogue.actions(env.world, env.world.by_id[a])
                fire = [i for i, e in enumerate(entries) if e is not None and e.kind == "fire_drone"
                        and env.world.by_id[e.arg].team == 2 and d.masks[a][i]]
                if fire:
                    assert k in fire
                    fired += 1
            obs, *_ = env.step(d.actions)
    assert fired > 0


def test_play_episode_records_the_buffer_layout():
    env = learning.parallel_env(grid=8, blue=2, red=2, seed=0, max_steps=10)
    res = play_episode(env, RandomPolicy(), 5, 1.0, np.random.default_rng(0), record=True)
    ep = res.episode
    assert ep["actions"].shape == (res.steps, 2) and ep["obs"].shape[0] == res.steps + 1
    assert ep["acted"][np.arange(res.steps)[:, None], np.arange(2), ep["actions"]][ep["alive"]].all()
    EpisodeBuffer(4).add(ep)


def test_shared_agent_net_is_the_mlp_of_obs_and_one_hot_id():
    net = AgentNet(5, 3, 4, hidden=8, shared=True)
    obs = torch.rand(2, 3, 4, 5)
    ids = torch.eye(4).expand(2, 3, 4, 4)
    expected = net.bodies[0](torch.cat([obs, ids], dim=-1))
    qp, qc = net(obs)
    assert torch.allclose(torch.cat([qp, qc], -1), expected, atol=1e-6)


@pytest.mark.parametrize("window", [0, 4])
def test_sample_widens_observations_and_states_exactly(window):
    """The float16 ring is sampled straight into float32: the very values of a float16
    gather widened afterwards, for whole episodes and windows."""
    rng = np.random.default_rng(5)
    buf = EpisodeBuffer(capacity=5, horizon=9)
    for length in (9, 6, 8, 9, 7):
        ep = _episode(length)
        ep["obs"] = rng.random(ep["obs"].shape).astype(np.float16)
        ep["state"] = rng.random(ep["state"].shape).astype(np.float16)
        buf.add(ep)
    s = buf.sample(4, np.random.default_rng(11), window=window)
    draw = np.random.default_rng(11)  # the same picks and starts, gathered as before
    picks = np.sort(draw.choice(5, size=4, replace=False))
    lengths = buf.lengths[picks]
    starts = draw.integers(0, np.maximum(lengths - window, 0) + 1) if window else \
        np.zeros(4, dtype=np.int64)
    span = window or int(lengths.max())
    steps = starts[:, None] + np.arange(span + 1)[None, :]
    for key in ("obs", "state"):
        want = buf.arrays[key][picks[:, None], steps].astype(np.float32)
        assert s[key].dtype == np.float32 and np.array_equal(s[key], want)
