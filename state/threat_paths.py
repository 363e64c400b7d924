"""``M^T`` over one map for many sparse path images, without running its convolutions densely.

Reconstruction scores a few random-walk candidates per projection, all over the same region
tensor ``F``, and each candidate image has only its path's pixels on (a dozen to a few hundred
of 16,384).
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


def _reach(rows: np.ndarray, cols: np.ndarray, size_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 2 x 2 outputs a (row, col) input reaches under a 4/2/1 convolution, in the order
    ``_REACHED``: out rows, out cols and whether inside (each (n, 4))."""
    r0, c0 = (rows - 1) // 2, (cols - 1) // 2
    out_r = r0[:, None] + _REACHED[:, 0]
    out_c = c0[:, None] + _REACHED[:, 1]
    ok = (out_r >= 0) & (out_r < size_out) & (out_c >= 0) & (out_c < size_out)
    return out_r, out_c, ok


#: (a, b) of the outputs (r0 + a, c0 + b) an input reaches, r0 = (row - 1) // 2 (c0 likewise).
_REACHED = np.array([(0, 0), (0, 1), (1, 0), (1, 1)])


def _weights_by_parity(weight: torch.Tensor) -> list[torch.Tensor]:
    """Per input parity (row % 2) * 2 + col % 2: (C_in, 4 * C_out), the kernel taps through which
    an input of that parity reaches its four outputs (in ``_REACHED`` order), side by side: an
    input at row r reaches output r0 + a through tap r + 1 - 2 (r0 + a), i.e. 3 - 2a (r even) or 2 - 2a."""
    out = []
    for row_odd in (0, 1):
        for col_odd in (0, 1):
            taps = [weight[:, :, 3 - row_odd - 2 * a, 3 - col_odd - 2 * b].T for a, b in _REACHED]
            out.append(torch.cat(taps, dim=1).contiguous())
    return out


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
            # the first layer's change comes from tau's channel alone
            self.weights = [_weights_by_parity(conv.weight[:, :1] if k == 0 else conv.weight)
                            for k, (conv, _) in enumerate(self.layers)]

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
        img, rows, cols = keys // (g * g), keys % (g * g) // g, keys % g
        if len(paths) and not all(0 <= np.min(p, initial=0) and np.max(p, initial=0) < g for p in paths):
            raise ValueError(f"path pixels must lie in the {g} x {g} grid")
        return img, rows, cols

    @staticmethod
    def _propagate(img, rows, cols, change: torch.Tensor, weights: list[torch.Tensor], size_out: int):
        """The next layer's distinct reached positions and the convolution of ``change`` there
        (no bias: the map's pre-activation holds it)."""
        out_r, out_c, ok = _reach(rows, cols, size_out)
        keys = np.where(ok, (img[:, None] * size_out + out_r) * size_out + out_c, -1)
        uniq, target = np.unique(keys, return_inverse=True)   # -1 (outside) sorts first
        target = target.reshape(keys.shape)
        c_out = weights[0].shape[1] // 4
        out = torch.zeros(len(uniq), c_out)
        parity = rows % 2 * 2 + cols % 2
        for p, w in enumerate(weights):   # one product per parity: each input times its four taps
            sel = np.flatnonzero(parity == p)
            if len(sel):
                products = (change[torch.from_numpy(sel)] @ w).reshape(-1, c_out)
                out.index_add_(0, torch.from_numpy(target[sel].ravel()), products)
        if len(uniq) and uniq[0] < 0:
            uniq, out = uniq[1:], out[1:]
        return uniq // (size_out * size_out), uniq // size_out % size_out, uniq % size_out, out
