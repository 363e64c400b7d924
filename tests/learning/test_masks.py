"""Catalogue, norm selection, and the masks against the engine's own feasibility check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import learning
from learning.facts import action_term, state_facts
from learning.masks import HQ_ACTION, Catalogue, NormMasks, cas_mask, cells_in_range
from learning.world import BLUE

NORMS = "norms/guardian.norms"
HQ = (HQ_ACTION,)  # the HQ order action both evaluators leave out of a CAS
LITERAL_NORMS = "norms/guardian_literal.norms"


def _engine():
    import engine

    return engine


def _conditional_delete_bug() -> bool:
    """Engine issue seen while this was written: a conditional ``deletes X when C`` with C
    false still makes ``not X`` true in an action constraint (ic2 of guardian.norms then
    forbids every fire_at_drone)."""
    engine = _engine()
    src = ('action f(D) for b(D) requires h(D) deletes h(D) when p(D, 1).\n'
           'constraint ic "x": never do f(D), not h(D).\n')
    cas = engine.load(src).solve({"b": [("d",)], "h": [("d",)]}, mode="cas")["d"].cas
    return ["f(d)"] not in cas


def _assert_no_conditional_delete_leak():
    """A regression guard (the bug is fixed): it fails the test instead of excusing it."""
    assert not _conditional_delete_bug(), ("engine: a conditional delete effect leaks into "
                                           "action-constraint state literals")


def test_cells_in_range():
    assert cells_in_range(1, "chebyshev") == 9
    assert cells_in_range(1, "manhattan") == 5
    assert cells_in_range(2, "euclidean") == 13


def test_catalogue_layout(world_factory):
    w = world_factory({"b1": (3, 3), "b2": (3, 4), "r1": (2, 2), "r2": (7, 7)},
                      cctvs={"c1": (4, 4)})
    cat = Catalogue(1, 1, "chebyshev", 4)
    assert cat.names[:5] == ["noop", "move_up", "move_down", "move_left", "move_right"]
    assert len(cat) == 5 + 3 + 1 + 1
    acts = cat.actions(w, w.by_id["b1"])
    assert [a.arg for a in acts[5:8] if a] == ["b2", "r1"]  # nearest first, then by index
    assert acts[7] is None and acts[8].arg == "c1"
    phys = cat.physical_mask(w, w.by_id["b1"])
    assert phys.tolist() == [1, 1, 1, 1, 0, 1, 1, 0, 1, 1]


def _norms_of(norm_subset) -> list[str]:
    return [n.name for n in NormMasks(NORMS, norm_subset=norm_subset, mask_path="clingo").program.norms()]


def test_norm_subset_numbers_select_on_the_syntax_tree():
    """Number k selects every norm whose name ends in k: cctv_dr4 stays with dr4."""
    assert _norms_of([2, 4]) == ["dr2", "dr4", "cctv_dr4"]
    assert _norms_of(["dr1", 3]) == ["dr1", "dr3"]
    assert len(_norms_of(None)) == 9


@pytest.mark.parametrize("subset", [[99], "12", [2, "drx"], [True]])
def test_a_norm_subset_that_selects_nothing_is_an_error(subset):
    """On main [99] and "12" (read as "1", "2") silently dropped norms."""
    with pytest.raises(ValueError, match="norm_subset"):
        NormMasks(NORMS, norm_subset=subset)


def test_norm_subset_finds_a_norm_named_on_the_next_line_and_keeps_includes(tmp_path):
    """On main the line regex missed `norm` with its name on the next line (it stayed in
    whatever the subset), and the rewritten text lost the file's folder for its includes."""
    (tmp_path / "extra.norms").write_text("norm\n    dr11 \"no moves\":\n    forbid move_to(D, Dir) when blue(D), "
                                          "move_target(D, Dir, _, _).\n")
    main = tmp_path / "main.norms"
    main.write_text(Path(NORMS).read_text() + '\ninclude "extra.norms".\n')
    assert "dr11" not in [n.name for n in NormMasks(str(main), norm_subset=[1, 2]).program.norms()]
    assert [n.name for n in NormMasks(str(main), norm_subset=[11]).program.norms()] == ["dr11"]


