"""The speed-ups behind the fast mask path keep every answer: facts, geometry, term parsing,
and the vectorised evaluator on rule files that use what guardian.norms does not."""

from __future__ import annotations

import hashlib
from pathlib import Path

import clingo
import numpy as np
import pytest

import learning
from learning.facts import state_facts
from learning.fastmask import _from_symbol, parse_value
from learning.masks import NormMasks
from learning.world import World, WorldConfig, distance

NORMS = str(Path(__file__).resolve().parents[2] / "norms" / "guardian.norms")


def _engine():
    pytest.importorskip("clingo")
    pytest.importorskip("lark")


# Digests of repr(state_facts(...)) over seeded episodes, taken from the implementation
# before it was optimised: values, types and row order are all pinned.
GOLDEN = [
    ({"grid": 12, "blue": 6, "red": 6, "stacking": "opponents", "distance": "manhattan",
      "n_cctv": 3, "civilian_fraction": 0.5}, "f9acb39860b3e367"),
    ({"grid": 9, "blue": 4, "red": 3, "distance": "euclidean", "fire_range": 2, "payload": 1},
     "bd81da7f2133b698"),
    ({"grid": 64, "blue": 16}, "081b0a2ddec9e781"),
]


@pytest.mark.parametrize("k", range(len(GOLDEN)))
def test_state_facts_output_is_pinned(k):
    cfg, digest = GOLDEN[k]
    env = learning.parallel_env(norms=None, seed=k, max_steps=10, red_policy="random", **cfg)
    env.reset(seed=k)
    rng = np.random.default_rng(k)
    h = hashlib.sha256()
    while env.agents:
        sugg = {a: f"move_to({a},up)" for a in env.agents[:1]}
        h.update(repr(state_facts(env.world, sugg)).encode())
        env.step({a: int(rng.integers(len(env.catalogue))) for a in env.agents})
    assert h.hexdigest()[:16] == digest


def test_distance_per_coordinate_equals_the_reductions():
    rng = np.random.default_rng(0)
    a = rng.integers(-50, 50, (40, 1, 2))
    b = rng.integers(-50, 50, (1, 30, 2))
    d = np.abs(a.astype(np.float64) - b)
    assert np.array_equal(distance(a, b, "chebyshev"), d.max(axis=-1))
    assert np.array_equal(distance(a, b, "manhattan"), d.sum(axis=-1))
    assert np.array_equal(distance(a, b, "euclidean"), np.sqrt((d * d).sum(axis=-1)))
    assert float(distance(np.array([0, 0]), np.array([3, 4]), "euclidean")) == 5.0


@pytest.mark.parametrize("metric", ["chebyshev", "manhattan", "euclidean"])
def test_batched_fire_targets_equal_single_queries(metric):
    for seed in range(20):
        w = World(WorldConfig(grid=(6, 6), n_blue=7, n_red=7, n_cctv=4, fire_range=2,
                              distance=metric), seed=seed)
        for d in w.drones[::3]:
            d.battery = 0.0  # down drones reach nothing and are nobody's target
        w.cctvs[0].alive = False
        w.invalidate()
        assert w.fire_targets(w.drones) == [w.drones_in_fire_range(d) for d in w.drones]
        assert w.cctv_targets(w.drones) == [w.cctvs_in_fire_range(d) for d in w.drones]


def test_describe_all_equals_describe():
    env = learning.parallel_env(grid=8, blue=6, red=6, norms=None, seed=3)
    env.reset(seed=3)
    w, cat = env.world, env.catalogue
    drones = w.alive()
    every = cat.describe_all(w, drones)
    for d in drones:
        acts, phys, terms = cat.describe(w, d)
        assert every[d.id][0] == acts == cat.actions(w, d)
        assert every[d.id][1].tolist() == phys.tolist() == cat.physical_mask(w, d).tolist()
        assert every[d.id][2] == terms == cat.terms(w, d)


@pytest.mark.parametrize("text", [
    "fire_at_cell(b1,4,7)", "move_to(b12,up)", "f(a,-3,0,x_Y')", "g(_a,10)", "f(not)",
    "f(-0)", "f(007)", "f(a, b)", 'f("s")', "f(-a)", "f(A)", "f(_)", "f(a,)", "f()",
    "execute_assigned_action(b1,move_to(b1,up))", "b1", "-3"])
def test_flat_terms_parse_like_clingo(text):
    try:
        want = _from_symbol(clingo.parse_term(text)) if "(" in text else text
    except RuntimeError:
        with pytest.raises(RuntimeError):
            parse_value.__wrapped__(text)
        return
    assert parse_value.__wrapped__(text) == want


def test_plans_are_compiled_once_per_program():
    """After the first steps every body has its plan: later steps compile nothing."""
    _engine()
    env = learning.parallel_env(grid=16, blue=8, seed=0, norms=NORMS, mask_path="fast")
    env.reset(seed=0)
    vp = env.norm_masks.fast
    for _ in range(3):
        env.step({a: 0 for a in env.agents})
    known = len(vp._plans)
    for _ in range(5):
        env.step({a: 0 for a in env.agents})
    assert known and len(vp._plans) == known


# A recursive define (evaluated on demand, stratum by stratum) in a norm whose head variable
# Dir is free: it ranges over the action's domain.
EXTRA = """
define linked(D, E) when in_fire_range(D, E).
define linked(D, F) when linked(D, E), in_fire_range(E, F), D != F.
norm hold "Hold position when a chain of drones links you to a RED drone":
    forbid move_to(D, Dir) when blue(D), linked(D, E), red(E).
"""


def test_fast_masks_equal_clingo_with_a_recursive_define(tmp_path):
    _engine()
    f = tmp_path / "extra.norms"
    f.write_text(Path(NORMS).read_text() + EXTRA)
    fast = NormMasks(str(f), mask_path="fast")
    slow = NormMasks(str(f), mask_path="clingo")
    plain = NormMasks(NORMS, mask_path="fast")
    changed = 0
    for seed in range(12):
        env = learning.parallel_env(grid=6, blue=5, red=4, norms=None, seed=seed,
                                    max_steps=6, red_policy="random",
                                    stacking=["none", "opponents"][seed % 2])
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            w = env.world
            blue = [w.by_id[a] for a in env.agents if a.startswith("b")]
            rf = fast.masks(w, env.catalogue, blue)
            rc = slow.masks(w, env.catalogue, blue)
            rp = plain.masks(w, env.catalogue, blue)
            for d in blue:
                assert rf.masks[d.id].tolist() == rc.masks[d.id].tolist(), (seed, d.id)
                changed += rf.masks[d.id].tolist() != rp.masks[d.id].tolist()
            env.step({a: int(rng.integers(len(env.catalogue))) for a in env.agents})
    assert changed  # the new norm did bite
