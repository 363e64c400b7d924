"""Fractional params with any number of digits: the fast mask path and the clingo path agree.

clingo's integers are 32-bit and wrap silently; the compiler's exact comparisons
(engine.compiler.ExactArithmetic) and the vectorised path's exact columns
(engine.vectorised.evaluator.exact_mul) must give the same masks for every param value."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import learning
from learning.masks import NormMasks

NORMS = str(Path(__file__).resolve().parents[2] / "norms" / "guardian.norms")
pytest.importorskip("clingo")


def _states(seeds=range(3), steps=5):
    """(world, catalogue, BLUE drones) snapshots of short random episodes on a small grid where
    BLUE and RED drones share cells, so that norms dr6-dr8 (the lambda comparisons) are
    evaluated (copied: masks are computed later, after the episode moved on)."""
    import copy

    out = []
    for seed in seeds:
        env = learning.parallel_env(grid=4, blue=5, red=5, norms=None, seed=seed, max_steps=steps,
                                    red_policy="random", stacking="opponents")
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            w = copy.deepcopy(env.world)
            out.append((w, env.catalogue, [w.by_id[a] for a in env.agents if a.startswith("b")]))
            env.step({a: int(rng.integers(len(env.catalogue))) for a in env.agents})
    return out


STATES = _states()


def _disagreements(params) -> int:
    fast = NormMasks(NORMS, params=params, mask_path="fast")
    slow = NormMasks(NORMS, params=params, mask_path="clingo")
    differ = 0
    for w, cat, blue in STATES:
        rf, rc = fast.masks(w, cat, blue), slow.masks(w, cat, blue)
        differ += sum(rf.masks[d.id].tolist() != rc.masks[d.id].tolist() for d in blue)
    return differ


def test_a_lambda_scaled_by_a_billion_gives_the_same_masks():
    """On main: 1000000000*W < 1000000001*V wrapped in clingo, and the masks differed."""
    assert _disagreements({"lambda": "1.000000001"}) == 0


def test_a_lambda_with_twenty_digits_gives_the_same_masks():
    """On main: the vectorised path raised OverflowError (int64) mid-episode."""
    assert _disagreements({"lambda": "1.0000000000000000001", "lambda_high": "2.00000000000000000003"}) == 0


# Decimal texts: a few or many digits, values near 1 (where lambda * V meets W) and far from it.
_digits = st.text("0123456789", min_size=1, max_size=25)
decimals = st.one_of(
    st.builds(lambda i, f: f"{i}.{f}", st.sampled_from(["0", "1", "2"]), _digits),
    st.builds(lambda i, f: f"{i}.{f}", st.integers(0, 10**12).map(str), _digits),
    st.builds(lambda f: f"0.{'0' * 15}{f}", _digits),
    st.integers(-5, 5).map(str),
)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(decimals, decimals)
def test_fast_and_clingo_masks_agree_on_random_params(lam, lam_high):
    assert _disagreements({"lambda": lam, "lambda_high": lam_high}) == 0
