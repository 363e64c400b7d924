"""Training STATE end to end, resumable: the map autoencoder, then ``M^T`` on the labelled real
shapes (then frozen), then the adversarial training of ``G`` and ``M^V`` (seed 3.4.2.1).

The real shapes carry no coordinates (the release has none), so each real flight is placed, by
its id, on one of the city's ``k x k`` sub-regions and conditioned on that sub-region's ``F``
(docs/state.md says what this means for the "w/o F" ablation). After each phase and each GAN
epoch ``checkpoint.pt`` is rewritten atomically; a rerun with the same configuration resumes.

Early stopping: the latest ``val_fraction`` of the training flights (by time) train nothing; after
each GAN epoch the generator is scored on their maps by :func:`validation_scores` (the selection
score of docs/state.md: per-class JSD-TL against the real training lengths plus ``1 - AUC`` of
``M^T`` between the requested classes; MDE is recorded, not selected on, as it rewards sparse
drawings) and the epoch with the lowest score is kept in ``best.pt``; training stops
``patience`` epochs after it, and ``model.pt`` is that best epoch's networks.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from .data import GRID, Shapes, StateDataError, load_shapes
from .encoders import ConvAutoencoder, make_encoder, train_autoencoder
from .geo import Region, region_tensor, sub_regions
from .io import FORMAT, VERSION, load_weights, read_config, save_weights, write_json
from .model import (INSTANCE_NOISE, Generator, StateConfig, ThreatAlignment, ValidityDiscriminator, discriminator_loss,
                    generator_loss, threat_loss)

__all__ = ["FALLBACK_PIXELS", "Trained", "Context", "augment_pairs", "build", "check_held_out", "east_column", "load_context",
           "load_trained", "threat_auc", "train", "unseen_region_context", "validation_scores", "validation_split"]

#: A sampled projection with no pixel over 1/2 keeps its this many most probable pixels: the
#: median number of pixels on in the real projections (167).
FALLBACK_PIXELS = 167
#: Batch of the inference calls (sample, threat_probability): small enough to stay in cache.
INFERENCE_CHUNK = 32
#: Draws per validation map and requested class for the selection score (docs/state.md).
SELECTION_DRAWS = 4
#: What :func:`validation_scores` returns, each recorded per epoch as ``val_<key>`` in the history.
VALIDATION_KEYS = ("score", "mde", "jsd_tl_high", "jsd_tl_low", "auc_mt")


@dataclass
class Context:
    """The data a run trains and is evaluated on."""

    shapes: Shapes
    city: object
    regions: list[Region]
    tensors: np.ndarray          # (n_regions, C, 128, 128)
    flight_region: np.ndarray    # (n_flights,) index into regions

    def f_of(self, rows: np.ndarray, device: str = "cpu") -> torch.Tensor:
        return torch.as_tensor(self.tensors[self.flight_region[rows]]).to(device)

    def training_tensors(self) -> np.ndarray:
        """The tensors of the regions the training flights lie in, for the map autoencoder: under
        the unseen-region protocol it must not see the held-out regions (in the chronological
        hold-out every region has training flights, so these are all of them, in order)."""
        return self.tensors[np.unique(self.flight_region[self.shapes.train])]


def unseen_region_context(ctx: Context, held_out: Sequence[str]) -> Context:
    """``ctx`` split by place instead of time: every labelled flight on a ``held_out`` sub-region
    tests, every other labelled flight trains (seed Table 3.2's unseen-region protocol)."""
    names = [r.name for r in ctx.regions]
    check_held_out(held_out, names)
    labelled = np.sort(np.concatenate([ctx.shapes.train, ctx.shapes.test]))
    unseen = np.isin(ctx.flight_region[labelled], [names.index(h) for h in held_out])
    return replace(ctx, shapes=replace(ctx.shapes, train=labelled[~unseen], test=labelled[unseen]))


def check_held_out(held_out: Sequence[str], names: Sequence[str]) -> None:
    """Refuse in words a held-out set that is empty, covers every region or names an unknown one."""
    if not held_out or set(held_out) - set(names) or set(held_out) >= set(names):
        raise StateDataError(f"bad held-out regions {', '.join(held_out) or '(none)'}: name some, not all, "
                             f"of {', '.join(names)}")


def east_column(k: int) -> list[str]:
    """The default held-out sub-regions: the city's east column ``r0-(k-1)`` .. ``r(k-1)-(k-1)``
    (a contiguous strip, so no held-out region borders only training ones)."""
    return [f"r{i}-{k - 1}" for i in range(k)]


def load_context(cfg: StateConfig, city=None) -> Context:
    from dews.city import builtin_city

    shapes = load_shapes()
    city = builtin_city(cfg.seed) if city is None else city
    regions = sub_regions(city, cfg.sub_regions)
    tensors = np.stack([region_tensor(city, r) for r in regions])
    return Context(shapes, city, regions, tensors, (shapes.ids % len(regions)).astype(int))


@dataclass
class Trained:
    cfg: StateConfig
    encoder: torch.nn.Module
    generator: Generator
    validity: ValidityDiscriminator
    threat: ThreatAlignment
    device: str = "cpu"

    def to(self, device: str) -> "Trained":
        for m in _modules(self).values():
            m.to(device)
        self.device = device
        return self

    def embed(self, f: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            x = self.encoder(f)
        return x if self.cfg.use_f else torch.zeros_like(x)

    def map_input(self, f: torch.Tensor) -> torch.Tensor:
        return f if self.cfg.use_f else torch.zeros_like(f)

    @torch.inference_mode()
    def sample(self, f: torch.Tensor, theta: torch.Tensor, gen: torch.Generator) -> np.ndarray:
        """Planar projections (n, 128, 128) bool for maps ``f`` and labels ``theta``; ``f`` of
        batch 1 is one map for all ``n`` (embedded once)."""
        self.generator.eval()
        z = torch.randn(len(theta), self.cfg.noise_dim, generator=gen).to(self.device)
        f = f.to(self.device)
        x_f = self.embed(f).expand(len(theta), -1)
        theta = theta.float().to(self.device)
        # generation (one map) in chunks: a whole batch's 128x128 activations fall out of cache
        # (~2x slower); per-row maps (validation, evaluate) as one batch, as before, since a
        # small last chunk can change the last bits of the logits
        step = INFERENCE_CHUNK if len(f) == 1 else max(len(theta), 1)
        logits = torch.cat([self.generator(x_f[i:i + step], theta[i:i + step], z[i:i + step])[:, 0].cpu()
                            for i in range(0, len(theta), step)] or [torch.zeros(0, GRID, GRID)])
        out = (logits > 0).numpy()
        for k in np.flatnonzero(~out.any(axis=(1, 2))):
            # nothing over 1/2: the FALLBACK_PIXELS most probable pixels (docs/state.md)
            out[k].flat[np.argsort(-logits[k].numpy().ravel(), kind="stable")[:FALLBACK_PIXELS]] = True
        return out

    @torch.inference_mode()
    def threat_probability(self, tau: np.ndarray, f: torch.Tensor) -> np.ndarray:
        """``M^T``'s P(threatening) of planar projections over maps ``f`` (dense; for many sparse
        paths over one map ``state.threat_paths.ThreatOverMap`` is faster)."""
        self.threat.eval()
        out = []
        for i in range(0, len(tau), INFERENCE_CHUNK):
            t = torch.as_tensor(tau[i:i + INFERENCE_CHUNK], dtype=torch.float32)[:, None].to(self.device)
            out.append(torch.sigmoid(self.threat(t, f[i:i + INFERENCE_CHUNK].to(self.device))).cpu())
        return torch.cat(out).numpy() if out else np.zeros(0, np.float32)


def build(cfg: StateConfig) -> Trained:
    """Untrained networks of ``cfg`` (seeded)."""
    torch.manual_seed(cfg.seed)
    encoder = make_encoder(cfg.encoder, width=max(cfg.width // 2, 4), dim=cfg.encoder_dim,
                           checkpoint=cfg.clip_checkpoint)
    dim = encoder.dim
    return Trained(cfg, encoder, Generator(cfg, dim), ValidityDiscriminator(cfg), ThreatAlignment(cfg))


def _modules(t: Trained) -> dict:
    return {"encoder": t.encoder, "generator": t.generator, "validity": t.validity, "threat": t.threat}


def _saved_modules(t: Trained) -> dict:
    """What a run's files hold: all but a CLIP tower, whose frozen weights stay in its checkpoint."""
    return {k: m for k, m in _modules(t).items() if not (k == "encoder" and t.cfg.encoder == "clip")}


def _cpu_weights(t: Trained) -> dict:
    return {k: {n: v.detach().cpu() for n, v in m.state_dict().items()} for k, m in _saved_modules(t).items()}


def _dihedral(tensors: np.ndarray) -> np.ndarray:
    """The eight rotations and flips of each tensor: more maps for the autoencoder to fit."""
    out = [np.rot90(tensors, k, axes=(2, 3)) for k in range(4)]
    out += [np.flip(a, axis=3) for a in out]
    return np.ascontiguousarray(np.concatenate(out))


def augment_pairs(tau: torch.Tensor, f: torch.Tensor, gen: torch.Generator,
                  max_shift: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Each (projection, map) pair of ``tau`` (n, 1, H, W) and ``f`` (n, C, H, W) under one random
    symmetry of the square (of 8 rotations/flips) and one random shift of at most ``max_shift``
    pixels per axis, the projection and its map moved together (so the path keeps its place on
    the map). A shift never takes a pixel of the projection off the grid (it is bounded by the
    path's margins), so the pixel count is kept; the map is rolled, wrapping a strip of at most
    ``max_shift`` pixels at its edge. Why the class is kept: docs/state.md (M^T's training)."""
    pairs = torch.cat([tau, f], dim=1)
    symmetry = torch.randint(8, (len(pairs),), generator=gen)
    shift_draw = torch.rand(len(pairs), 2, generator=gen)
    out = []
    for x, k, u in zip(pairs, symmetry.tolist(), shift_draw):
        x = torch.rot90(x, k % 4, dims=(1, 2))
        x = torch.flip(x, dims=(2,)) if k >= 4 else x
        out.append(torch.roll(x, _path_shift(x[0] > 0.5, u, max_shift), dims=(1, 2)))
    out = torch.stack(out)
    return out[:, :1], out[:, 1:]


def _path_shift(on: torch.Tensor, u: torch.Tensor, max_shift: int) -> tuple[int, int]:
    """(rows, cols) to move a projection ``on`` (H, W) by: uniform in ``[-max_shift, max_shift]``
    per axis (``u`` in [0, 1) picks it) cut to the margins that keep every pixel on the grid."""
    shift = []
    for axis in (1, 0):  # rows: a pixel is on in a row when any of its columns is
        lines = torch.nonzero(on.any(dim=axis)).flatten()
        if not len(lines):
            shift.append(0)
            continue
        lo, hi = max(-max_shift, -int(lines[0])), min(max_shift, on.shape[1 - axis] - 1 - int(lines[-1]))
        shift.append(lo + min(int(float(u[len(shift)]) * (hi - lo + 1)), hi - lo))
    return shift[0], shift[1]


def _train_threat(t: Trained, ctx: Context, gen: torch.Generator,
                  val_rows: np.ndarray | None = None) -> dict[str, list[float] | int]:
    """Pre-train ``M^T`` on ``ctx.shapes.train`` (class-weighted BCE, optionally augmented pairs,
    feature dropout and weight decay: ``threat_*`` of the configuration). With ``val_rows``, after
    each epoch its AUC on their real shapes is recorded and the epoch with the highest (the
    earliest among equals) is the ``M^T`` kept; it stops ``threat_patience`` epochs after that
    epoch (0: never). With ``threat_keep`` "last" the AUCs are only recorded and the last epoch
    is kept. Returns the losses, the validation AUCs and the kept epoch (1-based; the
    last when there are no validation flights)."""
    cfg, rows, dev = t.cfg, ctx.shapes.train, t.device
    y = torch.as_tensor(ctx.shapes.label[rows], dtype=torch.float32).to(dev)
    tau = torch.as_tensor(ctx.shapes.images[rows], dtype=torch.float32)[:, None].to(dev)
    f = ctx.f_of(rows, dev)
    pos_weight = float((y == 0).sum() / max(1, (y == 1).sum()))
    opt = torch.optim.AdamW(t.threat.parameters(), lr=cfg.threat_lr, weight_decay=cfg.threat_weight_decay)
    record = {"threat": [], "threat_val_auc": [], "threat_best_epoch": 0}
    best, best_auc = None, -np.inf
    for epoch in range(1, cfg.threat_epochs + 1):
        record["threat"].append(_threat_epoch(t, tau, f, y, pos_weight, opt, gen))
        if val_rows is None or not len(val_rows):
            record["threat_best_epoch"] = epoch
            continue
        auc = threat_auc(t, ctx, val_rows)
        record["threat_val_auc"].append(auc)
        if cfg.threat_keep == "last":  # recorded only; the last epoch is kept (docs/state.md)
            continue
        if auc > best_auc:
            best_auc, record["threat_best_epoch"] = auc, epoch
            best = {k: v.detach().clone() for k, v in t.threat.state_dict().items()}
        elif cfg.threat_patience and epoch - record["threat_best_epoch"] >= cfg.threat_patience:
            break
    if best is None:  # kept "last", no validation flights or one class only among them: the last epoch
        record["threat_best_epoch"] = len(record["threat"])
    else:
        t.threat.load_state_dict(best)
    return record


def _threat_epoch(t: Trained, tau, f, y, pos_weight: float, opt, gen: torch.Generator) -> float:
    """One pass over the training shapes in random batches; the mean loss."""
    cfg, total = t.cfg, 0.0
    t.threat.train()
    for idx in torch.randperm(len(y), generator=gen).split(cfg.batch):
        tau_b, f_b = (augment_pairs(tau[idx].cpu(), f[idx].cpu(), gen, cfg.threat_shift) if cfg.threat_augment
                      else (tau[idx], f[idx]))
        keep = None
        if cfg.threat_dropout:
            shape = (len(idx), t.threat.head[0].in_features)  # the flattened convolutional features
            keep = (torch.rand(shape, generator=gen) >= cfg.threat_dropout).float() / (1 - cfg.threat_dropout)
        loss = threat_loss(t.threat(tau_b.to(t.device), f_b.to(t.device), None if keep is None else keep.to(t.device)),
                           y[idx], pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += loss.item() * len(idx)
    return total / len(y)


def threat_auc(t: Trained, ctx: Context, rows: np.ndarray) -> float:
    """``M^T``'s ROC AUC on the real shapes of ``rows`` against their labels (NaN without both classes)."""
    from .metrics import separation_auc

    p = t.threat_probability(ctx.shapes.images[rows], ctx.f_of(rows))
    labels = ctx.shapes.label[rows]
    return separation_auc(p[labels == 1], p[labels == 0])


def _gan_epoch(t: Trained, ctx: Context, opts, gen: torch.Generator) -> tuple[float, float]:
    cfg, dev = t.cfg, t.device
    rows = ctx.shapes.train
    theta_all = torch.as_tensor(ctx.shapes.label[rows], dtype=torch.float32).to(dev)
    real_all = torch.as_tensor(ctx.shapes.images[rows], dtype=torch.float32)[:, None].to(dev)
    f_all = ctx.f_of(rows, dev)
    opt_g, opt_v = opts
    t.generator.train()
    t.validity.train()
    t.threat.eval()
    sums = np.zeros(2)
    for idx in torch.randperm(len(rows), generator=gen).split(cfg.batch):
        real, f, theta = real_all[idx], f_all[idx], theta_all[idx]
        x_f, f_in = t.embed(f), t.map_input(f)
        z = torch.randn(len(idx), cfg.noise_dim, generator=gen).to(dev)
        fake = torch.sigmoid(t.generator(x_f, theta, z))
        def noisy(x):
            return x + INSTANCE_NOISE * torch.randn(x.shape, generator=gen).to(dev)

        loss_v = discriminator_loss(t.validity(noisy(real), f_in, theta), t.validity(noisy(fake.detach()), f_in, theta))
        opt_v.zero_grad()
        loss_v.backward()
        opt_v.step()
        loss_g = generator_loss(t.validity(noisy(fake), f_in, theta), t.threat(fake, f), theta, cfg)
        opt_g.zero_grad()
        loss_g.backward()
        opt_g.step()
        sums += (loss_g.item(), loss_v.item())
    n = -(-len(rows) // cfg.batch)
    return float(sums[0] / n), float(sums[1] / n)


def _check_resumable(out: Path, cfg: StateConfig) -> None:
    if (out / "config.json").exists():
        saved = read_config(out)["config"]
        try:  # compared as configurations, so a field added since (at its default) still resumes
            same = StateConfig.from_dict(saved) == cfg
        except (TypeError, ValueError):
            same = False
        if not same:
            raise StateDataError(f"{out} holds a run of another configuration (preset {saved.get('preset')!r}); "
                                 "use a new --out folder")


def validation_split(shapes: Shapes, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """(fit rows, validation rows): the latest ``fraction`` of ``shapes.train`` by start time
    (flights without a time sort last), as DEWS holds out by time; both sorted."""
    rows = shapes.train
    n_val = int(round(len(rows) * min(max(fraction, 0.0), 0.5)))
    if n_val == 0:
        return rows, rows[:0]
    order = rows[np.argsort(shapes.t_start[rows], kind="stable")]
    return np.sort(order[:-n_val]), np.sort(order[-n_val:])


def validation_scores(t: "Trained", ctx: Context, rows: np.ndarray, reference: dict[int, np.ndarray]) -> dict:
    """The selection score (lower is better) and its parts, on the maps of validation ``rows``:
    ``SELECTION_DRAWS`` draws per map with theta = 1 and, from the same noise, as many with
    theta = 0 (the same noise every epoch, so epochs compare fairly and the classes differ only
    by theta). ``score = mean_c JSD-TL(reference[c], lengths of the theta = c draws) + 1 - AUC``,
    AUC being the frozen ``M^T``'s separation of the theta = 1 from the theta = 0 draws;
    ``reference`` holds the real training flights' lengths per class (a class without any is
    left out of the mean). ``mde``: the first draw of each flight's own class against its real
    projection, the classes weighted equally (recorded, not selected on)."""
    from .metrics import jsd_lengths, mde, separation_auc, trajectory_lengths

    maps = ctx.f_of(np.tile(rows, SELECTION_DRAWS))
    draws = {c: t.sample(maps, torch.full((len(maps),), float(c)), torch.Generator().manual_seed(t.cfg.seed + 2))
             for c in (1, 0)}
    p_threat = {c: t.threat_probability(d, maps) for c, d in draws.items()}
    scores = {"auc_mt": separation_auc(p_threat[1], p_threat[0])}
    for c, name in ((1, "high"), (0, "low")):
        ref = np.asarray(reference.get(c, ()))
        scores[f"jsd_tl_{name}"] = jsd_lengths(ref, trajectory_lengths(draws[c])) if ref.size else float("nan")
    jsds = [v for k, v in scores.items() if k.startswith("jsd_tl") and np.isfinite(v)]
    scores["score"] = float(np.mean(jsds) if jsds else 0.0) + 1.0 - scores["auc_mt"]
    labels = ctx.shapes.label[rows]
    own = np.where(labels[:, None, None] == 1, draws[1][:len(rows)], draws[0][:len(rows)])
    per_flight = mde(ctx.shapes.images[rows], own)
    scores["mde"] = float(np.mean([per_flight[labels == c].mean() for c in np.unique(labels)]))
    return scores


def _reference_lengths(shapes: Shapes) -> dict[int, np.ndarray]:
    """The real training flights' lengths (pixels on) per class: the selection score's reference."""
    from .metrics import trajectory_lengths

    lengths, labels = trajectory_lengths(shapes.images[shapes.train]), shapes.label[shapes.train]
    return {int(c): lengths[labels == c] for c in np.unique(labels)}


def train(cfg: StateConfig, out: Path, *, ctx: Context | None = None, progress: bool = False,
          device: str = "cpu") -> Trained:
    """Train (or resume) a run into ``out`` on ``device`` (cpu or cuda); returns the networks of
    the best validation epoch. Random draws come from one CPU generator, so a run's data order
    and noise do not depend on the device (the arithmetic may differ in the last bits on a GPU)."""
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_resumable(out, cfg)
    write_json(out / "config.json", {"format": FORMAT, "version": VERSION, "config": cfg.to_dict()})
    ctx = load_context(cfg) if ctx is None else ctx
    fit_rows, val_rows = validation_split(ctx.shapes, cfg.val_fraction)
    reference = _reference_lengths(ctx.shapes)  # fit and validation flights: no test flight
    ctx = replace(ctx, shapes=replace(ctx.shapes, train=fit_rows))
    t = build(cfg)
    gen = torch.Generator().manual_seed(cfg.seed)
    t.to(device)
    opts = (torch.optim.Adam(t.generator.parameters(), lr=cfg.lr, betas=(0.5, 0.999)),
            torch.optim.Adam(t.validity.parameters(), lr=cfg.lr, betas=(0.5, 0.999)))
    state = {"phase": "start", "epoch": 0, "best_epoch": 0, "best_score": float("inf"), "stopped": 0,
             "history": {"autoencoder": [], "threat": [], "threat_val_auc": [], "threat_best_epoch": 0, "g": [], "v": [],
                         **{f"val_{k}": [] for k in VALIDATION_KEYS}}}
    ckpt, best = out / "checkpoint.pt", out / "best.pt"
    if ckpt.exists():
        state = {**state, **_restore(load_weights(ckpt), t, opts, gen)}

    def save():
        save_weights(ckpt, {**_cpu_weights(t),
                            "opt_g": opts[0].state_dict(), "opt_v": opts[1].state_dict(),
                            "rng": gen.get_state(), "state": _plain(state)})

    if state["phase"] == "start":
        if isinstance(t.encoder, ConvAutoencoder):
            state["history"]["autoencoder"] = train_autoencoder(t.encoder, _dihedral(ctx.training_tensors()),
                                                                epochs=cfg.autoencoder_epochs, seed=cfg.seed,
                                                                device=device)
        state["history"].update(_train_threat(t, ctx, gen, val_rows))
        state["phase"] = "gan"
        save()
    for p in t.threat.parameters():
        p.requires_grad_(False)  # M^T stays fixed during adversarial training
    bar = tqdm(range(state["epoch"], cfg.gan_epochs), desc="STATE GAN", unit="epoch", disable=not progress,
               initial=state["epoch"], total=cfg.gan_epochs)
    for epoch in bar:
        if state["stopped"]:
            break
        g, v = _gan_epoch(t, ctx, opts, gen)
        state["history"]["g"].append(g)
        state["history"]["v"].append(v)
        state["epoch"] = epoch + 1
        if len(val_rows):
            _track_best(t, ctx, val_rows, reference, state, best)
        bar.set_postfix(loss_g=f"{g:.3f}", loss_v=f"{v:.3f}", best_score=f"{state['best_score']:.4f}")
        save()
    if len(val_rows) and best.exists():
        _load_modules(t, load_weights(best), best)
    save_weights(out / "model.pt", _cpu_weights(t))
    write_json(out / "history.json", _plain({**state["history"], "best_epoch": state["best_epoch"],
                                             "best_score": _finite_or_none(state["best_score"]),
                                             "stopped_after": state["epoch"]}))
    return t


def _track_best(t: Trained, ctx: Context, val_rows: np.ndarray, reference: dict, state: dict, best: Path) -> None:
    """Record this epoch's selection score and its parts; a new best is written to ``best``
    (atomically, before the checkpoint that names it, so a crash in between retrains the same
    epoch to the same file)."""
    scores = validation_scores(t, ctx, val_rows, reference)
    for k in VALIDATION_KEYS:
        state["history"][f"val_{k}"].append(scores[k])
    if scores["score"] < state["best_score"]:
        state["best_score"], state["best_epoch"] = scores["score"], state["epoch"]
        save_weights(best, _cpu_weights(t))
    elif t.cfg.patience and state["epoch"] - state["best_epoch"] >= t.cfg.patience:
        state["stopped"] = state["epoch"]


def _finite_or_none(x: float) -> float | None:
    """``x``, or None where it is infinite or NaN (no validation flights): JSON has neither."""
    return float(x) if np.isfinite(x) else None


def _plain(value):
    """JSON- and weights_only-safe copy (lists of floats, ints, strings)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return value


def _restore(saved: dict, t: Trained, opts, gen: torch.Generator) -> dict:
    if "best_score" not in saved.get("state", {"best_score": None}):
        raise StateDataError("the checkpoint chose its best epoch by validation MDE, before the selection score "
                             "(docs/state.md); use a new --out folder")
    try:
        _load_modules(t, saved)
        opts[0].load_state_dict(saved["opt_g"])
        opts[1].load_state_dict(saved["opt_v"])
        gen.set_state(saved["rng"])
        return saved["state"]
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        raise StateDataError(f"the checkpoint does not fit this configuration ({exc}); use a new --out folder") from None


def load_trained(run: Path) -> Trained:
    """A finished run (``model.pt`` + ``config.json``), its version checked."""
    run = Path(run)
    raw = read_config(run)
    try:
        cfg = StateConfig.from_dict(raw["config"])
    except (TypeError, ValueError) as exc:
        raise StateDataError(f"{run / 'config.json'}: bad configuration ({exc})") from None
    t = build(cfg)
    _load_modules(t, load_weights(run / "model.pt"), run / "model.pt")
    return t


def _load_modules(t: Trained, weights: dict, source: Path | None = None) -> None:
    """Load a run file's networks into ``t``; with ``source``, a mismatch is a worded error."""
    try:
        for k, m in _saved_modules(t).items():
            m.load_state_dict(weights[k])
    except (KeyError, RuntimeError, TypeError) as exc:
        if source is None:
            raise
        raise StateDataError(f"{source} does not match its configuration ({exc})") from None
