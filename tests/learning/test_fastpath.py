"""The speed-ups behind the fast mask path keep every answer: facts, geometry, term parsing,
and the vectorised evaluator on rule files that use what guardian.norms does not."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

import learning
from learning.facts import state_facts
from engine.facts import value_symbol
from engine.vectorised.fragment import _from_symbol, parse_value
from learning.masks import HQ_ACTION, NormMasks
from learning.world import World, WorldConfig, distance

NORMS = str(Path(__file__).resolve().parents[2] / "norms" / "guardian.norms")
HQ = (HQ_ACTION,)  # the HQ order action both evaluators leave out of a CAS


def _engine():
    pytest.importorskip("clingo")
    pytest.importorskip("lark")


# Digests of repr(state_facts(...)) over seeded episodes, taken from the implementation
# before it was optimised (with RED's neighbourhoods and moves filtered out of its output since
# the facts give them for BLUE only): values, types and row order are all pinned.  Re-pinned
# for guardian_v1: move_blocked/3 and the neighbourhoods of RED drones in a BLUE fire range.
GOLDEN = [
    ({"grid": 12, "blue": 6, "red": 6, "stacking": "opponents", "distance": "manhattan",
      "n_cctv": 3, "civilian_fraction": 0.5}, "075cca5e453de6b1"),
    ({"grid": 9, "blue": 4, "red": 3, "distance": "euclidean", "fire_range": 2, "payload": 1},
     "037cc9db5d6b70eb"),
    ({"grid": 64, "blue": 16}, "8a4a5c1896c84571"),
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


@pytest.mark.parametrize("stacking", ["none", "opponents"])
def test_describe_all_equals_describe(stacking):
    """``describe_all`` (target slots, physical masks on arrays, cached terms) against the
    per-drone definitions, over a played episode: drones down, out of payload, moved."""
    env = learning.parallel_env(grid=8, blue=6, red=6, norms=None, seed=3, stacking=stacking,
                                max_steps=30)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    env.world.drones[1].payload = 0
    while env.agents:
        w, cat = env.world, env.catalogue
        every = cat.describe_all(w, w.drones)  # those that are down too
        for d in w.drones:
            acts, phys, terms = cat.describe(w, d)
            assert every[d.id][0] == acts == cat.actions(w, d)
            assert every[d.id][1].tolist() == phys.tolist() == cat.physical_mask(w, d).tolist()
            assert every[d.id][2] == terms == cat.terms(w, d)
        obs, *_ = env.step({a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"])))
                            for a in env.agents})


@pytest.mark.parametrize("text", [
    "fire_at_cell(b1,4,7)", "move_to(b12,up)", "f(a,-3,0,x_Y')", "g(_a,10)", "f(not)",
    "f(-0)", "f(007)", "f(a, b)", 'f("s")', "f(-a)", "f(A)", "f(_)", "f(a,)", "f()",
    "execute_assigned_action(b1,move_to(b1,up))", "b1", "-3", "0", "-0", "007", "12"])
def test_flat_terms_parse_like_clingo(text):
    """The vectorised backend's fast reading of a state's text (flat terms, constants, numbers)
    is the clingo backend's (engine.facts: the term the text reads as, else the string). On
    main a bare number's text ("-3") stayed a symbol, so the vectorised which_cas of an agent
    named by a number found no agent; later "g(_a,10)" and "f(not)" were terms there and
    strings in the clingo backend."""
    assert parse_value.__wrapped__(text) == _from_symbol(value_symbol(text))


def test_plans_are_compiled_once_per_program():
    """After the first steps every body has its plan: later steps compile nothing."""
    _engine()
    env = learning.parallel_env(grid=16, blue=8, seed=0, norms=NORMS, mask_path="fast")
    env.reset(seed=0)
    w = env.world
    # engagements from the start (an armed and a disarmed RED next to BLUE, in civilian
    # cells), so the norms' utility helpers are planned in the warm-up like everything else
    for b, r, payload in (("b1", "r1", 3), ("b2", "r2", 0)):
        i, j = w.by_id[b].pos
        cell = (i, j + 1) if j + 1 < 16 else (i, j - 1)
        for d in w.drones:
            if d.pos == cell and d.id != r:
                d.pos = (15 - d.pos[0], 15 - d.pos[1])
        w.by_id[r].pos, w.by_id[r].payload = cell, payload
        w.civilian[cell] = True
    w.invalidate()
    env._compute_masks()
    vp = env.norm_masks.fast._vp
    for _ in range(3):
        env.step({a: 0 for a in env.agents})
    known = len(vp._plans)
    for _ in range(5):
        env.step({a: 0 for a in env.agents})
    assert known and len(vp._plans) == known


def _blue_states(seeds, **kw):
    """(world, catalogue, BLUE drones) at every step of short random episodes on 6x6 grids."""
    for seed in seeds:
        env = learning.parallel_env(grid=6, blue=5, red=4, norms=None, seed=seed,
                                    max_steps=6, red_policy="random",
                                    stacking=["none", "opponents"][seed % 2], **kw)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        while env.agents:
            w = env.world
            yield w, env.catalogue, [w.by_id[a] for a in env.agents if a.startswith("b")]
            env.step({a: int(rng.integers(len(env.catalogue))) for a in env.agents})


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
    for w, cat, blue in _blue_states(range(12)):
        rf = fast.masks(w, cat, blue)
        rc = slow.masks(w, cat, blue)
        rp = plain.masks(w, cat, blue)
        for d in blue:
            assert rf.masks[d.id].tolist() == rc.masks[d.id].tolist(), d.id
            changed += rf.masks[d.id].tolist() != rp.masks[d.id].tolist()
    assert changed  # the new norm did bite


# Action constraints whose state literals are on predicates that move_to's effects change
# (position, occupied). Definition 4.1 condition 7 reads them in the current state S, as the
# engine does; only invariants (condition 8) see conc(X, S). Read in conc(X, S), each of these
# would change hundreds of masks on these states. home_guard is vacuous in S (a civilian_area
# cell is always occupied there) but not in conc(X, S), where the mover's old cell is vacated.
STATE_READ_CONSTRAINTS = {
    "home_guard": "define home(D, I, J) when position(D, I, J).\n"
                  "constraint home_guard:\n"
                  "    never do move_to(D, _), home(D, I, J), civilian_area(I, J), "
                  "not occupied(I, J).\n",
    "lone_row": "constraint lone_row:\n"
                "    never do move_to(D, Dir), move_target(D, Dir, I, _), not position(_, I, _).\n",
    "civilian_row": "constraint civilian_row:\n"
                    "    never do move_to(D, _), position(D, I, _), civilian_area(I, _).\n",
}


@pytest.mark.parametrize("name", sorted(STATE_READ_CONSTRAINTS))
def test_action_constraint_state_literals_are_read_in_the_current_state(tmp_path, name):
    _engine()
    from engine.vectorised.fragment import FastProgram
    from plain_cas import cas_entries as plain_entries
    from engine.vectorised.evaluator import cas_entries as vec_entries

    f = tmp_path / f"{name}.norms"
    f.write_text(Path(NORMS).read_text() + "\n" + STATE_READ_CONSTRAINTS[name])
    fast = NormMasks(str(f), mask_path="fast")
    slow = NormMasks(str(f), mask_path="clingo")
    plain = FastProgram(slow.program)
    states = 0
    for w, cat, blue in _blue_states(range(50), civilian_fraction=0.5):
        rf = fast.masks(w, cat, blue)
        rc = slow.masks(w, cat, blue)
        for d in blue:
            assert rf.masks[d.id].tolist() == rc.masks[d.id].tolist(), (states, d.id)
        facts, ids = state_facts(w), [d.id for d in blue]
        singles = {d.id: list(cat.terms(w, d)) for d in blue}
        assert plain_entries(plain, facts, ids, singles, HQ) == \
            vec_entries(fast.fast._vp, facts, ids, singles, HQ), states
        states += 1
    assert states >= 250
