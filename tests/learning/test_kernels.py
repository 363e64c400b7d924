"""The numba kernels (learning.kernels) against the numpy code they replace, bit for bit.

``learning.rewards`` keeps its numpy code as the reference where numba is absent; here both
paths run on the same random states and must give the same floats (``==``), and the kernels'
pairwise sum must be ``np.sum``.  The per-drone oracle (test_vectorised.py) checks the whole
step with the kernels on.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learning import kernels, red, rewards
from learning.rewards import RewardConfig
from learning.world import BLUE, RED, World, WorldConfig

needs_numba = pytest.mark.skipif(not kernels.ENABLED, reason="numba absent or GUARDIAN_NUMBA=0")


@needs_numba
@settings(max_examples=80, deadline=None)
@given(st.integers(0, 700), st.integers(0, 2**31))
def test_pairwise_sum_is_numpy_sum(n, seed):
    """Below 8, blocks of 8 up to 128 and the halving above, on values of mixed magnitude
    (where a different order shows in the last bits)."""
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-8, 9, n)
    assert kernels.pairwise_sum(a) == a.sum()


def random_world(seed: int, grid: int, n_blue: int, n_red: int, distance: str,
                 drain: float, view: int, stacking: str = "none",
                 outcome: str = "deterministic") -> World:
    cfg = WorldConfig(grid=(grid, grid), n_blue=n_blue, n_red=n_red, distance=distance,
                      battery_drain=drain, view_range=view, n_cctv=2, stacking=stacking,
                      outcome=outcome)
    w = World(cfg, seed=seed)
    rng = np.random.default_rng(seed)
    for d in w.drones:  # varied batteries (some down) and payloads, some cells destroyed
        d.battery = float(rng.choice([100.0, 40.0, 3.0, 0.5, 0.0]))
        d.payload = int(rng.integers(0, 4))
    w.values[rng.random(w.values.shape) < 0.3] = 0.0
    w.invalidate()
    return w


def both_paths(compute):
    """``compute()`` with the kernels and with the numpy reference (``compute`` starts from
    a fresh geometry cache, so no cached grid crosses over)."""
    got = []
    try:
        for enabled in (True, False):
            kernels.ENABLED = enabled
            got.append(compute())
    finally:
        kernels.ENABLED = True
    return got


@needs_numba
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), grid=st.integers(1, 20), n_blue=st.integers(1, 10),
       n_red=st.integers(0, 10), distance=st.sampled_from(["chebyshev", "manhattan", "euclidean"]),
       drain=st.sampled_from([0.5, 0.0, 30.0]), view=st.sampled_from([1, 5, 7]),
       mu=st.sampled_from([0.05, 1.0]), horizon=st.sampled_from([0, 2, 5, 9]),
       stacking=st.sampled_from(["none", "opponents"]),
       outcome=st.sampled_from(["deterministic", "uniform"]))
def test_kernels_equal_the_numpy_path(seed, grid, n_blue, n_red, distance, drain, view, mu,
                                      horizon, stacking, outcome):
    """team_owners, responsible_values (with and without the fire-at-own-cell what-if),
    danger_sums and greedy RED's picks: the same integers, floats and actions from both
    paths (view 7: windows of 225 cells, past one pairwise block)."""
    if n_blue + n_red > grid * grid:
        return
    rc = RewardConfig(mu=mu, danger_horizon=horizon)
    rng = np.random.default_rng(seed)
    w = random_world(seed, grid, n_blue, n_red, distance, drain, view, stacking, outcome)
    pos = rng.integers(0, grid, (12, 2))
    drone = rng.integers(0, len(w.drones), 12)
    centre = np.where(rng.random(12) < 0.5, np.nan, rng.uniform(0, 100, 12))
    battery = rng.choice([100.0, 3.0, 0.4, 0.0], 12)
    payload = rng.integers(0, 3, 12)

    def compute():
        w.invalidate()
        out = []
        for team in (BLUE, RED):
            owners = rewards.team_owners(w, team)
            out += list(owners) + [rewards.owner_grid(w, team)]
            out += [rewards.responsible_values(w, owners, drone, pos, c) for c in (None, centre)]
        out += [rewards.danger_sums(w, rc, pos, battery, payload, c) for c in (None, centre)]
        for team in (BLUE, RED):  # greedy RED's picks, and the same policy for BLUE
            out.append(np.array([str(a) for a in red.greedy_actions(w, w.alive(team), rc)]))
        return out

    with_kernels, with_numpy = both_paths(compute)
    for k, (a, b) in enumerate(zip(with_kernels, with_numpy)):
        assert a.dtype == b.dtype and np.array_equal(a, b), k
    for team in (BLUE, RED):  # every best score, not only the argmax it decides
        drones = w.alive(team)
        if drones:
            table = red._GreedyTable(w, drones, rc).scores()[0]
            assert np.array_equal(red.kernel_scores(w, drones, rc)[2], table.max(axis=1))


@needs_numba
def test_a_seeded_episode_is_the_same_with_and_without_kernels():
    """64x64, 24 v 24, greedy RED: rewards and observations of 40 steps, both paths."""
    import learning

    def play():
        env = learning.parallel_env(grid=64, blue=24, norms=None, seed=4, max_steps=40)
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(4)
        trace = []
        while env.agents:
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
            obs, rew, *_ = env.step(acts)
            trace.append((rew, {a: o["observation"].tobytes() for a, o in obs.items()}))
        return trace

    with_kernels, with_numpy = both_paths(play)
    assert with_kernels == with_numpy


@needs_numba
@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), grid=st.integers(1, 16), n_blue=st.integers(1, 8),
       n_red=st.integers(0, 8), n_cctv=st.integers(0, 3),
       distance=st.sampled_from(["chebyshev", "manhattan", "euclidean"]))
def test_geometry_kernel_equals_numpy(seed, grid, n_blue, n_red, n_cctv, distance):
    """``World._geometry`` with and without the kernel: the same occupancy (two drones
    stacked on one cell included: the last one is the cell's) and distances."""
    if n_blue + n_red > grid * grid:
        return
    w = World(WorldConfig(grid=(grid, grid), n_blue=n_blue, n_red=n_red, n_cctv=n_cctv,
                          distance=distance), seed=seed)
    rng = np.random.default_rng(seed)
    for d in w.drones:  # some down, some stacked on a neighbour's cell
        d.battery = float(rng.choice([100.0, 0.0]))
        if rng.random() < 0.3:
            d.pos = w.drones[int(rng.integers(len(w.drones)))].pos

    def compute():
        w.invalidate()
        return w._geometry()

    with_kernels, with_numpy = both_paths(compute)
    assert with_kernels.keys() == with_numpy.keys()
    for key, value in with_kernels.items():
        assert value.dtype == with_numpy[key].dtype and np.array_equal(value, with_numpy[key]), key


@needs_numba
@pytest.mark.parametrize("config", [dict(grid=12, blue=4, ratio="1:2", distance="euclidean"),
                                    dict(grid=20, blue=6, red_policy="external", view_range=3)])
def test_observations_equal_numpy(config):
    """The observation vectors (RED observers' swapped channels included) of a few steps."""
    import learning

    def play():
        env = learning.parallel_env(norms=None, seed=2, max_steps=8, **config)
        obs, _ = env.reset(seed=2)
        rng = np.random.default_rng(2)
        trace = [{a: o["observation"].tobytes() for a, o in obs.items()}]
        while env.agents:
            acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
            obs, *_ = env.step(acts)
            trace.append({a: o["observation"].tobytes() for a, o in obs.items()})
        return trace

    with_kernels, with_numpy = both_paths(play)
    assert with_kernels == with_numpy


@needs_numba
@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31), st.integers(0, 6), st.integers(0, 12), st.integers(0, 5))
def test_first_in_order_equals_the_stable_argsort(seed, rows, cols, width):
    """The fire-target slots: nearest first, ties by column (few distinct distances, so
    ties are common), -1 past the last."""
    from learning.world import _first_in_order

    rng = np.random.default_rng(seed)
    dist = rng.integers(0, 4, (rows, cols)).astype(np.float64)
    within = rng.random((rows, cols)) < 0.6
    with_kernels, with_numpy = both_paths(lambda: _first_in_order(dist, within, width))
    assert with_kernels.dtype == with_numpy.dtype and np.array_equal(with_kernels, with_numpy)


