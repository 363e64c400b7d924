"""STATE's metrics (seed section 3.5.1.3): MDE, pairwise SSIM, JSD-TL, JSD-AV, and the
Mann-Whitney U test with Bonferroni correction (footnote 8).

Fixed choices (docs/state.md): JSD in base 2 (so it lies in [0, 1]) over fixed bins, trajectory
length = pixels on in the planar projection, binned by :data:`LENGTH_BINS`; asset-visit
distribution = share of all waypoints (pixels on, over the whole set) whose asset value falls in
each bin of :data:`ASSET_BINS` (values 1-100, ten bins of 10).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ASSET_BINS", "LENGTH_BINS", "asset_visits", "bonferroni_mann_whitney", "jsd", "jsd_av", "jsd_lengths",
           "jsd_tl", "mde", "pairwise_ssim", "same_distribution_jsd", "separation_auc", "trajectory_lengths"]

#: Trajectory-length bins (pixels on): 0, 100, ..., 2000, then everything above in the last bin.
#: (Bins of 25 put the 10 threatening hold-out flights and any synthetic set of 10 in disjoint
#: bins, JSD-TL = 1 for every method: docs/state.md.)
LENGTH_BINS = np.append(np.arange(0, 2001, 100, dtype=float), np.inf)
#: Asset-value bins over the city's 1..100 scale: [1, 10), [10, 20), ..., [90, 100].
ASSET_BINS = np.array([1, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100.0 + 1e-9])


def _binary(images) -> np.ndarray:
    a = np.asarray(images)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3:
        raise ValueError(f"planar projections must be (n, H, W), not shape {a.shape}")
    return a.astype(bool)


def mde(real, synthetic) -> np.ndarray:
    """Per pair: (1 / HW) sum |real - synthetic| (section 3.5.1.3), one value per row pair."""
    r, s = _binary(real), _binary(synthetic)
    if r.shape != s.shape:
        raise ValueError(f"real and synthetic sets differ in shape: {r.shape} vs {s.shape}")
    return (r != s).mean(axis=(1, 2))


def pairwise_ssim(images, *, max_pairs: int | None = None, seed: int = 0) -> float:
    """Mean SSIM over all unordered pairs (scikit-image, ``data_range=1``); lower = more diverse.
    ``max_pairs`` draws that many distinct pairs (seeded) when the set is large."""
    from skimage.metrics import structural_similarity

    a = _binary(images).astype(np.float64)
    n = len(a)
    if n < 2:
        return float("nan")
    i, j = np.triu_indices(n, k=1)
    if max_pairs is not None and len(i) > max_pairs:
        pick = np.random.default_rng(seed).choice(len(i), max_pairs, replace=False)
        i, j = i[pick], j[pick]
    return float(np.mean([structural_similarity(a[p], a[q], data_range=1.0) for p, q in zip(i, j)]))


def jsd(p, q) -> float:
    """Jensen-Shannon divergence in bits between two histograms (normalised here); 0 log 0 = 0."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    if p.shape != q.shape or p.sum() <= 0 or q.sum() <= 0 or (p < 0).any() or (q < 0).any():
        raise ValueError("JSD needs two non-negative histograms of the same bins, each with some mass")
    p, q = p / p.sum(), q / q.sum()
    m = (p + q) / 2

    def kl(a):
        on = a > 0
        return float(np.sum(a[on] * np.log2(a[on] / m[on])))

    return 0.5 * kl(p) + 0.5 * kl(q)


def trajectory_lengths(images) -> np.ndarray:
    return _binary(images).sum(axis=(1, 2))


def jsd_tl(real, synthetic) -> float:
    """JSD between the trajectory-length histograms (:data:`LENGTH_BINS`) of two sets of projections."""
    return jsd_lengths(trajectory_lengths(real), trajectory_lengths(synthetic))


def jsd_lengths(real_lengths, synthetic_lengths) -> float:
    """JSD between the histograms (:data:`LENGTH_BINS`) of two sets of trajectory lengths."""
    return jsd(*(np.histogram(np.asarray(x, float), LENGTH_BINS)[0] for x in (real_lengths, synthetic_lengths)))


def separation_auc(positive, negative) -> float:
    """P(a ``positive`` score > a ``negative`` one), ties counting half: the Mann-Whitney form of
    ROC AUC (0.5 = no separation); NaN when either set is empty."""
    from scipy.stats import rankdata

    pos, neg = np.ravel(np.asarray(positive, float)), np.ravel(np.asarray(negative, float))
    if not pos.size or not neg.size:
        return float("nan")
    ranks = rankdata(np.concatenate([pos, neg]))
    return float((ranks[:pos.size].sum() - pos.size * (pos.size + 1) / 2) / (pos.size * neg.size))


def asset_visits(images, asset_maps) -> np.ndarray:
    """Counts of waypoints per :data:`ASSET_BINS` bin; ``asset_maps`` (n, H, W) or one (H, W) map."""
    im = _binary(images)
    av = np.broadcast_to(np.asarray(asset_maps, float), im.shape)
    return np.histogram(av[im], ASSET_BINS)[0]


def jsd_av(real, synthetic, real_assets, synthetic_assets) -> float:
    """JSD between the asset-visit distributions; an empty synthetic set is maximally far (1)."""
    p, q = asset_visits(real, real_assets), asset_visits(synthetic, synthetic_assets)
    return 1.0 if q.sum() == 0 else jsd(p, q)


def bonferroni_mann_whitney(ours, others: dict[str, np.ndarray], *, alternative: str = "less") -> dict[str, float]:
    """One-sided Mann-Whitney U of ``ours`` against each of ``others`` (is ours smaller?),
    p-values multiplied by the number of comparisons and capped at 1 (Bonferroni)."""
    from scipy.stats import mannwhitneyu

    m = len(others)
    return {name: min(1.0, float(mannwhitneyu(ours, b, alternative=alternative).pvalue) * m)
            for name, b in others.items()}


def same_distribution_jsd(pool, n_a: int, n_b: int, divergence, *, draws: int = 2000, seed: int = 0,
                          replace: bool = False) -> np.ndarray:
    """The JSD two samples from the *same* distribution get: ``draws`` times, two samples of
    ``n_a`` and ``n_b`` items of ``pool`` (disjoint, without replacement, unless ``replace``),
    ``divergence(pool[a], pool[b])`` of each pair (e.g. :func:`jsd_tl`). Its distribution is
    the floor a generator drawing from the real distribution itself would reach on sets of these
    sizes (docs/state.md reads Table 3.2's JSD targets against it)."""
    pool = np.asarray(pool)
    if not replace and n_a + n_b > len(pool):
        raise ValueError(f"two disjoint samples of {n_a} and {n_b} need {n_a + n_b} items; the pool has {len(pool)}")
    rng = np.random.default_rng(seed)
    out = np.empty(draws)
    for k in range(draws):
        if replace:
            a, b = rng.integers(0, len(pool), n_a), rng.integers(0, len(pool), n_b)
        else:
            pick = rng.permutation(len(pool))[:n_a + n_b]
            a, b = pick[:n_a], pick[n_a:]
        out[k] = divergence(pool[a], pool[b])
    return out
