"""STATE's metrics against small cases computed by hand."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from state import metrics


def test_mde_counts_differing_pixels_over_the_grid():
    a = np.zeros((1, 4, 4), bool)
    b = a.copy()
    a[0, 0, 0] = a[0, 1, 1] = True
    b[0, 1, 1] = b[0, 3, 3] = True
    assert metrics.mde(a, b)[0] == pytest.approx(2 / 16)


def test_jsd_of_disjoint_histograms_is_one_bit_and_of_equal_ones_zero():
    assert metrics.jsd([1, 0], [0, 1]) == pytest.approx(1.0)
    assert metrics.jsd([2, 6], [1, 3]) == pytest.approx(0.0)


def test_jsd_hand_computed():
    # p = (1/2, 1/2), q = (1, 0): m = (3/4, 1/4)
    expected = 0.5 * (0.5 * math.log2(0.5 / 0.75) + 0.5 * math.log2(0.5 / 0.25)) + 0.5 * math.log2(1 / 0.75)
    assert metrics.jsd([1, 1], [1, 0]) == pytest.approx(expected)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 9), min_size=3, max_size=3), st.lists(st.integers(0, 9), min_size=3, max_size=3))
def test_jsd_is_symmetric_and_within_one_bit(p, q):
    if sum(p) == 0 or sum(q) == 0:
        return
    d = metrics.jsd(p, q)
    assert 0 <= d <= 1 + 1e-12
    assert d == pytest.approx(metrics.jsd(q, p))


def test_jsd_tl_uses_fixed_bins():
    real = np.zeros((2, 8, 8), bool)
    real[:, 0, :3] = True  # both length 3: bin [0, 100)
    far = np.zeros((2, 40, 40), bool)
    far[:, :, :] = True  # length 1600
    assert metrics.jsd_tl(real, real) == 0
    assert metrics.jsd_tl(real, far) == pytest.approx(1.0)  # lengths 3 and 1600: disjoint bins


def test_asset_visits_and_jsd_av():
    im = np.zeros((1, 2, 2), bool)
    im[0, 0, :] = True
    assets = np.array([[5.0, 95.0], [50.0, 50.0]])
    counts = metrics.asset_visits(im, assets)
    assert counts[0] == 1 and counts[-1] == 1 and counts.sum() == 2
    other = np.zeros((1, 2, 2), bool)
    other[0, 1, :] = True  # both at value 50: disjoint bins from the first
    assert metrics.jsd_av(im, other, assets, assets) == pytest.approx(1.0)
    assert metrics.jsd_av(im, np.zeros_like(im), assets, assets) == 1.0


def test_pairwise_ssim_identical_is_one_and_diverse_is_lower():
    a = np.zeros((3, 16, 16), bool)
    a[:, 4:8, 4:8] = True
    assert metrics.pairwise_ssim(a) == pytest.approx(1.0)
    b = a.copy()
    b[1] = False
    b[1, 10:14, 0:16] = True
    assert metrics.pairwise_ssim(b) < 0.9


def test_pairwise_ssim_matches_scikit_image_mean():
    from skimage.metrics import structural_similarity

    rng = np.random.default_rng(0)
    a = rng.random((3, 16, 16)) < 0.3
    pairs = [(0, 1), (0, 2), (1, 2)]
    want = np.mean([structural_similarity(a[i].astype(float), a[j].astype(float), data_range=1.0) for i, j in pairs])
    assert metrics.pairwise_ssim(a) == pytest.approx(want)


def test_mann_whitney_bonferroni_multiplies_and_caps():
    from scipy.stats import mannwhitneyu

    ours = np.array([0.1, 0.2, 0.3, 0.4])
    worse = np.array([1.0, 1.1, 1.2, 1.3])
    same = ours + 0.01
    p = metrics.bonferroni_mann_whitney(ours, {"worse": worse, "same": same})
    assert p["worse"] == pytest.approx(2 * mannwhitneyu(ours, worse, alternative="less").pvalue)
    # all four of ours below all four of worse: exact one-sided p = 1 / C(8, 4) = 1/70
    assert p["worse"] == pytest.approx(2 / 70)
    assert p["same"] <= 1.0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(0, 5), min_size=1, max_size=12), st.lists(st.integers(0, 5), min_size=1, max_size=12))
def test_separation_auc_is_roc_auc(pos, neg):
    from sklearn.metrics import roc_auc_score

    y = np.r_[np.ones(len(pos)), np.zeros(len(neg))]
    assert metrics.separation_auc(pos, neg) == pytest.approx(roc_auc_score(y, np.r_[pos, neg]))


def test_separation_auc_of_an_empty_set_is_nan():
    assert np.isnan(metrics.separation_auc([], [0.5]))


def test_jsd_lengths_is_jsd_tl_of_the_projections():
    rng = np.random.default_rng(0)
    a, b = rng.random((6, 128, 128)) < 0.02, rng.random((9, 128, 128)) < 0.05
    assert metrics.jsd_lengths(a.sum(axis=(1, 2)), b.sum(axis=(1, 2))) == metrics.jsd_tl(a, b)


def test_same_distribution_jsd_of_a_constant_pool_is_zero_and_samples_are_disjoint():
    pool = np.full(30, 150)
    assert (metrics.same_distribution_jsd(pool, 10, 10, metrics.jsd_lengths, draws=20) == 0).all()
    seen = []

    def record(a, b):
        seen.append((set(a), set(b)))
        return 0.0

    metrics.same_distribution_jsd(np.arange(25), 10, 10, record, draws=30, seed=1)
    assert all(len(a) == 10 == len(b) and not a & b for a, b in seen)
    with pytest.raises(ValueError, match="disjoint"):
        metrics.same_distribution_jsd(np.arange(15), 10, 10, record)


def test_two_real_samples_of_ten_lengths_are_far_above_the_seed_target():
    # the floor Table 3.2's JSD-TL is read against (docs/state.md): bimodal lengths, 10 per set
    rng = np.random.default_rng(0)
    pool = np.r_[rng.integers(20, 300, 20), rng.integers(600, 1500, 15)]
    floor = metrics.same_distribution_jsd(pool, 10, 10, metrics.jsd_lengths, draws=200)
    assert np.median(floor) > 0.1 and np.mean(floor <= 0.01) < 0.05