def test_without_numba_the_numpy_path_runs():
    """numba absent (its import fails): ``kernels.ENABLED`` is False and a step runs."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; sys.modules['numba'] = None; import learning; from learning import kernels; "
            "env = learning.parallel_env(grid=8, blue=2, norms=None, seed=0); env.reset(seed=0); "
            "env.step({}); print(kernels.ENABLED)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(__file__).parent, check=True)
    assert done.stdout.strip().splitlines()[-1] == "False"


def test_numba_is_imported_on_the_first_kernel_call_not_with_the_module():
    """``import learning.world`` leaves numba unimported (it cost every importing process
    ~0.19 s); the first kernel call imports it and njits all kernels together, after which the
    module's names are the dispatchers themselves (no stub left in the callers' way)."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; import learning.world; from learning import kernels; "
            "print('numba' in sys.modules, kernels.ENABLED); "
            "import numpy as np; kernels.pairwise_sum(np.ones(3)); "
            "print('numba' in sys.modules, type(kernels.pairwise_sum).__name__, "
            "type(kernels._block_sum).__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=Path(__file__).parent, check=True)
    before, after = done.stdout.strip().splitlines()[-2:]
    assert before.split()[0] == "False"
    if before.split()[1] == "True":  # numba installed and GUARDIAN_NUMBA not 0
        assert after.split() == ["True", "CPUDispatcher", "CPUDispatcher"]