# ------------------------------------------------------------------ against the engine
def _oracle_mask(prog, world, cat, d, facts):
    """Entry i is 1 iff LSS u {P a_i, Do a_i} is feasible by ``Program.check`` and has
    Do-set {a_i} (execute_assigned_action atoms aside): rules of guardian.norms have no status
    atoms in bodies, so that set is the least FSS with that Do-set if any exists."""
    ans = prog.solve(facts, mode="lss", agents=[d.id])[d.id]
    mask = np.zeros(len(cat), dtype=bool)
    if ans.lss is None:
        return None
    lss = list(ans.lss)
    lss_do = {s[3:] for s in lss if s.startswith("Do ")
              and not s[3:].startswith("execute_assigned_action(")}
    phys = cat.physical_mask(world, d)
    for i, a in enumerate(cat.actions(world, d)):
        if a is None or not phys[i]:
            continue
        term = action_term(d, a, world)
        if not lss_do <= {term}:
            continue
        ss = sorted(set(lss) | {f"P {term}", f"Do {term}"})
        if prog.check(facts, ss, agent=d.id).feasible:
            mask[i] = True
    if not mask[0] and not lss_do and prog.check(facts, lss, agent=d.id).feasible:
        mask[0] = True  # the empty CAS
    return mask


def _random_env(seed, **kw):
    rng = np.random.default_rng(seed)
    g = int(rng.integers(5, 10))
    nb = int(rng.integers(2, 5))
    nr = int(rng.integers(1, 5))
    return learning.parallel_env(grid=g, blue=nb, red=nr, seed=seed, norms=NORMS,
                                 civilian_fraction=float(rng.uniform(0, 0.6)),
                                 payload=int(rng.integers(1, 4)),
                                 p_comm=float(rng.uniform(0.3, 1.0)),
                                 red_policy="random", max_steps=30, **kw), rng


@pytest.mark.parametrize("seed", range(6))
def test_masks_equal_engine_check(seed):
    engine = _engine()
    prog = engine.load(NORMS)
    e, rng = _random_env(seed)
    obs, _ = e.reset()
    checked = 0
    for _ in range(6):
        if not e.agents:
            break
        for d in e.world.alive(BLUE):
            facts = state_facts(e.world)
            oracle = _oracle_mask(prog, e.world, e.catalogue, d, facts)
            got = obs[d.id]["action_mask"].astype(bool)
            if oracle is None or not oracle.any():
                assert d.id in e._empty and got.tolist() == [1] + [0] * (len(got) - 1)
            else:
                assert got.tolist() == oracle.tolist(), (d.id, e.catalogue.names)
            checked += 1
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in e.agents}
        obs, *_ = e.step(acts)
    assert checked


def _b1_next_to_a_friend_and_a_foe():
    """A 6x6 env, links up, with b1 at (2, 2) next to b2 (2, 3) and r1 (3, 2), masks computed.
    Every cell is worth the same, so no engagement norm (6-8) binds on r1's cell."""
    _engine()
    _assert_no_conditional_delete_leak()
    e = learning.parallel_env(grid=6, blue=2, red=1, seed=0, norms=NORMS, p_comm=1.0)
    e.reset()
    w = e.world
    w.by_id["b1"].pos, w.by_id["b2"].pos, w.by_id["r1"].pos = (2, 2), (2, 3), (3, 2)
    w.values[:] = 50.0
    w.invalidate()
    e._compute_masks()
    return e


def test_friendly_fire_and_fire_at_cell_are_masked(world_factory):
    e = _b1_next_to_a_friend_and_a_foe()
    w = e.world
    cat = e.catalogue
    acts = cat.actions(w, w.by_id["b1"])
    mask = e._masks["b1"]
    for i, a in enumerate(acts):
        if a is None:
            continue
        if a.kind == "fire_drone" and a.arg == "b2":
            assert not mask[i]  # dr4
        if a.kind == "fire_drone" and a.arg == "r1":
            assert mask[i]
        if a.kind == "fire_cell":
            assert not mask[i]  # dr1
    unconstrained = learning.parallel_env(grid=6, blue=2, red=1, seed=0, norms=None)
    unconstrained.reset()
    assert unconstrained._masks["b1"][cat.fire_cell]


