"""PettingZoo / gymnasium conformance of the GUARDIAN environment (unconstrained masks)."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test

import learning
import importlib

env_module = importlib.import_module("learning.env")

SMALL = dict(grid=12, blue=3, red=3, norms=None, max_steps=30)


def test_parallel_api():
    parallel_api_test(learning.parallel_env(seed=1, **SMALL), num_cycles=60)


def test_parallel_api_external_red():
    parallel_api_test(learning.parallel_env(seed=2, red_policy="external", **SMALL),
                      num_cycles=60)


def test_aec_api():
    api_test(learning.env(seed=3, **SMALL), num_cycles=40)


class _MaxCyclesModule:
    """max_cycles_test calls ``mod.parallel_env(max_cycles=...)`` and ``mod.env(...)``."""

    @staticmethod
    def parallel_env(max_cycles: int):
        return learning.parallel_env(max_steps=max_cycles, **{k: v for k, v in SMALL.items()
                                                              if k != "max_steps"},
                                     hit_damage=0.0, seed=4)

    @staticmethod
    def env(max_cycles: int):
        return learning.env(max_steps=max_cycles, **{k: v for k, v in SMALL.items()
                                                     if k != "max_steps"},
                            hit_damage=0.0, seed=4)


def test_max_cycles():
    max_cycles_test(_MaxCyclesModule)


def test_single_drone_check_env():
    e = learning.SingleDroneEnv(grid=10, red=2, norms=None, max_steps=20, seed=0)
    check_env(e, skip_render_check=True)


def test_metadata_and_spaces_cached():
    e = learning.parallel_env(**SMALL)
    assert e.metadata["name"] == "guardian_v1"
    assert e.observation_space("b1") is e.observation_space("b1")
    assert e.action_space("b1") is e.action_space("b1")
    assert e.action_space("b1").n == 5 + 5 + 3 + 1  # 6 drones: at most 5 in range
    assert learning.parallel_env(grid=16, blue=8, norms=None).action_space("b1").n == 17


def _rollout(seed: int, steps: int, **kw):
    e = learning.parallel_env(seed=seed, **kw)
    obs, _ = e.reset(seed=seed)
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(steps):
        if not e.agents:
            break
        acts = {a: int(rng.integers(e.action_space(a).n)) for a in e.agents}
        obs, rew, term, trunc, info = e.step(acts)
        trace.append((sorted(acts.items()), sorted(rew.items()),
                      {a: o["observation"].tobytes() for a, o in obs.items()},
                      {a: o["action_mask"].tobytes() for a, o in obs.items()},
                      sorted(term.items()), sorted(trunc.items()),
                      e.world.values.tobytes(), dict(e.world.comm)))
    return trace, e.episode_metrics()


def test_many_step_determinism():
    kw = dict(grid=16, blue=4, red=4, norms=None, max_steps=150, red_policy="random")
    a, ma = _rollout(11, 150, **kw)
    b, mb = _rollout(11, 150, **kw)
    assert len(a) > 50
    assert a == b
    assert ma == mb
    c, _ = _rollout(12, 150, **kw)
    assert a != c


def test_reset_without_seed_is_a_new_but_reproducible_episode():
    e = learning.parallel_env(seed=5, **SMALL)
    e.reset()
    v1 = e.world.values.copy()
    e.reset()
    v2 = e.world.values.copy()
    assert not np.array_equal(v1, v2)
    f = learning.parallel_env(seed=5, **SMALL)
    f.reset()
    f.reset()
    assert np.array_equal(f.world.values, v2)


def test_render_rgb():
    e = learning.parallel_env(seed=0, render_mode="rgb_array", **SMALL)
    e.reset()
    e.step({a: 0 for a in e.agents})
    img = e.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3


def test_masked_out_action_becomes_noop_and_is_counted():
    e = learning.parallel_env(seed=0, **SMALL)
    obs, _ = e.reset()
    agent = "b1"
    bad = [k for k, v in enumerate(obs[agent]["action_mask"]) if not v]
    assert bad
    pos = e.world.by_id[agent].pos
    payload = e.world.by_id[agent].payload
    _, _, _, _, info = e.step({agent: bad[0]})
    assert info[agent]["masked_out"]
    assert info[agent]["executed"] == f"noop({agent})"
    assert e.world.by_id[agent].pos == pos and e.world.by_id[agent].payload == payload
    assert e.metrics.masked_out == 1


def test_hq_suggestion_is_advice_without_norm_3():
    # v1 (issue 18 item 6): without a norm obliging the HQ (norms=None), a suggestion
    # narrows nothing; v0 narrowed the mask to the suggestion anyway.
    e = learning.parallel_env(seed=3, p_comm=1.0, **SMALL)
    obs, _ = e.reset()
    allowed = np.flatnonzero(obs["b1"]["action_mask"])
    forbidden = np.flatnonzero(obs["b2"]["action_mask"] == 0)
    masks = e.action_masks({"b1": int(allowed[-1]), "b2": int(forbidden[0])})
    assert np.array_equal(masks["b1"], obs["b1"]["action_mask"])
    assert np.array_equal(masks["b2"], obs["b2"]["action_mask"])
    e.step({a: 0 for a in e.agents})
    assert e.metrics.rejected_suggestions == 0 and e.metrics.suggestions == 2
    assert e.metrics.masked_out == 0


def test_module_exports():
    assert env_module.raw_env is learning.raw_env
    with pytest.raises(TypeError):
        learning.parallel_env(bogus=1)
