"""HQ suggestions read from the drones' own answer against a second engine evaluation.

``NormMasks._derived_suggestion_masks`` answers ``env.action_masks(suggestions)`` for rule
sets whose HQ norms are separable (``learning.masks.separable_hq_norms``) without asking the
engine again.  Hypothesis plays two environments side by side, one with the derivation and
one with it switched off (``hq_norms = None``: the engine evaluates the rule set with the
``assigned_action`` facts, as before), with random HQ suggestions (allowed entries, masked
ones, impossible ones), and compares every mask, rejection, observation, reward, info and
episode metric (norm activity included) with ``==``.
"""

from __future__ import annotations

from pathlib import Path

import engine
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import learning
from learning.masks import separable_hq_norms
from deep_equal import same as _same

NORMS = Path(__file__).resolve().parents[2] / "norms"


def play_pair(seed: int, steps: int, p_allowed: float, **config) -> tuple[int, int]:
    """Both paths side by side; returns (suggestions followed, suggestions rejected)."""
    derived = learning.parallel_env(seed=seed, **config)
    engine_path = learning.parallel_env(seed=seed, **config)
    assert derived.norm_masks.hq_norms is not None
    engine_path.norm_masks.hq_norms = None  # the second evaluation, as before
    rng = np.random.default_rng(seed)
    obs = derived.reset(seed=seed)[0]
    _same(engine_path.reset(seed=seed)[0], obs, "reset")
    size = len(derived.catalogue)
    followed = rejected = 0
    for t in range(steps):
        if not derived.agents:
            break
        sugg = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
                if rng.random() < p_allowed else int(rng.integers(size))
                for a in derived.agents if rng.random() < 0.9}
        masks = derived.action_masks(sugg)
        _same(engine_path.action_masks(sugg), masks, f"action_masks {t}")
        _same(engine_path._rejected, derived._rejected, f"rejected {t}")
        _same(engine_path._followed, derived._followed, f"followed {t}")
        followed, rejected = followed + len(derived._followed), rejected + len(derived._rejected)
        acts = {a: int(rng.choice(np.flatnonzero(masks[a]))) for a in derived.agents}
        out = derived.step(acts)
        _same(engine_path.step(acts), out, f"step {t}")
        obs = out[0]
    _same(engine_path.episode_metrics(), derived.episode_metrics(), "metrics")
    return followed, rejected


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), grid=st.integers(4, 20), blue=st.integers(1, 10),
       ratio=st.sampled_from(["1:1", "2:1", "1:2"]),
       norms=st.sampled_from(["guardian.norms", "guardian_literal.norms"]),
       stacking=st.sampled_from(["none", "opponents"]),
       p_comm=st.sampled_from([0.0, 0.5, 1.0]), p_allowed=st.sampled_from([0.3, 0.8]))
def test_derived_suggestion_masks_equal_the_engine_s(seed, grid, blue, ratio, norms, stacking,
                                                      p_comm, p_allowed):
    red = max(1, round(blue * {"1:1": 1, "2:1": 0.5, "1:2": 2}[ratio]))
    if blue + red > grid * grid:
        return
    play_pair(seed, 8, p_allowed, grid=grid, blue=blue, red=red, norms=str(NORMS / norms),
              stacking=stacking, p_comm=p_comm, max_steps=20)


def test_the_pair_sees_both_outcomes():
    """The comparison is not vacuous: suggestions are followed and rejected."""
    followed, rejected = play_pair(1, 10, 0.6, grid=12, blue=8, p_comm=1.0, max_steps=20)
    assert followed > 0 and rejected > 0


def test_an_own_answer_of_another_state_is_not_used():
    env = learning.parallel_env(seed=4, grid=10, blue=4, p_comm=1.0)
    obs = env.reset(seed=4)[0]
    nm = env.norm_masks
    terms = {"b1": "noop(b1)"}
    assert nm._derived_suggestion_masks(env.world, env.catalogue, terms, {"b1": 0}) is not None
    env.world.values[:] = 0.5  # the map changed after the masks: facts differ
    assert nm._derived_suggestion_masks(env.world, env.catalogue, terms, {"b1": 0}) is None
    assert obs["b1"]["action_mask"][0] in (0, 1)


def test_an_own_answer_is_not_used_once_the_civilian_cells_or_a_drone_changed():
    """``facts.state_key`` sees what the facts read: the civilian map and the drones."""
    env = learning.parallel_env(seed=4, grid=10, blue=4, p_comm=1.0)
    env.reset(seed=4)
    nm, world = env.norm_masks, env.world
    terms = {"b1": "noop(b1)"}
    world.civilian[:] = ~world.civilian
    assert nm._derived_suggestion_masks(world, env.catalogue, terms, {"b1": 0}) is None
    env.reset(seed=4)
    world = env.world
    world.by_id["b1"].payload = 0  # what state_token reads
    assert nm._derived_suggestion_masks(world, env.catalogue, terms, {"b1": 0}) is None


# ------------------------------------------------------------- which rule sets qualify
def _load(tmp_path: Path, text: str):
    p = tmp_path / "r.norms"
    p.write_text(text)
    return engine.load(p)


BASE = """
action noop(D) for blue(D).
action move_to(D, Dir) for blue(D), move_target(D, Dir, _, _).
action execute_assigned_action(D, A) for blue(D), assigned_action(D, A).
norm dr1: forbid move_to(D, up) when blue(D).
norm dr3: oblige execute_assigned_action(D, A) when blue(D), comm_consistent(D), assigned_action(D, A).
constraint follow_noop: do noop(D) when do execute_assigned_action(D, noop(D)).
constraint follow_move: do move_to(D, Dir) when do execute_assigned_action(D, move_to(D, Dir)).
"""


def test_the_shipped_rule_sets_qualify():
    for name in ("guardian.norms", "guardian_literal.norms"):
        assert separable_hq_norms(engine.load(NORMS / name)) == ("dr3",)
    assert separable_hq_norms(engine.load(NORMS / "guardian.norms", only=["dr1", "dr2"])) == ()


def test_the_minimal_rule_set_qualifies(tmp_path):
    assert separable_hq_norms(_load(tmp_path, BASE)) == ("dr3",)


@pytest.mark.parametrize("change", [
    "norm x: forbid noop(D) when blue(D), assigned_action(D, _).",  # another reader
    "norm x: forbid execute_assigned_action(D, A) when blue(D), assigned_action(D, A).",
    "define ordered(D) when assigned_action(D, _).",
    "constraint c: never do execute_assigned_action(D, _), do noop(D).",
    "constraint c: do noop(D) when do execute_assigned_action(D, move_to(D, up)).",
])
def test_other_uses_of_the_orders_do_not_qualify(tmp_path, change):
    assert separable_hq_norms(_load(tmp_path, BASE + change + "\n")) is None


def test_no_follow_constraint_on_the_noop_does_not_qualify(tmp_path):
    text = BASE.replace("constraint follow_noop: do noop(D) when do execute_assigned_action(D, noop(D)).\n", "")
    assert "follow_noop" not in text
    assert separable_hq_norms(_load(tmp_path, text)) is None


def test_a_norm_3_with_another_body_does_not_qualify(tmp_path):
    text = BASE.replace("comm_consistent(D), assigned_action", "assigned_action")
    assert separable_hq_norms(_load(tmp_path, text)) is None
    text = BASE.replace("for blue(D), assigned_action(D, A).",
                        "for blue(D), assigned_action(D, A) requires comm_consistent(D).")
    assert separable_hq_norms(_load(tmp_path, text)) is None