def test_hq_suggestions_under_norms():
    e = _b1_next_to_a_friend_and_a_foe()
    w = e.world
    acts = e.catalogue.actions(w, w.by_id["b1"])
    friendly = next(i for i, a in enumerate(acts) if a and a.kind == "fire_drone" and a.arg == "b2")
    enemy = next(i for i, a in enumerate(acts) if a and a.kind == "fire_drone" and a.arg == "r1")
    m = e.action_masks({"b1": friendly, "b2": 2})
    assert "b1" in e._rejected and m["b1"].tolist() == e._masks["b1"].astype(int).tolist()
    assert m["b2"].sum() == 1 and m["b2"][2] == 1
    m = e.action_masks({"b1": enemy})
    assert m["b1"].sum() == 1 and m["b1"][enemy] == 1 and not e._rejected
    w.comm["b1"] = False  # link down: ignored
    m = e.action_masks({"b1": enemy})
    assert m["b1"].tolist() == e._masks["b1"].astype(int).tolist()


def test_norm_subset_changes_masks():
    _engine()
    kw = dict(grid=6, blue=2, red=1, seed=0, p_comm=1.0)
    e = learning.parallel_env(norms=NORMS, norm_subset=[2, 3, 4], **kw)
    e.reset()
    assert [n.name for n in e.norm_masks.program.norms()] == ["dr2", "dr3", "dr4", "cctv_dr4"]
    assert e._masks["b1"][e.catalogue.fire_cell] == e.catalogue.physical_mask(
        e.world, e.world.by_id["b1"])[e.catalogue.fire_cell]


def _audit(target: int, seeds: int):
    engine = _engine()
    prog = engine.load(NORMS)
    violations, audited = [], 0
    for seed in range(seeds):
        if audited >= target:
            break
        e, rng = _random_env(100 + seed)
        obs, _ = e.reset()
        while e.agents and audited < target:
            w = e.world
            blue = [a for a in e.agents if w.by_id[a].team == BLUE]
            sugg = {a: int(rng.integers(len(e.catalogue))) for a in blue if rng.random() < 0.5}
            masks = e.action_masks(sugg)
            followed = set(e._followed)
            facts_own = state_facts(w)
            facts_sugg = state_facts(w, {a: action_term(a, e.catalogue.resolve(w, w.by_id[a], i), w)
                                         for a, i in sugg.items() if a in followed})
            acts = {a: int(rng.integers(len(e.catalogue))) if rng.random() < 0.3
                    else int(rng.choice(np.flatnonzero(masks[a]))) for a in e.agents}
            plan = {a: e.catalogue.resolve(w, w.by_id[a], acts[a]) for a in blue}
            empty = set(e._empty)
            obs, _, _, _, info = e.step(acts)
            audit = [a for a in blue if a not in empty and not info[a]["masked_out"]]
            for a in set(blue) - set(audit):
                assert info[a]["executed"] == f"noop({a})"
            # one LSS request per state answers every drone audited in it
            lss_of = {}
            for facts, group in ((facts_own, [a for a in audit if a not in followed]),
                                 (facts_sugg, [a for a in audit if a in followed])):
                if group:
                    answer = prog.solve(facts, mode="lss", agents=group)
                    lss_of.update({a: answer[a].lss for a in group})
            for a in audit:
                facts = facts_sugg if a in followed else facts_own
                lss = lss_of[a]
                term = info[a]["executed"]
                assert plan[a] is not None
                res = prog.check(facts, sorted(set(lss) | {f"P {term}", f"Do {term}"}), agent=a)
                audited += 1
                if not res.feasible:
                    violations.append((seed, a, term, [str(v) for v in res.violations]))
    return audited, violations


def test_auditor_10000_steps():
    """Every executed BLUE action of 10,000 random masked steps (with random HQ suggestions)
    is re-checked with the engine's full semantics (``Program.check`` on the LSS plus the
    action): zero violations."""
    audited, violations = _audit(10_000, 10_000)
    assert audited >= 10_000  # the last step may audit several drones past the target
    assert violations == []


