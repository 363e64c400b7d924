"""``M^T`` over one map for many sparse path images, without running its convolutions densely.

Reconstruction scores a few random-walk candidates per projection, all over the same region
tensor ``F``, and each candidate image has only its path's pixels on (a few hundred of 16,384).
M^T's body is five ``Conv2d(k=4, stride=2, pad=1)`` + ``LeakyReLU`` layers over ``[tau, F]``.
So its activations for ``F`` alone (``tau = 0``) are computed once per map, and each image only
changes them where its pixels reach: by linearity a layer's pre-activation is the map's plus the
convolution of the change of the layer below, and an input position reaches the 2 x 2 outputs
whose window covers it. The change is carried layer by layer as a sparse list of (image, row,
col) -> channel vector; at 4 x 4 it is added to the map's activations and the head runs densely.
Same network, same numbers up to float summation order (about 1e-6; ``tests/state/
test_threat_paths.py`` holds it to the dense forward).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["ThreatOverMap"]

#: Candidates per sparse pass: bounds the memory of the change lists (~10 KB per candidate).
CHUNK = 2048


def _check_body(body: nn.Sequential) -> list[tuple[nn.Conv2d, float]]:
    """(conv, negative slope) per layer of a ``_conv_stack(norm=False)`` body, or ValueError."""
    mods = [m for m in body if not isinstance(m, nn.Flatten)]
    layers = list(zip(mods[::2], mods[1::2]))
    if len(mods) % 2 or not layers:
        raise ValueError("M^T's body is not conv + LeakyReLU pairs")
    for conv, act in layers:
        if not (isinstance(conv, nn.Conv2d) and isinstance(act, nn.LeakyReLU) and conv.kernel_size == (4, 4)
                and conv.stride == (2, 2) and conv.padding == (1, 1) and conv.dilation == (1, 1) and conv.groups == 1):
            raise ValueError("M^T's body is not Conv2d(4, 2, 1) + LeakyReLU layers")
    return [(conv, act.negative_slope) for conv, act in layers]


def _reach(rows: np.ndarray, cols: np.ndarray, size_out: int):
    """The 2 x 2 outputs a (row, col) input reaches under a 4/2/1 convolution: out rows, out cols
    (each (n, 4)), kernel offset index ki * 4 + kj (n, 4) and validity (n, 4)."""
    r0, c0 = (rows - 1) // 2, (cols - 1) // 2
    out_r = np.stack([r0, r0, r0 + 1, r0 + 1], axis=1)
    out_c = np.stack([c0, c0 + 1, c0, c0 + 1], axis=1)
    ki = rows[:, None] + 1 - 2 * out_r      # in 0..3 by construction
    kj = cols[:, None] + 1 - 2 * out_c
    ok = (out_r >= 0) & (out_r < size_out) & (out_c >= 0) & (out_c < size_out)
    return out_r, out_c, ki * 4 + kj, ok


class ThreatOverMap:
    """P(threatening) under ``threat`` (a ThreatAlignment) of sparse images over the one map ``f1``
    ((1, C, H, W)); ``probability(paths)`` takes each image as the (m, 2) row/col of its pixels."""

    def __init__(self, threat: nn.Module, f1: torch.Tensor):
        self.layers = _check_body(threat.body)
        self.head = threat.head
        with torch.inference_mode():
            x = torch.cat([torch.zeros_like(f1[:, :1]), f1], dim=1).float()
            self.grid = x.shape[-1]
            self.base_pre, self.base_act = [], []
            for conv, slope in self.layers:
                pre = conv(x)
                x = nn.functional.leaky_relu(pre, slope)
                # channels last, so one (row, col) lookup gives a channel vector
                self.base_pre.append(pre[0].permute(1, 2, 0).contiguous())
                self.base_act.append(x[0].permute(1, 2, 0).contiguous())
            # per layer: weights as (16 kernel offsets, C_in, C_out); the first keeps only tau's channel
            self.weights = [conv.weight.permute(2, 3, 1, 0).reshape(16, conv.in_channels, conv.out_channels)
                            for conv, _ in self.layers]
            self.weights[0] = self.weights[0][:, :1]

    def probability(self, paths: Sequence[np.ndarray]) -> np.ndarray:
        """M^T's P(threatening) of the image of each path (its pixels on; repeats count once)."""
        return np.concatenate([self._chunk(paths[i:i + CHUNK]) for i in range(0, len(paths), CHUNK)]
                              or [np.zeros(0, np.float32)])

    def _chunk(self, paths: Sequence[np.ndarray]) -> np.ndarray:
        with torch.inference_mode():
            img, rows, cols = self._pixels(paths)
            change = torch.ones(len(img), 1)     # tau's change over tau = 0: 1 at each pixel on
            size = self.grid
            for layer, (conv, slope) in enumerate(self.layers):
                size //= 2
                img, rows, cols, pre_change = self._propagate(img, rows, cols, change, self.weights[layer], size)
                at = torch.from_numpy(rows), torch.from_numpy(cols)
                pre = self.base_pre[layer][at] + pre_change
                change = nn.functional.leaky_relu(pre, slope) - self.base_act[layer][at]
            top = self.base_act[-1].expand(len(paths), -1, -1, -1).clone()   # (n, size, size, C)
            top[torch.from_numpy(img), torch.from_numpy(rows), torch.from_numpy(cols)] += change
            logits = self.head(top.permute(0, 3, 1, 2).reshape(len(paths), -1)).squeeze(1)
            return torch.sigmoid(logits).numpy()

    def _pixels(self, paths):
        """(image, row, col) of every distinct pixel on, as int64 arrays."""
        g = self.grid
        keys = [np.unique(np.asarray(p, np.int64).reshape(-1, 2) @ np.array([g, 1])) + k * g * g
                for k, p in enumerate(paths)]
        keys = np.concatenate(keys) if keys else np.zeros(0, np.int64)
        return keys // (g * g), keys % (g * g) // g, keys % g

    @staticmethod
    def _propagate(img, rows, cols, change: torch.Tensor, weights: torch.Tensor, size_out: int):
        """The next layer's distinct reached positions and the convolution of ``change`` there
        (no bias: the map's pre-activation holds it)."""
        out_r, out_c, offset, ok = _reach(rows, cols, size_out)
        out_img = np.broadcast_to(img[:, None], ok.shape)
        keys = (out_img * size_out + out_r) * size_out + out_c
        uniq, target = np.unique(keys[ok], return_inverse=True)
        source = np.broadcast_to(np.arange(len(img))[:, None], ok.shape)[ok]
        offset = offset[ok]
        out = torch.zeros(len(uniq), weights.shape[2])
        # one matrix product per kernel offset: every input that reaches an output through it
        for o in range(16):
            sel = np.flatnonzero(offset == o)
            if len(sel):
                out.index_add_(0, torch.from_numpy(target[sel]), change[torch.from_numpy(source[sel])] @ weights[o])
        return uniq // (size_out * size_out), uniq // size_out % size_out, uniq % size_out, out
