"""The vectorised world step against the per-drone implementation it replaced.

``tests/learning/oracle_v1`` is a copy of ``learning``'s world, RED, rewards, facts and
environment modules as they were before the vectorisation (per-drone Python loops); it is
kept only here, as the oracle.  The same seeded episodes are played by both with the same
BLUE actions, and every observation, mask, reward, termination, info and episode metric must
be equal: floats bit for bit, so the seeded trajectories of ``guardian_v1`` are unchanged.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import learning
from learning.rewards import RewardConfig, masked_row_sums, segment_sums
from learning.world import BLUE, RED, World, WorldConfig
from deep_equal import same as _same

sys.path.insert(0, str(Path(__file__).parent))
from oracle_v1 import env as oracle_env  # noqa: E402
from oracle_v1 import red as oracle_red  # noqa: E402
from oracle_v1 import world as oracle_world  # noqa: E402

from learning import red  # noqa: E402


def play_both(steps: int, seed: int, suggest: bool = False, **config) -> int:
    """Play both environments side by side with masked-random BLUE (with ``suggest``, a
    random HQ suggestion per BLUE drone first, through ``action_masks``); returns the steps
    played."""
    old = oracle_env.raw_env(seed=seed, **config)
    new = learning.parallel_env(seed=seed, **config)
    rng = np.random.default_rng(seed)
    played = 0
    for episode in range(2):
        got_old, got_new = old.reset(seed=seed if episode == 0 else None), \
            new.reset(seed=seed if episode == 0 else None)
        _same(got_old, got_new, "reset")
        obs = got_new[0]
        while new.agents and played < steps:
            _same(old.state(), new.state(), "state")
            masks = {a: obs[a]["action_mask"] for a in new.agents}
            if suggest:  # allowed entries mostly, any entry sometimes (rejections)
                size = len(new.catalogue)
                sugg = {a: int(rng.choice(np.flatnonzero(m))) if rng.random() < 0.7
                        else int(rng.integers(size)) for a, m in masks.items() if a[0] == "b"}
                masks = new.action_masks(sugg)
                _same(old.action_masks(sugg), masks, f"action_masks {played}")
            acts = {a: int(rng.choice(np.flatnonzero(masks[a]))) for a in new.agents}
            out_old, out_new = old.step(acts), new.step(acts)
            _same(out_old, out_new, f"step {played}")
            obs = out_new[0]
            played += 1
        _same(old.episode_metrics(), new.episode_metrics(), "metrics")
    return played


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), grid=st.integers(3, 24), blue=st.integers(1, 12),
       ratio=st.sampled_from(["1:1", "2:1", "3:1", "1:2", "1:3"]),
       stacking=st.sampled_from(["none", "opponents"]),
       red_policy=st.sampled_from(["greedy", "random", "priority", "external"]),
       distance=st.sampled_from(["chebyshev", "manhattan", "euclidean"]),
       outcome=st.sampled_from(["deterministic", "uniform"]))
def test_unconstrained_trajectories_match_the_per_drone_oracle(seed, grid, blue, ratio, stacking,
                                                               red_policy, distance, outcome):
    red_n = max(1, round(blue / eval_ratio(ratio)))
    if blue + red_n > grid * grid:
        return
    play_both(12, seed, grid=grid, blue=blue, ratio=ratio, norms=None, stacking=stacking,
              red_policy=red_policy, distance=distance, outcome=outcome, max_steps=40)


def eval_ratio(ratio: str) -> float:
    b, r = ratio.split(":")
    return float(b) / float(r)


@pytest.mark.parametrize("grid,blue,ratio,stacking", [(64, 16, "1:1", "none"),
                                                      (32, 8, "1:3", "opponents"),
                                                      (16, 6, "2:1", "none")])
def test_norm_trajectories_match_the_per_drone_oracle(grid, blue, ratio, stacking):
    """With the default rule set and HQ suggestions: the same masks from ``action_masks``
    (norm 3 and the fallback decide), the same rejections, norm activity and metrics."""
    assert play_both(15, 3, suggest=True, grid=grid, blue=blue, ratio=ratio, stacking=stacking,
                     max_steps=30) > 0


def test_suggestions_without_norm_3_are_advice_as_before():
    assert play_both(10, 5, suggest=True, grid=12, blue=5, norm_subset=[1, 2, 4],
                     max_steps=20) > 0


def test_suggestions_without_norms_are_advice_as_before():
    """No rule set: ``action_masks`` answers from the masks it is given, without describing
    the catalogue, and counts the same advice."""
    assert play_both(8, 3, suggest=True, grid=12, blue=5, norms=None, max_steps=20) > 0


@pytest.mark.slow
def test_clingo_path_matches_the_oracle_too():
    assert play_both(6, 2, suggest=True, grid=10, blue=4, mask_path="clingo", max_steps=10) > 0


def test_default_episode_matches_to_the_end():
    """64x64 at 1:1, greedy RED, no norms: a long stretch of one episode."""
    assert play_both(60, 11, grid=64, blue=24, norms=None, max_steps=60) == 60


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), grid=st.integers(2, 20), n_blue=st.integers(1, 10),
       n_red=st.integers(1, 12), stacking=st.sampled_from(["none", "opponents"]),
       distance=st.sampled_from(["chebyshev", "manhattan", "euclidean"]),
       drain=st.sampled_from([0.5, 0.0, 30.0]), payload=st.integers(0, 3))
def test_greedy_scores_match_action_value(seed, grid, n_blue, n_red, stacking, distance, drain,
                                          payload):
    """The batched greedy RED picks what the per-drone argmax picks in random states."""
    if n_blue + n_red > grid * grid:
        return
    cfg = WorldConfig(grid=(grid, grid), n_blue=n_blue, n_red=n_red, stacking=stacking,
                      distance=distance, battery_drain=drain, payload=payload, n_cctv=2)
    w = World(cfg, seed=seed)
    rc = RewardConfig()
    rng = np.random.default_rng(seed)
    for d in w.drones:  # varied batteries, some cells destroyed
        d.battery = float(rng.choice([100.0, 40.0, 0.5, 1.0]))
    w.values[rng.random(w.values.shape) < 0.3] = 0.0
    w.invalidate()
    for team in (RED, BLUE):  # BLUE too: the policy is defined for any drone
        drones = w.alive(team)
        want = [oracle_red.greedy_policy(w, d, rng, rc) for d in drones]
        assert red.greedy_actions(w, drones, rc) == want


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, 300), max_size=12), st.integers(0, 2**31))
def test_segment_sums_equal_numpy_sum_of_each_segment(lengths, seed):
    """numpy's pairwise summation replayed (segments below 8, up to 128 and beyond)."""
    rng = np.random.default_rng(seed)
    flat = rng.uniform(0, 1, sum(lengths)) * 10.0 ** rng.integers(-8, 9, sum(lengths))
    got = segment_sums(flat, np.array(lengths, dtype=np.int64))
    start = 0
    for k, n in enumerate(lengths):
        assert got[k] == flat[start:start + n].sum()
        start += n


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.integers(1, 12), st.integers(1, 200), st.floats(0.0, 1.0),
       st.sampled_from("CF"))
def test_masked_row_sums_equal_numpy_sum_of_each_row(seed, rows, width, density, order):
    rng = np.random.default_rng(seed)
    values = rng.uniform(0, 1, (rows, width)) * 10.0 ** rng.integers(-8, 9, (rows, width))
    mask = rng.random((rows, width)) < density
    mask[0] = True  # a whole row, summed as a row
    if order == "F":  # as fancy indexing can return it: still summed along the rows
        values = np.asfortranarray(values)
    got = masked_row_sums(values, mask)
    for r in range(rows):
        assert got[r] == values[r][mask[r]].sum()


def test_oracle_is_the_old_world():
    assert oracle_world.World is not World