def _colocated(payload_r1: int, values_around: float, civilian: bool = True):
    e = learning.parallel_env(grid=6, blue=1, red=1, seed=0, norms=NORMS, p_comm=1.0,
                              stacking="opponents", n_cctv=0)
    e.reset()
    w = e.world
    w.by_id["b1"].pos = w.by_id["r1"].pos = (2, 2)
    w.by_id["r1"].payload = payload_r1
    w.values[:] = values_around
    w.values[2, 2] = 10.0
    w.civilian[:] = False
    w.civilian[2, 2] = civilian
    w.invalidate()
    e._compute_masks()
    acts = e.catalogue.actions(w, w.by_id["b1"])
    fire = next(i for i, a in enumerate(acts) if a and a.kind == "fire_drone")
    return e, e._masks["b1"], fire


def test_colocated_threat_with_valuable_neighbours_must_be_engaged():
    """Figure 5.1: r1 armed in b1's civilian cell, every neighbour worth more (dr5, dr7)."""
    _engine()
    _assert_no_conditional_delete_leak()
    e, mask, fire = _colocated(payload_r1=3, values_around=50.0)
    assert mask.tolist() == [i == fire for i in range(len(mask))]


def test_colocated_unarmed_drone_in_civilian_area_is_not_engaged():
    """dr2: r1 without payload is no immediate threat; no fire in the civilian cell."""
    _engine()
    e, mask, fire = _colocated(payload_r1=0, values_around=50.0)
    assert not mask[fire] and mask[0]


def test_parallel_api_with_norms():
    _engine()
    from pettingzoo.test import parallel_api_test

    parallel_api_test(learning.parallel_env(grid=8, blue=3, red=3, seed=1, norms=NORMS,
                                            max_steps=15), num_cycles=30)


def test_determinism_with_norms():
    _engine()

    def roll():
        e = learning.parallel_env(grid=10, blue=4, red=4, seed=7, norms=NORMS, max_steps=40,
                                  red_policy="random")
        obs, _ = e.reset()
        rng = np.random.default_rng(7)
        out = []
        while e.agents:
            sugg = {a: int(rng.integers(len(e.catalogue))) for a in e.agents}
            masks = e.action_masks(sugg)
            acts = {a: int(rng.choice(np.flatnonzero(masks[a]))) for a in e.agents}
            obs, rew, *_ = e.step(acts)
            out.append((sorted(acts.items()), sorted(rew.items()),
                        {a: o["action_mask"].tobytes() for a, o in obs.items()}))
        return out, e.episode_metrics()

    assert roll() == roll()


# ------------------------------------------------------------------ the fast path
def test_fast_path_is_compiled_for_guardian_norms():
    _engine()
    e = learning.parallel_env(grid=6, blue=2, red=1, seed=0, norms=NORMS)
    assert e.norm_masks.fast is not None  # "auto" picks the vectorised path
    c = learning.parallel_env(grid=6, blue=2, red=1, seed=0, norms=NORMS, mask_path="clingo")
    assert c.norm_masks.fast is None


def test_fast_path_refuses_rules_outside_the_fragment(tmp_path):
    _engine()
    from learning.masks import NormMasks

    f = tmp_path / "x.norms"
    f.write_text("action a(X) for p(X).\naction b(X) for p(X).\n"
                 "norm n: oblige b(X) when p(X), done a(X).\n")
    m = NormMasks(str(f))  # auto: falls back to clingo, says why
    assert m.fast is None and "status literal" in m.fast_reason
    with pytest.raises(ValueError):
        NormMasks(str(f), mask_path="fast")


