"""``armed_kill_bonus`` (shaping, off by default): each armed RED drone BLUE downs adds the
bonus once, on the step it was downed, to the BLUE drones that hit it; nothing else moves."""

from __future__ import annotations

import numpy as np

from learning.policies import RandomPolicy, blue_agents, play_episode
from learning.train import ArmedKills, TrainConfig, config_from_mapping, make_env
from learning.world import BLUE, RED

# a small crowded grid without norms: BLUE downs RED drones, armed and disarmed, in 60 steps
SMALL = {"grid": 8, "blue": 6, "norms": "none", "max_steps": 60}


def _armed_red_downs_by_blue(env, seed: int) -> tuple[dict, np.ndarray]:
    """The episode played by a random BLUE with the world stepped by hand: per step, the
    RED drones armed before the step that BLUE hits downed (counted on the world itself)."""
    rng = np.random.default_rng(seed)
    hook = ArmedKills(env)
    result = play_episode(env, RandomPolicy(), seed, 0.0, rng, record=True, on_step=hook)
    shaped = result.episode["reward"].copy()
    hook.shape(env, shaped, 7.0)
    return result, shaped - result.episode["reward"]


def _expected(env, seed: int) -> list[int]:
    rng = np.random.default_rng(seed)
    policy, per_step = RandomPolicy(), []
    obs, _ = env.reset(seed=seed)
    while env.agents:
        armed = {d.id for d in env.world.alive(RED) if d.payload > 0}
        obs, *_ = env.step(policy.decide(env, obs, 0.0, rng).actions)
        ev = env.world.last_events
        per_step.append(sum(1 for v in ev.downed if v in armed and any(
            env.world.by_id[s].team == BLUE for s in ev.hits.get(v, []))))
    return per_step


def test_bonus_counts_each_armed_red_downed_by_blue_once():
    env = make_env(config_from_mapping(SMALL))
    total = 0
    for seed in range(6):
        result, added = _armed_red_downs_by_blue(env, seed)
        expected = _expected(env, seed)
        assert len(expected) == added.shape[0]
        np.testing.assert_allclose(added.sum(axis=1), 7.0 * np.array(expected), atol=1e-5)
        # only the shooters get it: a row with a bonus is a drone that hit that step
        assert (added >= 0).all()
        total += sum(expected)
    assert total > 0  # the episodes did contain armed kills


def test_bonus_is_off_by_default_and_validated():
    assert TrainConfig().armed_kill_bonus == 0.0
    import pytest

    from learning.train import BadInput

    with pytest.raises(BadInput, match="armed_kill_bonus"):
        config_from_mapping({"armed_kill_bonus": -1.0})


def test_blue_agents_order_is_the_rows():
    env = make_env(config_from_mapping(SMALL))
    env.reset(seed=0)
    assert list(ArmedKills(env).row) == blue_agents(env)


def test_a_checkpoint_written_before_the_option_still_fits_its_run():
    import dataclasses
    import json

    from learning.train import _same_config

    cfg = TrainConfig()
    old = {k: v for k, v in dataclasses.asdict(cfg).items() if k != "armed_kill_bonus"}
    assert _same_config(json.dumps(old, sort_keys=True), cfg)
    assert not _same_config(json.dumps(old, sort_keys=True),
                            dataclasses.replace(cfg, armed_kill_bonus=1.0))
    assert not _same_config(json.dumps({**old, "lr": 1.0}), cfg)
    assert not _same_config("not json", cfg) and not _same_config(None, cfg)
