"""Traj-GAN-style baseline (seed section 3.5.3.1): a conditional GAN on waypoint *sequences*
rather than images. Each real shape, ordered by its longest-BFS path (the release has no
order), is resampled to ``points`` waypoints at evenly spaced positions along the path, in
[0, 1] coordinates. An LSTM generator turns noise and the threat label (fed at every step) into
such a sequence; an LSTM discriminator reads a sequence with its label and says real or
synthetic (logits BCE, Adam 2e-4, betas 0.5/0.999). A sample is drawn as the polyline through
its waypoints on the 128x128 grid. Like the other sequential baselines it sees no map ``F``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..data import GRID
from .walks import ordered_paths

__all__ = ["TrajGANBaseline", "polyline_image", "resample_path"]


def resample_path(path: np.ndarray, points: int) -> np.ndarray:
    """``points`` waypoints at evenly spaced positions along ``path`` (m, 2), in [0, 1]."""
    at = np.linspace(0, len(path) - 1, points)
    rows = np.interp(at, np.arange(len(path)), path[:, 0])
    cols = np.interp(at, np.arange(len(path)), path[:, 1])
    return np.stack([rows, cols], axis=1) / (GRID - 1)


def polyline_image(seq: np.ndarray) -> np.ndarray:
    """The 128x128 projection of the polyline through waypoints ``seq`` (points, 2) in [0, 1]."""
    from skimage.draw import line

    px = np.clip(np.rint(np.asarray(seq) * (GRID - 1)), 0, GRID - 1).astype(int)
    out = np.zeros((GRID, GRID), bool)
    out[px[0, 0], px[0, 1]] = True
    for (r0, c0), (r1, c1) in zip(px[:-1], px[1:]):
        rr, cc = line(r0, c0, r1, c1)
        out[rr, cc] = True
    return out


class _Generator(nn.Module):
    def __init__(self, noise: int, hidden: int):
        super().__init__()
        self.label = nn.Embedding(2, 8)
        self.lstm = nn.LSTM(noise + 8, hidden, batch_first=True)
        self.out = nn.Linear(hidden, 2)

    def forward(self, z: torch.Tensor, labels: torch.Tensor, points: int) -> torch.Tensor:
        step = torch.cat([z, self.label(labels)], dim=1)[:, None].expand(-1, points, -1)
        h, _ = self.lstm(step)
        return torch.sigmoid(self.out(h))


class _Discriminator(nn.Module):
    def __init__(self, hidden: int):
        super().__init__()
        self.label = nn.Embedding(2, 8)
        self.lstm = nn.LSTM(2 + 8, hidden, batch_first=True)
        self.out = nn.Linear(hidden, 1)

    def forward(self, seq: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        lab = self.label(labels)[:, None].expand(-1, seq.shape[1], -1)
        h, _ = self.lstm(torch.cat([seq, lab], dim=2))
        return self.out(h[:, -1])[:, 0]


class TrajGANBaseline:
    name = "Traj-GAN"

    def __init__(self, epochs: int = 30, hidden: int = 32, noise: int = 16, points: int = 32, batch: int = 32):
        self.epochs, self.hidden, self.noise, self.points, self.batch = epochs, hidden, noise, points, batch

    def fit(self, images, labels, tensors=None, seed: int = 0) -> "TrajGANBaseline":
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        seqs = torch.as_tensor(np.stack([resample_path(p, self.points) for p in ordered_paths(images)]),
                               dtype=torch.float32)
        y = torch.as_tensor(np.asarray(labels), dtype=torch.long).clamp(0, 1)
        self.generator_ = _Generator(self.noise, self.hidden)
        disc = _Discriminator(self.hidden)
        opt_g = torch.optim.Adam(self.generator_.parameters(), lr=2e-4, betas=(0.5, 0.999))
        opt_d = torch.optim.Adam(disc.parameters(), lr=2e-4, betas=(0.5, 0.999))
        bce = nn.functional.binary_cross_entropy_with_logits
        for _ in range(self.epochs):
            for idx in torch.randperm(len(seqs), generator=gen).split(self.batch):
                z = torch.randn(len(idx), self.noise, generator=gen)
                fake = self.generator_(z, y[idx], self.points)
                real_logit, fake_logit = disc(seqs[idx], y[idx]), disc(fake.detach(), y[idx])
                loss_d = bce(real_logit, torch.ones_like(real_logit)) + bce(fake_logit, torch.zeros_like(fake_logit))
                opt_d.zero_grad()
                loss_d.backward()
                opt_d.step()
                fooled = disc(fake, y[idx])
                loss_g = bce(fooled, torch.ones_like(fooled))
                opt_g.zero_grad()
                loss_g.backward()
                opt_g.step()
        return self

    @torch.no_grad()
    def sample(self, labels, tensors=None, seed: int = 0) -> np.ndarray:
        self.generator_.eval()
        gen = torch.Generator().manual_seed(seed)
        y = torch.as_tensor(np.asarray(labels), dtype=torch.long).clamp(0, 1)
        seqs = self.generator_(torch.randn(len(y), self.noise, generator=gen), y, self.points).numpy()
        return np.stack([polyline_image(s) for s in seqs]) if len(seqs) else np.zeros((0, GRID, GRID), bool)