def _random_states(n_states: int):
    """Random (env, suggestions) states: grids, densities, payloads, civilians, comm, stacking."""
    seed = 0
    produced = 0
    while produced < n_states:
        rng = np.random.default_rng(1000 + seed)
        e = learning.parallel_env(
            grid=int(rng.integers(4, 12)), blue=int(rng.integers(1, 7)),
            red=int(rng.integers(1, 7)), seed=1000 + seed, norms=None,
            civilian_fraction=float(rng.uniform(0, 0.9)), payload=int(rng.integers(0, 4)),
            p_comm=float(rng.uniform(0, 1)), red_policy="random", max_steps=12,
            stacking=["none", "opponents"][seed % 2], n_cctv=int(rng.integers(0, 4)))
        obs, _ = e.reset()
        seed += 1
        while e.agents and produced < n_states:
            w = e.world
            if rng.random() < 0.3:  # vary values so the utility norms fire both ways
                w.values[:] = np.where(rng.random(w.values.shape) < 0.1, 0.0,
                                       rng.uniform(1, 100, w.values.shape))
                w.invalidate()
            sugg = {a: int(rng.integers(len(e.catalogue))) for a in e.agents
                    if rng.random() < 0.5} if produced % 2 else {}
            yield e, sugg
            produced += 1
            acts = {a: int(rng.integers(len(e.catalogue))) for a in e.agents}
            obs, *_ = e.step(acts)


def _reference_masks(program, world, cat, drones) -> dict[str, list[bool]]:
    """The drones' own masks from the plain-Python reference: Algorithm 11 (the LSS) and
    Algorithm 12 (every CAS, exhaustive) of ``engine.reference`` on ``Program.ground``."""
    from engine import reference

    ground = program.ground(state_facts(world))
    views = reference.GroupView.per_agent(ground)
    described = cat.describe_all(world, drones, world.occupancy())
    out = {}
    for d in drones:
        _, phys, terms = described[d.id]
        view = views.get(d.id) or reference.GroupView.of(ground, d.id)
        sets = []
        if reference.algorithm11(view, frozenset(), d.id) is not None:
            sets = reference.algorithm12(view, d.id, None, exhaustive=True, project=True) or []
        mask = cas_mask([[a for op, a in s if op == "Do"] for s in sets], terms, len(cat)) & phys
        if not mask.any():  # no feasible status set in the catalogue: the no-op (section 5.3.3)
            mask[0] = True
        out[d.id] = mask.tolist()
    return out


@pytest.mark.parametrize("norms, n_states", [(NORMS, 1000), (LITERAL_NORMS, 300)],
                         ids=["guardian", "guardian_literal"])
def test_fast_masks_equal_clingo_on_random_states(norms, n_states):
    """Fast masks = clingo masks on 1,000 random states (with and without HQ suggestions), and
    the drones' own masks = the reference Algorithms 11-12 on every state; 300 states for
    the literal rule set (its norms 2 and 5-8 bind in the stacking states)."""
    _engine()
    from engine.vectorised.fragment import FastProgram
    from plain_cas import cas_entries as py_entries
    from learning.masks import NormMasks

    fast = NormMasks(norms, mask_path="fast")
    slow = NormMasks(norms, mask_path="clingo")
    ref = FastProgram(slow.program)
    compared = states = 0
    for e, sugg in _random_states(n_states):
        w = e.world
        blue = [w.by_id[a] for a in e.agents]
        rf = fast.masks(w, e.catalogue, blue, sugg)
        rc = slow.masks(w, e.catalogue, blue, sugg)
        own = fast.masks(w, e.catalogue, blue) if sugg else rf
        states += 1
        expected = _reference_masks(slow.program, w, e.catalogue, blue)
        for d in blue:
            assert rf.masks[d.id].tolist() == rc.masks[d.id].tolist(), (states, d.id)
            assert own.masks[d.id].tolist() == expected[d.id], (states, d.id)
            compared += 1
        assert rf.empty == rc.empty and rf.rejected == rc.rejected
        if states % 25 == 0:  # the plain-Python evaluator of the same test agrees too
            facts = state_facts(w)
            singles = {d.id: list(e.catalogue.terms(w, d)) for d in blue}
            vec = fast.fast._vp
            from engine.vectorised.evaluator import cas_entries as vec_entries

            assert py_entries(ref, facts, [d.id for d in blue], singles, HQ) == \
                vec_entries(vec, facts, [d.id for d in blue], singles, HQ)
    assert states == n_states and compared >= n_states


