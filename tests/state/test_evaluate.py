"""Table 3.2's layout and significance marks, from hand-made synthetic sets (fast)."""

import numpy as np
import pytest

from state.evaluate import SEED_TABLE, markdown_table, table


@pytest.fixture(scope="module")
def sets():
    rng = np.random.default_rng(0)
    n = 24
    labels = np.array([1] * 12 + [0] * 12)
    real = np.zeros((n, 32, 32), bool)
    for k in range(n):
        r = rng.integers(4, 28)
        real[k, r, 2:30] = True
    near = real.copy()
    near[:, 0, 0] = True                    # one pixel off: MDE 1/1024
    far = rng.random((n, 32, 32)) < 0.3     # about 300 pixels off
    assets = np.full((n, 32, 32), 50.0)
    return {"STATE": near, "Random Walk": far}, real, labels, assets


def test_state_near_the_real_shapes_beats_noise_significantly(sets):
    synthetic, real, labels, assets = sets
    rows = {r["method"]: r for r in table(synthetic, real, labels, assets, ssim_pairs=20)}
    assert rows["STATE"]["threatening MDE"] == pytest.approx(100 / 1024)
    assert rows["Random Walk"]["threatening p(STATE MDE lower)"] < 1e-3
    assert rows["STATE"]["safe significant vs all"] is True
    assert rows["STATE"]["safe JSD-AV"] == pytest.approx(0.0)  # every waypoint on value 50


def test_markdown_has_every_method_with_the_seed_numbers_beside(sets):
    synthetic, real, labels, assets = sets
    md = markdown_table(table(synthetic, real, labels, assets, ssim_pairs=20))
    assert md.count("\n") == 4  # header, rule, two methods
    assert f"[{SEED_TABLE['STATE'][0]:g}]" in md and "(STATE***)" in md
