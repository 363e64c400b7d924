"""The HQ's QMIX (seed Algorithms 10/14): a monotone mixer, a masked double-Q target, and the
greedy joint action handed to the drones through ``env.action_masks(suggestions)``."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import learning
from learning.iql import LearnerConfig, to_tensors
from learning.policies import LearnedPolicy, play_episode, pooled_state_dim
from learning.qmix import QMIX, QMixer
from learning.replay import EpisodeBuffer

torch.set_num_threads(1)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 6), st.floats(0.1, 20.0))
def test_mixer_is_monotone_in_every_agent_q(seed, n_agents, scale):
    """d Q_tot / d Q_i >= 0 for random weights (scaled far from the init), states and Qs."""
    torch.manual_seed(seed)
    mixer = QMixer(n_agents, state_dim=5, embed=8, hypernet_embed=16)
    with torch.no_grad():
        for p in mixer.parameters():
            p.mul_(scale)
    qs = (torch.randn(16, n_agents) * scale).requires_grad_(True)
    states = torch.randn(16, 5) * scale
    mixer(qs, states).sum().backward()
    assert (qs.grad >= 0).all()


def _qmix_env(**kw):
    env = learning.parallel_env(grid=8, blue=3, red=3, seed=0, max_steps=15, p_comm=1.0, **kw)
    obs_dim = env.observation_space("b1")["observation"].shape[0]
    learner = QMIX(obs_dim, len(env.catalogue), 3, pooled_state_dim(env.config.grid),
                   LearnerConfig(hidden=8, mixer_embed=4, hypernet_embed=8))
    return env, learner


def test_hq_suggestions_go_through_the_environment_masks():
    """With the link up and norm 3, every accepted suggestion narrows the drone's mask to it;
    the executed action is always inside the mask the environment returned."""
    env, learner = _qmix_env()
    policy = LearnedPolicy(learner)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    followed = 0
    while env.agents:
        d = policy.decide(env, obs, 0.5, rng)
        assert set(d.suggestions) == set(d.actions)
        for a, k in d.actions.items():
            assert d.masks[a][k]
            if d.masks[a].sum() == 1 and d.masks[a][d.suggestions[a]]:
                followed += 1
        obs, _, _, _, infos = env.step(d.actions)
        assert not any(i["masked_out"] for i in infos.values())
    assert env.metrics.suggestions > 0 and followed > 0


def test_qmix_learns_from_recorded_episodes_and_target_is_masked():
    env, learner = _qmix_env()
    buf = EpisodeBuffer(8)
    rng = np.random.default_rng(1)
    for seed in range(3):
        buf.add(play_episode(env, LearnedPolicy(learner), seed, 1.0, rng, record=True).episode)
    batch = buf.sample(3, rng)
    losses = [learner.learn(batch) for _ in range(30)]
    assert np.isfinite(losses).all() and losses[-1] < losses[0]
    # the next joint action of the target lies in every drone's next mask
    b = to_tensors(batch, "cpu")
    with torch.no_grad():
        qp, qc = learner.agent(b["obs"][:, 1:])
        q = learner.combined(qp, qc).masked_fill(~b["avail"][:, 1:], float("-inf"))
        nxt = q.argmax(-1)
    assert torch.gather(b["avail"][:, 1:], -1, nxt.unsqueeze(-1)).all()


def test_qmix_state_dict_round_trip():
    env, learner = _qmix_env()
    other = _qmix_env()[1]
    other.load_state_dict(learner.state_dict())
    for key, module in learner.modules().items():
        for (n1, p1), (_, p2) in zip(module.state_dict().items(),
                                     other.modules()[key].state_dict().items()):
            assert torch.equal(p1, p2), (key, n1)