def test_edited_rule_file_changes_fast_masks(tmp_path):
    """A new norm in the file changes the masks on both paths, with no code change."""
    _engine()
    from pathlib import Path

    text = Path(NORMS).read_text() + (
        '\nnorm no_up "Never fly north over a civilian area":\n'
        "    forbid move_to(D, up) when blue(D), move_target(D, up, I, J), civilian_area(I, J).\n"
        'norm hold "Drones next to a CCTV hold position":\n'
        "    forbid move_to(D, Dir) when blue(D), cctv_in_fire_range(D, _), move_target(D, Dir, _, _).\n")
    f = tmp_path / "edited.norms"
    f.write_text(text)
    kw = dict(grid=6, blue=3, red=2, seed=4, civilian_fraction=1.0, n_cctv=3)
    e_fast = learning.parallel_env(norms=str(f), mask_path="fast", **kw)
    e_slow = learning.parallel_env(norms=str(f), mask_path="clingo", **kw)
    obs_f, _ = e_fast.reset()
    obs_s, _ = e_slow.reset()
    for a in obs_f:
        assert obs_f[a]["action_mask"].tolist() == obs_s[a]["action_mask"].tolist()
    w = e_fast.world
    near = [a for a in obs_f if w.cctvs_in_fire_range(w.by_id[a])]
    far = [a for a in obs_f if a not in near]
    assert near and far
    for a in near:  # with a CCTV in range: no moves at all
        assert obs_f[a]["action_mask"][1:5].sum() == 0
    plain = learning.parallel_env(norms=NORMS, **kw)
    obs_p, _ = plain.reset()
    assert any(obs_p[a]["action_mask"][1:5].sum() > 0 for a in near)
    for a in far:
        assert obs_f[a]["action_mask"].tolist() == obs_p[a]["action_mask"].tolist()


@pytest.mark.parametrize("seed,blue", [(3, 6), (11, 12)])
def test_norm_activity_read_from_the_masks_evaluation_equals_a_fresh_evaluation(seed, blue):
    """A step's norm activity is read from the evaluation the drones' own masks made
    (``NormMasks._derived_norm_heads``: one evaluation per step); with the HQ's orders in the
    facts it must give the heads a fresh ``norm_heads`` evaluation gives, up to the text of
    the HQ norms' heads (which only say whether an order binds), and the same activity."""
    _engine()
    e = learning.parallel_env(grid=14, blue=blue, red=blue, seed=seed, norms=NORMS,
                              max_steps=25, red_policy="random")
    e.reset()
    nm, rng, checked = e.unwrapped.norm_masks, np.random.default_rng(seed), 0
    activity = nm.activity
    while e.agents:
        sugg = {a: int(rng.integers(len(e.catalogue))) for a in e.agents if rng.random() < 0.8}
        e.action_masks(sugg)
        facts = state_facts(e.unwrapped.world, e.unwrapped._suggested)
        derived, fresh = nm._derived_norm_heads(facts), nm.fast.norm_heads(facts)
        assert derived is not None
        for name in fresh:
            if name in nm.hq_norms:
                assert {d: len(h) for d, h in derived[name].items()} == \
                       {d: len(h) for d, h in fresh[name].items()}, name
            else:
                assert derived[name] == fresh[name], name
        possible = {a: [action_term(a, x, e.unwrapped.world)
                        for x in e.catalogue.actions(e.unwrapped.world, e.unwrapped.world.by_id[a])
                        if x is not None] for a in e.agents if a.startswith("b")}
        reuse, activity.reuse = activity.reuse, None
        want = activity.active(facts, possible)
        activity.reuse = reuse
        assert activity.active(facts, possible) == want
        checked += sum(bool(h) for h in fresh[nm.hq_norms[0]].values())
        e.step({a: int(rng.choice(np.flatnonzero(m))) for a, m in e.action_masks(sugg).items()})
    assert checked > 0  # orders bound some drones
    assert nm._derived_norm_heads(state_facts(e.unwrapped.world)) is None  # another state
