"""The two random baselines: a random walk over adjacent pixels, and Monte Carlo sampling of
headings from the class's real heading distribution with step lengths ~ N(1, 0.2) pixels.
Both draw their number of steps from the class's real trajectory lengths (pixels on)."""

from __future__ import annotations

import numpy as np

from ..data import GRID
from ..reconstruct import largest_component, longest_path

__all__ = ["HEADING_BINS", "MonteCarlo", "RandomWalk", "ordered_paths"]

HEADING_BINS = 36
_MOVES = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc])


_BIN = 2 * np.pi / HEADING_BINS


def _heading_bin(angle: np.ndarray) -> np.ndarray:
    """Bins centred on multiples of 10 degrees, so the eight pixel moves fall on bin centres."""
    return (np.floor(np.mod(angle + _BIN / 2, 2 * np.pi) / _BIN).astype(int)) % HEADING_BINS


def ordered_paths(images: np.ndarray) -> list[np.ndarray]:
    """Each real shape as ordered waypoints: its longest-BFS path (the release has no order)."""
    return [longest_path(largest_component(im)) for im in images]


class _LengthSampler:
    def _fit_lengths(self, images, labels):
        on = np.asarray(images, bool).sum(axis=(1, 2))
        self.lengths_ = {c: on[labels == c] if (labels == c).any() else on for c in (0, 1)}

    def _length(self, theta, rng) -> int:
        return int(rng.choice(self.lengths_[int(theta)]))


class RandomWalk(_LengthSampler):
    name = "Random Walk"

    def fit(self, images, labels, tensors=None, seed: int = 0) -> "RandomWalk":
        self._fit_lengths(images, np.asarray(labels))
        return self

    def sample(self, labels, tensors=None, seed: int = 0) -> np.ndarray:
        rng = np.random.default_rng(seed)
        out = np.zeros((len(labels), GRID, GRID), bool)
        for k, theta in enumerate(labels):
            steps = _MOVES[rng.integers(0, 8, self._length(theta, rng))]
            pos = np.cumsum(np.vstack([rng.integers(0, GRID, (1, 2)), steps]), axis=0)
            pos = np.abs(pos) % (2 * GRID - 2)  # reflect at the edges
            pos = np.where(pos >= GRID, 2 * GRID - 2 - pos, pos)
            out[k, pos[:, 0], pos[:, 1]] = True
        return out


class MonteCarlo(_LengthSampler):
    name = "Monte Carlo"

    def fit(self, images, labels, tensors=None, seed: int = 0) -> "MonteCarlo":
        labels = np.asarray(labels)
        self._fit_lengths(images, labels)
        self.headings_ = {}
        paths = ordered_paths(images)
        for c in (0, 1):
            d = [np.diff(p, axis=0) for p, lab in zip(paths, labels) if lab == c and len(p) > 1]
            ang = np.arctan2(*np.vstack(d).T) if d else np.zeros(1)  # atan2(d_row, d_col)
            hist = np.bincount(_heading_bin(ang), minlength=HEADING_BINS) + 1e-9
            self.headings_[c] = hist / hist.sum()
        return self

    def sample(self, labels, tensors=None, seed: int = 0) -> np.ndarray:
        rng = np.random.default_rng(seed)
        centres = np.arange(HEADING_BINS) * _BIN
        out = np.zeros((len(labels), GRID, GRID), bool)
        for k, theta in enumerate(labels):
            n = self._length(theta, rng)
            ang = rng.choice(centres, n, p=self.headings_[int(theta)])
            step = rng.normal(1.0, 0.2, n)
            pos = rng.uniform(0, GRID, 2) + np.cumsum(np.c_[np.sin(ang), np.cos(ang)] * step[:, None], axis=0)
            cells = np.clip(np.rint(pos), 0, GRID - 1).astype(int)
            out[k, cells[:, 0], cells[:, 1]] = True
        return out
