"""Per-class VAE baseline (seed section 3.5.3.1, after ref. 58): one convolutional VAE per threat
class, trained on that class's real shapes; sampling decodes z ~ N(0, I) of the requested class's
VAE (pixels whose logit is positive)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..data import GRID

__all__ = ["VAEBaseline"]


class _VAE(nn.Module):
    def __init__(self, width: int, latent: int):
        super().__init__()
        w = width
        self.latent = latent
        self.enc = nn.Sequential(nn.Conv2d(1, w, 4, 2, 1), nn.ReLU(), nn.Conv2d(w, 2 * w, 4, 2, 1), nn.ReLU(),
                                 nn.Conv2d(2 * w, 2 * w, 4, 2, 1), nn.ReLU(), nn.Conv2d(2 * w, 2 * w, 4, 2, 1),
                                 nn.ReLU(), nn.Flatten(), nn.Linear(2 * w * 64, 2 * latent))
        self.dec = nn.Sequential(nn.Linear(latent, 2 * w * 64), nn.ReLU(), nn.Unflatten(1, (2 * w, 8, 8)),
                                 nn.ConvTranspose2d(2 * w, 2 * w, 4, 2, 1), nn.ReLU(),
                                 nn.ConvTranspose2d(2 * w, 2 * w, 4, 2, 1), nn.ReLU(),
                                 nn.ConvTranspose2d(2 * w, w, 4, 2, 1), nn.ReLU(), nn.ConvTranspose2d(w, 1, 4, 2, 1))

    def loss(self, x, gen):
        mu, logvar = self.enc(x).chunk(2, dim=1)
        z = mu + torch.randn(mu.shape, generator=gen) * (0.5 * logvar).exp()
        rec = nn.functional.binary_cross_entropy_with_logits(self.dec(z), x, reduction="sum") / len(x)
        kl = -0.5 * torch.sum(1 + logvar - mu**2 - logvar.exp()) / len(x)
        return rec + kl


class VAEBaseline:
    name = "VAE"

    def __init__(self, epochs: int = 30, width: int = 8, latent: int = 16):
        self.epochs, self.width, self.latent = epochs, width, latent

    def fit(self, images, labels, tensors=None, seed: int = 0) -> "VAEBaseline":
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        labels = np.asarray(labels)
        self.models_ = {}
        for c in (0, 1):
            x = torch.as_tensor(np.asarray(images)[labels == c], dtype=torch.float32)[:, None]
            vae = _VAE(self.width, self.latent)
            opt = torch.optim.Adam(vae.parameters(), lr=1e-3)
            for _ in range(self.epochs):
                for idx in torch.randperm(len(x), generator=gen).split(32):
                    loss = vae.loss(x[idx], gen)
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
            self.models_[c] = vae.eval()
        return self

    @torch.no_grad()
    def sample(self, labels, tensors=None, seed: int = 0) -> np.ndarray:
        gen = torch.Generator().manual_seed(seed)
        labels = np.asarray(labels)
        out = np.zeros((len(labels), GRID, GRID), bool)
        for c, vae in self.models_.items():
            rows = np.flatnonzero(labels == c)
            if len(rows):
                z = torch.randn(len(rows), self.latent, generator=gen)
                out[rows] = (vae.dec(z)[:, 0] > 0).numpy()
        return out
