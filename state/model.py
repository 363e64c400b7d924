"""STATE's potential-waypoint set generator (seed section 3.4.2): the waypoint generator ``G``,
the trajectory-validity discriminator ``M^V`` and the threat-alignment network ``M^T``, their
losses (3.4.2.1: lambda_V = 0.6, lambda_T = 0.4, logits-based binary cross-entropy), and the
configuration presets.

Shapes: planar projections are (n, 1, 128, 128) in [0, 1]; region tensors ``F`` are
(n, C, 128, 128); threat labels ``theta`` are (n,) floats in {0, 1}.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import torch
from torch import nn

from .data import GRID
from .geo import CHANNELS

__all__ = ["PRESETS", "THREAT_KEEP", "Generator", "StateConfig", "ThreatAlignment", "ValidityDiscriminator", "discriminator_loss",
           "generator_loss", "threat_loss"]


#: Which ``M^T`` epoch a run keeps: the one with the best validation AUC, or the last one.
THREAT_KEEP = ("best", "last")


@dataclass(frozen=True)
class StateConfig:
    """Everything a run depends on; saved beside the weights (``config.json``)."""

    preset: str = "default"
    width: int = 16             # channels of the first convolution (doubling as maps shrink)
    encoder: str = "autoencoder"
    clip_checkpoint: str = ""   # the local CLIP checkpoint of encoder "clip" (its weights stay there)
    encoder_dim: int = 64       # h, the map embedding
    theta_dim: int = 16         # k, the threat embedding
    noise_dim: int = 32         # d, the latent noise
    autoencoder_epochs: int = 20
    threat_epochs: int = 30     # M^T pre-training (at most: it stops early on the validation flights' AUC)
    threat_lr: float = 1e-3
    threat_weight_decay: float = 0.0  # AdamW's decoupled weight decay of M^T
    threat_dropout: float = 0.0       # dropout on M^T's convolutional features while it trains (none after)
    threat_augment: bool = False      # random rotation/flip and small shift of each (tau, F) pair while M^T trains
    threat_shift: int = 8             # the largest shift in pixels (never moving a pixel off the grid)
    threat_patience: int = 0          # stop M^T this many epochs after its best validation AUC (0: never)
    threat_keep: str = "best"         # the M^T kept: "best" validation-AUC epoch or the "last" (docs/state.md)
    gan_epochs: int = 100
    batch: int = 32
    lr: float = 2e-4
    lambda_v: float = 0.6
    lambda_t: float = 0.4
    use_f: bool = True          # False: the "w/o F" ablation (G and M^V see no map)
    sub_regions: int = 4        # k x k sub-regions of the city (unseen-region protocol)
    baseline_epochs: int = 30   # LSTM and VAE baselines (guardian state evaluate)
    val_fraction: float = 0.2   # the latest training flights, held out of training to pick the GAN epoch
    patience: int = 15          # stop after this many GAN epochs without a better validation MDE (0: never)
    seed: int = 0

    def __post_init__(self) -> None:
        # a run's config.json is read back (load_trained): a wrong type or value is a worded
        # ValueError there, not a traceback deep inside the networks
        for field in fields(self):
            value, kind = getattr(self, field.name), type(field.default)
            if not (type(value) is kind or (kind is float and type(value) is int)):
                raise ValueError(f"{field.name} must be {kind.__name__}, got {value!r}")
            if kind in (int, float) and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{field.name} must be a finite number >= 0, got {value!r}")
        for name in ("width", "encoder_dim", "theta_dim", "noise_dim", "batch", "sub_regions"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not (self.threat_dropout < 1 and self.val_fraction < 1):
            raise ValueError("threat_dropout and val_fraction must be below 1")
        if self.threat_keep not in THREAT_KEEP:
            raise ValueError(f"threat_keep must be one of {', '.join(THREAT_KEEP)}, got {self.threat_keep!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "StateConfig":
        names = set(cls.__dataclass_fields__)
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown configuration fields {sorted(unknown)}")
        # a run saved before threat_keep existed kept its best validation epoch
        return cls(**{"threat_keep": "best", **d})


#: test: CI-sized (seconds); default: the demo (<= 20 min on 2 uncontended cores, docs/state.md);
#: full: the seed's schedule (1000 epochs, batch 64, lr 1e-4).
PRESETS = {
    "test": StateConfig(preset="test", width=4, encoder_dim=16, theta_dim=4, noise_dim=8, autoencoder_epochs=1,
                        threat_epochs=2, gan_epochs=2, batch=64, baseline_epochs=1),
    "default": StateConfig(),
    "full": StateConfig(preset="full", width=32, encoder_dim=128, autoencoder_epochs=100, threat_epochs=100,
                        gan_epochs=1000, batch=64, lr=1e-4, baseline_epochs=100),
}


def preset(name: str, **overrides) -> StateConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose from {', '.join(PRESETS)}")
    return replace(PRESETS[name], **overrides)


START_LOGIT = -4.0
#: Std of the Gaussian noise added to every input of M^V (instance noise): without it M^V tells
#: binary real projections from the generator's soft ones at once and G gets no gradient.
INSTANCE_NOISE = 0.1


def _conv_stack(cin: int, width: int, *, norm: bool) -> nn.Sequential:
    """Five stride-2 convolutions 128 -> 4 with LeakyReLU (BatchNorm between them when ``norm``)."""
    layers, c = [], cin
    for i in range(5):
        out = width * min(2 ** i, 8)
        layers += [nn.Conv2d(c, out, 4, 2, 1)]
        if norm and i:
            layers += [nn.BatchNorm2d(out)]
        layers += [nn.LeakyReLU(0.2)]
        c = out
    return nn.Sequential(*layers, nn.Flatten())


class Generator(nn.Module):
    """``G(X_F, theta, z)``: [X_F + FFN(theta) + z] -> FC -> five transposed convolutions -> logits."""

    def __init__(self, cfg: StateConfig, encoder_dim: int):
        super().__init__()
        w = cfg.width * 8
        self.start = w
        self.theta = nn.Sequential(nn.Linear(1, cfg.theta_dim), nn.ReLU())
        self.project = nn.Sequential(nn.Linear(encoder_dim + cfg.theta_dim + cfg.noise_dim, w * 16), nn.ReLU())
        ups, c = [], w
        for i in range(5):
            out = 1 if i == 4 else max(c // 2, cfg.width)
            ups += [nn.ConvTranspose2d(c, out, 4, 2, 1)]
            if i < 4:
                ups += [nn.BatchNorm2d(out), nn.ReLU()]
            c = out
        self.decode = nn.Sequential(*ups)
        # start sparse: real projections have ~1.5 % of pixels on (logit -4), not half of them
        nn.init.constant_(ups[-1].bias, START_LOGIT)

    def forward(self, x_f: torch.Tensor, theta: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        h = self.project(torch.cat([x_f, self.theta(theta[:, None]), z], dim=1))
        return self.decode(h.reshape(-1, self.start, 4, 4))  # (n, 1, 128, 128) logits


class ValidityDiscriminator(nn.Module):
    """``M^V(tau, F, theta)``: the projection, the map and a constant theta plane -> real/synthetic logit."""

    def __init__(self, cfg: StateConfig):
        super().__init__()
        self.body = _conv_stack(1 + len(CHANNELS) + 1, cfg.width, norm=True)
        self.head = nn.Linear(cfg.width * 8 * 16, 1)

    def embed(self, tau, f, theta) -> torch.Tensor:
        plane = theta[:, None, None, None].expand(-1, 1, GRID, GRID)
        return self.body(torch.cat([tau, f, plane], dim=1))

    def forward(self, tau, f, theta) -> torch.Tensor:
        return self.head(self.embed(tau, f, theta)).squeeze(1)


class ThreatAlignment(nn.Module):
    """``M^T(tau, F)``: convolutional features then two fully-connected layers -> threat logit."""

    def __init__(self, cfg: StateConfig):
        super().__init__()
        self.body = _conv_stack(1 + len(CHANNELS), cfg.width, norm=False)
        self.head = nn.Sequential(nn.Linear(cfg.width * 8 * 16, 32), nn.ReLU(), nn.Linear(32, 1))

    def forward(self, tau, f, keep: torch.Tensor | None = None) -> torch.Tensor:
        """Threat logits; ``keep`` (training only) scales the convolutional features, e.g. a
        dropout mask drawn from the run's generator, without adding a layer (stategen's sparse
        pass in ``state/threat_paths.py`` reads ``body`` and ``head`` as they are)."""
        h = self.body(torch.cat([tau, f], dim=1))
        return self.head(h if keep is None else h * keep).squeeze(1)


_bce = nn.functional.binary_cross_entropy_with_logits


def threat_loss(logits: torch.Tensor, theta: torch.Tensor, pos_weight: float = 1.0) -> torch.Tensor:
    """M^T pre-training: BCE on logits, positives weighted by ``pos_weight`` (the class imbalance)."""
    return _bce(logits, theta, pos_weight=torch.tensor(pos_weight))


def generator_loss(validity_logits, threat_logits, theta, cfg: StateConfig) -> torch.Tensor:
    """L_G = lambda_V * (-log M^V(G(...))) + lambda_T * (-log P(M^T(G(...)) = theta))."""
    l_v = _bce(validity_logits, torch.ones_like(validity_logits))
    l_t = _bce(threat_logits, theta)
    return cfg.lambda_v * l_v + cfg.lambda_t * l_t


def discriminator_loss(real_logits, fake_logits) -> torch.Tensor:
    """L_MV = -log M^V(real) - log(1 - M^V(fake))."""
    return _bce(real_logits, torch.ones_like(real_logits)) + _bce(fake_logits, torch.zeros_like(fake_logits))
