"""Diffusion-Synthesis baseline (seed section 3.5.3.1, after ref. 140): DDPM (Ho et al.) on the
planar projections, T = 500 steps, betas linear from 1e-4 to 0.02, a small U-Net predicting the
noise (MSE), conditioned on the threat label (a learned embedding added to every scale) and on
the region tensor F (concatenated to the input). Adam, lr 2e-4, batch 32. The seed's U-Net also
has self-attention and CLIP features; this one has neither (docs/state.md)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..data import GRID
from ..geo import CHANNELS

__all__ = ["DiffusionBaseline", "linear_betas"]

T_STEPS = 500


def linear_betas(t: int = T_STEPS, start: float = 1e-4, end: float = 0.02) -> torch.Tensor:
    return torch.linspace(start, end, t)


class _Block(nn.Module):
    def __init__(self, cin: int, cout: int, cond: int):
        super().__init__()
        self.conv1, self.conv2 = nn.Conv2d(cin, cout, 3, padding=1), nn.Conv2d(cout, cout, 3, padding=1)
        self.cond = nn.Linear(cond, cout)
        self.skip = nn.Conv2d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, c):
        h = nn.functional.silu(self.conv1(x)) + self.cond(c)[:, :, None, None]
        return self.skip(x) + self.conv2(nn.functional.silu(h))


class _UNet(nn.Module):
    """Two down-samplings (128 -> 64 -> 32) and back, residual blocks, skip connections."""

    def __init__(self, width: int, cond: int = 32):
        super().__init__()
        w = width
        self.time = nn.Sequential(nn.Linear(1, cond), nn.SiLU(), nn.Linear(cond, cond))
        self.label = nn.Embedding(2, cond)
        self.inp = nn.Conv2d(1 + len(CHANNELS), w, 3, padding=1)
        self.d1, self.d2 = _Block(w, w, cond), _Block(w, 2 * w, cond)
        self.mid = _Block(2 * w, 2 * w, cond)
        self.u2, self.u1 = _Block(4 * w, w, cond), _Block(2 * w, w, cond)
        self.out = nn.Conv2d(w, 1, 3, padding=1)

    def forward(self, x, f, t, label):
        c = self.time(t[:, None].float() / T_STEPS) + self.label(label)
        h0 = self.d1(self.inp(torch.cat([x, f], dim=1)), c)               # 128
        h1 = self.d2(nn.functional.avg_pool2d(h0, 2), c)                  # 64
        m = self.mid(nn.functional.avg_pool2d(h1, 2), c)                  # 32
        u = self.u2(torch.cat([nn.functional.interpolate(m, scale_factor=2), h1], dim=1), c)
        u = self.u1(torch.cat([nn.functional.interpolate(u, scale_factor=2), h0], dim=1), c)
        return self.out(u)


class DiffusionBaseline:
    name = "Diffusion-Synthesis"

    def __init__(self, epochs: int = 100, width: int = 8, steps: int = T_STEPS):
        self.epochs, self.width, self.steps = epochs, width, steps

    def _schedule(self):
        betas = linear_betas(self.steps)
        return betas, torch.cumprod(1 - betas, dim=0)

    def fit(self, images, labels, tensors, seed: int = 0) -> "DiffusionBaseline":
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        x0 = torch.as_tensor(np.asarray(images), dtype=torch.float32)[:, None] * 2 - 1  # pixels in {-1, 1}
        f = torch.as_tensor(np.asarray(tensors, np.float32))
        y = torch.as_tensor(np.asarray(labels), dtype=torch.long)
        _, abar = self._schedule()
        self.net_ = _UNet(self.width)
        opt = torch.optim.Adam(self.net_.parameters(), lr=2e-4)
        for _ in range(self.epochs):
            for idx in torch.randperm(len(x0), generator=gen).split(32):
                t = torch.randint(0, self.steps, (len(idx),), generator=gen)
                noise = torch.randn(x0[idx].shape, generator=gen)
                a = abar[t][:, None, None, None]
                xt = a.sqrt() * x0[idx] + (1 - a).sqrt() * noise
                loss = nn.functional.mse_loss(self.net_(xt, f[idx], t, y[idx]), noise)
                opt.zero_grad()
                loss.backward()
                opt.step()
        return self

    @torch.no_grad()
    def sample(self, labels, tensors, seed: int = 0) -> np.ndarray:
        """Ancestral DDPM sampling from pure noise, all ``steps`` steps; pixels > 0 are on."""
        gen = torch.Generator().manual_seed(seed)
        betas, abar = self._schedule()
        y = torch.as_tensor(np.asarray(labels), dtype=torch.long)
        f = torch.as_tensor(np.asarray(tensors, np.float32))
        x = torch.randn((len(y), 1, GRID, GRID), generator=gen)
        self.net_.eval()
        for t in range(self.steps - 1, -1, -1):
            eps = self.net_(x, f, torch.full((len(y),), t), y)
            mean = (x - betas[t] / (1 - abar[t]).sqrt() * eps) / (1 - betas[t]).sqrt()
            x = mean + (betas[t].sqrt() * torch.randn(x.shape, generator=gen) if t else 0)
        return (x[:, 0] > 0).numpy()
