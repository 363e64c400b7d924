"""The baselines of seed section 3.5.3.1 under one interface (:class:`Baseline`): ``fit`` on the
real training shapes (planar projections, labels, the flights' region tensors), ``sample`` one
planar projection per requested label over the given region tensors.

Random walk, Monte Carlo (class heading distributions, step ~ N(1, 0.2)), LSTM next-waypoint with
an end token, per-class VAE, a Traj-GAN-style sequence GAN (``trajgan``), DDPM diffusion (``diffusion``). The sequential baselines learn from ordered versions of the real
shapes: the release has no waypoint order, so each real shape is ordered by the longest-BFS path
of :mod:`state.reconstruct` (docs/state.md).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .diffusion import DiffusionBaseline
from .sequence import LSTMBaseline
from .trajgan import TrajGANBaseline
from .vae import VAEBaseline
from .walks import MonteCarlo, RandomWalk

__all__ = ["BASELINES", "SLOW_BASELINES", "Baseline", "DiffusionBaseline", "LSTMBaseline", "MonteCarlo", "RandomWalk", "TrajGANBaseline", "VAEBaseline",
           "make_baseline"]


class Baseline(Protocol):
    name: str

    def fit(self, images: np.ndarray, labels: np.ndarray, tensors: np.ndarray, seed: int = 0) -> "Baseline": ...

    def sample(self, labels: np.ndarray, tensors: np.ndarray, seed: int = 0) -> np.ndarray: ...


BASELINES = {"Random Walk": RandomWalk, "Monte Carlo": MonteCarlo, "LSTM": LSTMBaseline, "VAE": VAEBaseline,
             "Traj-GAN": TrajGANBaseline}
#: Baselines that ``guardian state evaluate`` runs only in the full preset: DDPM's 500 sampling
#: steps per projection take minutes per flight set on a shared 2-core CPU (docs/state.md).
SLOW_BASELINES = {"Diffusion-Synthesis": DiffusionBaseline}


def make_baseline(name: str, **kwargs) -> Baseline:
    known = {**BASELINES, **SLOW_BASELINES}
    if name not in known:
        raise ValueError(f"unknown baseline {name!r}; choose from {', '.join(known)}")
    return known[name](**kwargs)
