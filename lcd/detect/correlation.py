"""Correlation (cost volume) layer between two feature maps, in plain PyTorch.

As in FlowNet (Dosovitskiy et al. 2015) and CSCD-Net (Sakurada et al. 2020)
with kernel size 1: for every displacement ``(dy, dx)`` on the grid
``{-d, -d+s, ..., d}^2`` (``d`` the max displacement, ``s`` the stride, both in
feature-map pixels) the output channel holds

    out[b, k, y, x] = mean_c f1[b, c, y, x] * f2[b, c, y + dy, x + dx]

with ``f2`` zero outside the map. Channels are ordered row-major over
``(dy, dx)``: ``k = iy * n + ix`` with ``n = 2 * (d // s) + 1``. There is no CUDA
extension: the layer loops over the ``n * n`` displacements, each one a
slice-multiply-mean on the whole batch, which autograd differentiates.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["Correlation", "correlation", "num_displacements"]


def num_displacements(max_displacement: int, stride: int) -> int:
    """Output channels ``(2 * (d // s) + 1) ** 2`` of a correlation layer."""
    _check(max_displacement, stride)
    return (2 * (max_displacement // stride) + 1) ** 2


def _check(max_displacement: int, stride: int) -> None:
    if max_displacement < 0:
        raise ValueError(f"correlation max_displacement must be >= 0, got {max_displacement}")
    if stride < 1:
        raise ValueError(f"correlation stride must be >= 1, got {stride}")


def correlation(f1: torch.Tensor, f2: torch.Tensor, max_displacement: int, stride: int = 1) -> torch.Tensor:
    """Cost volume of ``f1`` against displaced ``f2``.

    Args:
        f1: (B, C, H, W) features of the first image.
        f2: (B, C, H, W) features of the second image.
        max_displacement: largest |dx|, |dy| in feature-map pixels.
        stride: step between displacements.

    Returns:
        (B, (2 * (max_displacement // stride) + 1) ** 2, H, W) channel means of
        the products.
    """
    _check(max_displacement, stride)
    if f1.ndim != 4 or f1.shape != f2.shape:
        raise ValueError(
            f"correlation needs two (B, C, H, W) maps of one shape, got {tuple(f1.shape)} "
            f"and {tuple(f2.shape)}"
        )
    _, c, h, w = f1.shape
    r = max_displacement // stride * stride  # largest displacement actually on the grid
    f2p = F.pad(f2, (r, r, r, r))  # (B, C, H + 2r, W + 2r), zeros outside
    scale = 1.0 / c
    out = []
    for dy in range(-r, r + 1, stride):
        for dx in range(-r, r + 1, stride):
            shifted = f2p[:, :, r + dy : r + dy + h, r + dx : r + dx + w]  # (B, C, H, W)
            out.append((f1 * shifted).sum(dim=1) * scale)  # (B, H, W)
    return torch.stack(out, dim=1)  # (B, D, H, W)


class Correlation(nn.Module):
    """:func:`correlation` as a module (no parameters)."""

    def __init__(self, max_displacement: int, stride: int = 1) -> None:
        super().__init__()
        self.max_displacement = int(max_displacement)
        self.stride = int(stride)
        self.out_channels = num_displacements(self.max_displacement, self.stride)

    def forward(self, f1: torch.Tensor, f2: torch.Tensor) -> torch.Tensor:
        return correlation(f1, f2, self.max_displacement, self.stride)

    def extra_repr(self) -> str:
        return f"max_displacement={self.max_displacement}, stride={self.stride}"
