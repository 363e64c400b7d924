"""LSTM next-waypoint baseline (seed section 3.5.3.1, after ref. 113): from the start of a real
(ordered) shape, predict the next adjacent move or the end token, cross-entropy; at inference
start at a random pixel and take the most probable move until the end token."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..data import GRID
from .walks import _MOVES, ordered_paths

__all__ = ["LSTMBaseline"]

END, START = 8, 9


def _tokens(path: np.ndarray) -> np.ndarray:
    """Moves between consecutive waypoints as indices into ``_MOVES``, then END."""
    d = np.diff(path, axis=0)
    idx = [int(np.flatnonzero((_MOVES == step).all(axis=1))[0]) for step in d]
    return np.array(idx + [END])


class _Net(nn.Module):
    def __init__(self, hidden: int):
        super().__init__()
        self.embed = nn.Embedding(10, 16)
        self.lstm = nn.LSTM(16 + 2, hidden, batch_first=True)
        self.out = nn.Linear(hidden, 9)

    def forward(self, prev, pos, state=None):
        h, state = self.lstm(torch.cat([self.embed(prev), pos], dim=-1), state)
        return self.out(h), state


class LSTMBaseline:
    name = "LSTM"

    def __init__(self, epochs: int = 30, hidden: int = 64, max_len: int = 400):
        self.epochs, self.hidden, self.max_len = epochs, hidden, max_len

    def fit(self, images, labels=None, tensors=None, seed: int = 0) -> "LSTMBaseline":
        torch.manual_seed(seed)
        paths = [p[: self.max_len] for p in ordered_paths(images) if len(p) > 1]
        toks = [_tokens(p) for p in paths]
        n, t = len(paths), max(len(k) for k in toks)
        prev = torch.full((n, t), START)
        target = torch.full((n, t), -100)
        pos = torch.zeros(n, t, 2)
        for i, (p, k) in enumerate(zip(paths, toks)):
            prev[i, 1:len(k)] = torch.as_tensor(k[:-1])
            target[i, :len(k)] = torch.as_tensor(k)
            pos[i, :len(p)] = torch.as_tensor(p / GRID, dtype=torch.float32)
        self.net_ = _Net(self.hidden)
        opt = torch.optim.Adam(self.net_.parameters(), lr=3e-3)
        gen = torch.Generator().manual_seed(seed)
        for _ in range(self.epochs):
            for idx in torch.randperm(n, generator=gen).split(32):
                logits, _ = self.net_(prev[idx], pos[idx])
                loss = nn.functional.cross_entropy(logits.reshape(-1, 9), target[idx].reshape(-1), ignore_index=-100)
                opt.zero_grad()
                loss.backward()
                opt.step()
        return self

    @torch.no_grad()
    def sample(self, labels, tensors=None, seed: int = 0) -> np.ndarray:
        rng = np.random.default_rng(seed)
        n = len(labels)
        here = rng.integers(0, GRID, (n, 2))
        out = np.zeros((n, GRID, GRID), bool)
        out[np.arange(n), here[:, 0], here[:, 1]] = True
        prev = torch.full((n, 1), START)
        alive = np.ones(n, bool)
        state = None
        for _ in range(self.max_len):
            logits, state = self.net_(prev, torch.as_tensor(here / GRID, dtype=torch.float32)[:, None], state)
            move = logits[:, 0].argmax(dim=1).numpy()
            alive &= move != END
            if not alive.any():
                break
            step = _MOVES[np.minimum(move, 7)]
            here = np.where(alive[:, None], np.clip(here + step, 0, GRID - 1), here)
            out[np.arange(n)[alive], here[alive, 0], here[alive, 1]] = True
            prev = torch.as_tensor(np.minimum(move, 7))[:, None]
        return out
