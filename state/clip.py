"""The seed's CLIP map encoder, from a local checkpoint only (no hub downloads, no extra
dependency): a CLIP vision transformer (the layout of OpenAI CLIP's ``visual`` tower, so its
key names and shapes) built from the shapes in a state dict that is read with
``torch.load(weights_only=True)``. Width, patch size, grid, depth and output dimension are read
from the tensors, as OpenAI's ``build_model`` does; heads are width / 64.

The file holds the tower's state dict, bare (``conv1.weight``, ...) or inside a whole CLIP
state dict (``visual.conv1.weight``, ...; the text tower's keys are ignored). OpenAI's released
``.pt`` files are TorchScript archives, which ``weights_only`` refuses: save
``model.visual.state_dict()`` once with ``torch.save`` to get a file this reads.

``F`` is shown to it as an RGB image: asset value, population, no-fly zone (the seed feeds CLIP
satellite and street imagery, which is not available offline), resized to the tower's input
resolution and normalised with CLIP's mean and standard deviation. The tower stays frozen.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from pathlib import Path

import torch
from torch import nn

from .data import StateDataError
from .io import unreadable_reason
from .geo import CHANNELS

__all__ = ["ClipImageEncoder", "load_clip_encoder"]

CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
RGB_CHANNELS = ("asset", "population", "nfz")
HEAD_WIDTH = 64


class _QuickGELU(nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * torch.sigmoid(1.702 * x)


class _Block(nn.Module):
    def __init__(self, width: int, heads: int):
        super().__init__()
        self.attn = nn.MultiheadAttention(width, heads)
        self.ln_1 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(OrderedDict(c_fc=nn.Linear(width, 4 * width), gelu=_QuickGELU(),
                                             c_proj=nn.Linear(4 * width, width)))
        self.ln_2 = nn.LayerNorm(width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.ln_1(x)
        x = x + self.attn(y, y, y, need_weights=False)[0]
        return x + self.mlp(self.ln_2(x))


class _Transformer(nn.Module):
    def __init__(self, width: int, layers: int, heads: int):
        super().__init__()
        self.resblocks = nn.Sequential(*[_Block(width, heads) for _ in range(layers)])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.resblocks(x)


class ClipImageEncoder(nn.Module):
    """CLIP's vision transformer on ``F`` (n, C, 128, 128) -> (n, ``dim``) embeddings."""

    def __init__(self, width: int, patch: int, grid: int, layers: int, dim: int):
        super().__init__()
        self.resolution, self.dim = patch * grid, dim
        self.conv1 = nn.Conv2d(3, width, patch, patch, bias=False)
        self.class_embedding = nn.Parameter(torch.randn(width) * width**-0.5)
        self.positional_embedding = nn.Parameter(torch.randn(grid * grid + 1, width) * width**-0.5)
        self.ln_pre = nn.LayerNorm(width)
        self.transformer = _Transformer(width, layers, max(1, width // HEAD_WIDTH))
        self.ln_post = nn.LayerNorm(width)
        self.proj = nn.Parameter(torch.randn(width, dim) * width**-0.5)
        self.register_buffer("mean", torch.tensor(CLIP_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(CLIP_STD).view(1, 3, 1, 1), persistent=False)

    def image(self, f: torch.Tensor) -> torch.Tensor:
        """``F`` as a normalised RGB image at the tower's resolution."""
        rgb = f[:, [CHANNELS.index(c) for c in RGB_CHANNELS]].clamp(0, 1)
        rgb = nn.functional.interpolate(rgb, size=(self.resolution, self.resolution), mode="bilinear",
                                        align_corners=False)
        return (rgb - self.mean) / self.std

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        x = self.conv1(self.image(f)).flatten(2).transpose(1, 2)           # (n, grid^2, width)
        cls = self.class_embedding.expand(len(x), 1, -1)
        x = self.ln_pre(torch.cat([cls, x], dim=1) + self.positional_embedding)
        x = self.transformer(x.transpose(0, 1)).transpose(0, 1)            # attention is sequence-first
        return self.ln_post(x[:, 0]) @ self.proj


def _visual_tower(raw) -> dict:
    if not isinstance(raw, dict) or not all(isinstance(v, torch.Tensor) for v in raw.values()):
        raise ValueError("it is not a state dict of tensors")
    if any(k.startswith("visual.") for k in raw):
        raw = {k[len("visual."):]: v for k, v in raw.items() if k.startswith("visual.")}
    return raw


def _shape_of(sd: dict) -> dict:
    """The tower's hyper-parameters from its tensors' shapes (OpenAI's ``build_model`` rule)."""
    width, _, patch, _ = sd["conv1.weight"].shape
    grid = round((sd["positional_embedding"].shape[0] - 1) ** 0.5)
    layers = len({m.group(1) for k in sd if (m := re.match(r"transformer\.resblocks\.(\d+)\.", k))})
    return {"width": int(width), "patch": int(patch), "grid": int(grid), "layers": layers,
            "dim": int(sd["proj"].shape[1])}


def load_clip_encoder(path: str | Path) -> ClipImageEncoder:
    """The frozen tower of a local checkpoint; anything else is refused in words."""
    path = Path(path)
    if not path.is_file():
        raise StateDataError(f"CLIP checkpoint {path} does not exist (give a local state-dict file)")
    try:
        sd = _visual_tower(torch.load(path, map_location="cpu", weights_only=True))
        model = ClipImageEncoder(**_shape_of(sd))
        model.load_state_dict(sd)
    except Exception as exc:  # torch raises several kinds for foreign or truncated files
        raise StateDataError(f"{path} is not a CLIP vision-tower state dict readable with weights_only=True "
                             f"({unreadable_reason(exc)}); save model.visual.state_dict() with torch.save") from None
    for p in model.parameters():
        p.requires_grad_(False)
    return model.eval()
