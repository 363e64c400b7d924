"""Map encoders ``F -> X_F`` (seed section 3.4.2), pluggable by name:

- ``histogram``: deterministic, no weights (the seed's "w/o CLIP" ablation): per channel an
  8-bin histogram over [0, 1] and the means of a 4x4 grid of blocks.
- ``autoencoder`` (default): a small convolutional autoencoder trained on the region tensors;
  its encoder half is the map embedding.

- ``clip``: the seed's CLIP vision tower, from a local checkpoint only (:mod:`state.clip`; no
  hub downloads), frozen.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .geo import CHANNELS

__all__ = ["ENCODERS", "ConvAutoencoder", "HistogramEncoder", "make_encoder", "train_autoencoder"]

HIST_BINS = 8
BLOCKS = 4


class HistogramEncoder(nn.Module):
    """Fixed features of a tensor batch (n, C, H, W): histograms and block means, no parameters."""

    def __init__(self, channels: int = len(CHANNELS)):
        super().__init__()
        self.dim = channels * (HIST_BINS + BLOCKS * BLOCKS)

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        n, c = f.shape[:2]
        flat = f.reshape(n, c, -1).clamp(0, 1)
        idx = torch.clamp((flat * HIST_BINS).long(), max=HIST_BINS - 1)
        hist = torch.zeros(n, c, HIST_BINS, dtype=f.dtype, device=f.device).scatter_add_(2, idx, torch.ones_like(flat))
        hist = hist / flat.shape[-1]
        blocks = nn.functional.adaptive_avg_pool2d(f, BLOCKS).reshape(n, c, -1)
        return torch.cat([hist, blocks], dim=2).reshape(n, -1)


def _down(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 4, 2, 1), nn.LeakyReLU(0.2))


def _up(cin: int, cout: int, last: bool = False) -> nn.Sequential:
    return nn.Sequential(nn.ConvTranspose2d(cin, cout, 4, 2, 1), nn.Identity() if last else nn.ReLU())


class ConvAutoencoder(nn.Module):
    """128x128 tensors -> 8x8 feature maps (four stride-2 convolutions) -> ``dim`` features, and back."""

    def __init__(self, channels: int = len(CHANNELS), width: int = 8, dim: int = 64):
        super().__init__()
        self.dim = dim
        w = width
        self.encoder = nn.Sequential(_down(channels, w), _down(w, 2 * w), _down(2 * w, 2 * w), _down(2 * w, 2 * w),
                                     nn.Flatten(), nn.Linear(2 * w * 64, dim))
        self.decoder = nn.Sequential(nn.Linear(dim, 2 * w * 64), nn.Unflatten(1, (2 * w, 8, 8)),
                                     _up(2 * w, 2 * w), _up(2 * w, 2 * w), _up(2 * w, w), _up(w, channels, last=True))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        return self.encoder(f)

    def reconstruct(self, f: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.decoder(self.encoder(f)))


ENCODERS = ("autoencoder", "histogram", "clip")


def make_encoder(name: str, *, width: int = 8, dim: int = 64, checkpoint: str = "") -> nn.Module:
    if name == "histogram":
        return HistogramEncoder()
    if name == "autoencoder":
        return ConvAutoencoder(width=width, dim=dim)
    if name == "clip":
        from .clip import load_clip_encoder

        if not checkpoint:
            raise ValueError("the clip encoder needs a local checkpoint (--clip-checkpoint FILE)")
        return load_clip_encoder(checkpoint)
    raise ValueError(f"unknown map encoder {name!r}; choose from {', '.join(ENCODERS)}")


def train_autoencoder(model: ConvAutoencoder, tensors: np.ndarray, *, epochs: int, seed: int,
                      lr: float = 1e-3, batch: int = 16, device: str = "cpu") -> list[float]:
    """Fit reconstruction (binary cross-entropy on the [0, 1] channels); returns the loss per epoch."""
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(np.asarray(tensors, np.float32)).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    losses = []
    for _ in range(epochs):
        total = 0.0
        for idx in torch.randperm(len(x), generator=gen).split(batch):
            loss = nn.functional.binary_cross_entropy_with_logits(model.decoder(model.encoder(x[idx])), x[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        losses.append(total / len(x))
    return losses
