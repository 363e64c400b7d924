"""Table 3.2 of the seed on the real shapes: for every labelled held-out flight, one synthetic
projection of the same class over the same region by every method (STATE, its ablations, the
baselines); MDE, SSIM, JSD-AV, JSD-TL per class; ``***`` where STATE's MDE is below a method's
with Bonferroni-corrected Mann-Whitney p < 0.001. Written as CSV and Markdown with the seed's
numbers beside ours, plus figures (real vs synthetic shapes, length and asset-value histograms).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from . import metrics
from .baselines import BASELINES, SLOW_BASELINES, make_baseline
from .geo import asset_map
from .io import write_json, write_text
from .model import StateConfig
from .train import Context, east_column, load_context, train, unseen_region_context

__all__ = ["ABLATIONS", "PROTOCOLS", "SEED_TABLE", "evaluate", "markdown_table", "table"]

#: holdout: the labelled flights split by time (earliest 75 % train); unseen-region: by place
#: (the flights on held-out sub-regions test, default the city's east column).
PROTOCOLS = ("holdout", "unseen-region")

#: Seed Table 3.2: (threatening MDE, SSIM, JSD-AV, JSD-TL, safe MDE, SSIM, JSD-AV, JSD-TL).
SEED_TABLE = {
    "Random Walk": (17.380, 0.9284, 0.0065, 0.0539, 15.040, 0.9529, 0.0042, 0.0249),
    "Monte Carlo": (15.400, 0.9440, 0.0051, 0.0502, 14.420, 0.9602, 0.0061, 0.0227),
    "LSTM": (5.2501, 0.8820, 0.0045, 0.0265, 3.1901, 0.9065, 0.0052, 0.0167),
    "VAE": (9.6102, 0.9782, 0.0025, 0.0426, 10.710, 0.9399, 0.0038, 0.0187),
    "Traj-GAN": (8.2873, 0.8561, 0.0040, 0.0282, 6.5236, 0.8255, 0.0043, 0.0174),
    "Diffusion-Synthesis": (15.213, 0.701, 0.0045, 0.0045, 14.643, 0.6950, 0.0052, 0.0100),
    "STATE": (1.2703, 0.6614, 0.0010, 0.0050, 1.6200, 0.6644, 0.0020, 0.0050),
    "w/o F": (8.640, 0.8203, 0.0020, 0.0457, 6.250, 0.8439, 0.0017, 0.0222),
    "w/o CLIP": (13.34, 0.6932, 0.0011, 0.0093, 19.94, 0.5230, 0.0019, 0.0035),
    "w/o M^T": (7.530, 0.9145, 0.0019, 0.0074, 4.950, 0.9260, 0.0023, 0.0065),
}
#: The ablations of seed 3.5.4.1 as configuration changes ("w/o CLIP": our default encoder is the
#: autoencoder, so the ablation swaps it for the histogram encoder, as the seed's does for CLIP).
ABLATIONS = {"w/o F": {"use_f": False}, "w/o CLIP": {"encoder": "histogram"}, "w/o M^T": {"lambda_t": 0.0}}
#: The baselines that train for ``cfg.baseline_epochs``.
TRAINED_BASELINES = ("LSTM", "VAE", "Traj-GAN", "Diffusion-Synthesis")
METRICS = ("MDE", "SSIM", "JSD-AV", "JSD-TL")
CLASSES = ((1, "threatening"), (0, "safe"))
SSIM_PAIRS = {"test": 100}  # pairs drawn per set for SSIM; other presets: 2000 (all pairs when fewer)


def _state_samples(cfg: StateConfig, ctx: Context, runs: Path, rows: np.ndarray, progress: bool) -> np.ndarray:
    trained = train(cfg, runs, ctx=ctx, progress=progress)
    theta = torch.as_tensor(ctx.shapes.label[rows], dtype=torch.float32)
    return trained.sample(ctx.f_of(rows), theta, torch.Generator().manual_seed(cfg.seed + 1))


def _scores(real, synth, real_av, synth_av, ssim_pairs: int) -> dict:
    return {"MDE": metrics.mde(real, synth), "SSIM": metrics.pairwise_ssim(synth, max_pairs=ssim_pairs),
            "JSD-AV": metrics.jsd_av(real, synth, real_av, synth_av),
            "JSD-TL": metrics.jsd_tl(real, synth) if synth.any() else 1.0}


def evaluate(cfg: StateConfig, out: Path, *, progress: bool = False, ctx: Context | None = None,
             protocol: str = "holdout", held_out: list[str] | None = None) -> list[dict]:
    """Run every method on the test flights of ``protocol`` and write ``table.csv``, ``table.md``
    and figures into ``out`` (the STATE runs into ``out/runs`` or ``out/runs-unseen-region``)."""
    from tqdm import tqdm

    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose from {', '.join(PROTOCOLS)}")
    out = Path(out)
    ctx = load_context(cfg) if ctx is None else ctx
    runs = out / "runs"
    if protocol == "unseen-region":
        held_out = east_column(cfg.sub_regions) if held_out is None else held_out
        ctx, runs = unseen_region_context(ctx, held_out), out / "runs-unseen-region"
    train_rows, test = ctx.shapes.train, ctx.shapes.test
    labels, real = ctx.shapes.label[test], ctx.shapes.images[test]
    assets = np.stack([asset_map(f) for f in ctx.tensors[ctx.flight_region[test]]])
    synthetic: dict[str, np.ndarray] = {}
    baselines = list(BASELINES) + (list(SLOW_BASELINES) if cfg.preset == "full" else [])
    methods = baselines + ["STATE", *ABLATIONS]
    f_train, f_test = ctx.tensors[ctx.flight_region[train_rows]], ctx.tensors[ctx.flight_region[test]]
    for name in tqdm(methods, desc="methods", unit="method", disable=not progress):
        if name in baselines:
            kwargs = {"epochs": cfg.baseline_epochs} if name in TRAINED_BASELINES else {}
            model = make_baseline(name, **kwargs).fit(ctx.shapes.images[train_rows], ctx.shapes.label[train_rows],
                                                      f_train, seed=cfg.seed)
            synthetic[name] = model.sample(labels, f_test, seed=cfg.seed + 1)
        else:
            variant = cfg if name == "STATE" else replace(cfg, **ABLATIONS[name])
            folder = "state" if name == "STATE" else name.replace("/", "").replace("^", "").replace(" ", "-").lower()
            synthetic[name] = _state_samples(variant, ctx, runs / folder, test, progress)
    rows = table(synthetic, real, labels, assets, ssim_pairs=SSIM_PAIRS.get(cfg.preset, 2000))
    _write(out, rows, cfg, protocol if protocol == "holdout" else f"{protocol}, held out {', '.join(held_out)}")
    _figures(out, real, labels, synthetic, assets)
    return rows


def table(synthetic: dict[str, np.ndarray], real, labels, assets, *, ssim_pairs: int = 2000) -> list[dict]:
    """Rows of Table 3.2 from each method's synthetic set (one projection per real flight,
    ``synthetic["STATE"]`` among them); MDE in % of pixels."""
    methods = list(synthetic)
    rows = {m: {"method": m} for m in methods}
    for c, cname in CLASSES:
        sel = labels == c
        scores = {m: _scores(real[sel], synthetic[m][sel], assets[sel], assets[sel], ssim_pairs) for m in methods}
        others = {m: scores[m]["MDE"] for m in methods if m != "STATE"}
        p = metrics.bonferroni_mann_whitney(scores["STATE"]["MDE"], others)
        for m in methods:
            for key in METRICS:
                value = scores[m][key]
                rows[m][f"{cname} {key}"] = float(np.mean(value) * 100 if key == "MDE" else value)
            rows[m][f"{cname} n"] = int(sel.sum())
            rows[m][f"{cname} p(STATE MDE lower)"] = p.get(m)
        rows["STATE"][f"{cname} significant vs all"] = bool(max(p.values()) < 1e-3)
    return list(rows.values())


def markdown_table(rows: list[dict]) -> str:
    head = ["Method"] + [f"{cname[:6].title()} {k}" for _, cname in CLASSES for k in METRICS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["method"]]
        seed = SEED_TABLE.get(r["method"])
        for ci, (_, cname) in enumerate(CLASSES):
            for ki, k in enumerate(METRICS):
                ours = r[f"{cname} {k}"]
                mark = ""
                p = r.get(f"{cname} p(STATE MDE lower)")
                if k == "MDE" and p is not None and p < 1e-3:
                    mark = " (STATE***)"
                theirs = f" [{seed[ci * 4 + ki]:g}]" if seed else ""
                cells.append(f"{ours:.4f}{mark}{theirs}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _write(out: Path, rows: list[dict], cfg: StateConfig, protocol: str) -> None:
    import pandas as pd

    frame = pd.DataFrame(rows)
    for name, values in SEED_TABLE.items():
        frame.loc[frame.method == name, [f"seed {c} {k}" for _, c in CLASSES for k in METRICS]] = values
    write_text(out / "table.csv", frame.to_csv(index=False))
    intro = (f"# Table 3.2 on the real shapes (preset {cfg.preset}, seed {cfg.seed}, protocol {protocol})\n\n"
             "Ours, then the seed's value in brackets. MDE in % of the 128x128 pixels (the seed does not "
             "state its scale). `(STATE***)`: STATE's per-flight MDE is lower than this method's with "
             "Bonferroni-corrected one-sided Mann-Whitney p < 0.001. "
             "Diffusion-Synthesis runs in the full preset only (docs/state.md).\n\n")
    write_text(out / "table.md", intro + markdown_table(rows))
    write_json(out / "table.json", rows)


def _figures(out: Path, real, labels, synthetic, assets) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .io import write_atomically_figure

    names = ["real", *synthetic]
    sets = {"real": real, **synthetic}
    fig, axes = plt.subplots(len(names), 4, figsize=(6, 1.6 * len(names)))
    picks = [*np.flatnonzero(labels == 1)[:2], *np.flatnonzero(labels == 0)[:2]]
    for i, name in enumerate(names):
        for j, k in enumerate(picks):
            axes[i, j].imshow(sets[name][k], cmap="gray", interpolation="nearest")
            axes[i, j].set_xticks([])
            axes[i, j].set_yticks([])
        axes[i, 0].set_ylabel(name, fontsize=7)
    write_atomically_figure(fig, out / "shapes.png")
    fig, (ax_len, ax_av) = plt.subplots(1, 2, figsize=(10, 4))
    for name in names:
        ax_len.hist(metrics.trajectory_lengths(sets[name]), metrics.LENGTH_BINS[:-1], histtype="step", label=name)
        counts = metrics.asset_visits(sets[name], assets)
        ax_av.plot(metrics.ASSET_BINS[:-1], counts / max(1, counts.sum()), marker="o", label=name)
    ax_len.set_xlabel("trajectory length (pixels on)")
    ax_av.set_xlabel("asset value bin")
    ax_av.set_ylabel("share of waypoints")
    ax_len.legend(fontsize=6)
    write_atomically_figure(fig, out / "histograms.png")
