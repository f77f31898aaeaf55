"""Correlation (cost volume) layer between two feature maps, in plain PyTorch.

As in FlowNet (Dosovitskiy et al. 2015) and CSCD-Net (Sakurada et al. 2020)
with kernel size 1: for every displacement ``(dy, dx)`` on the grid
``{-d, -d+s, ..., d}^2`` (``d`` the max displacement, ``s`` the stride, both in
feature-map pixels) the output channel holds

    out[b, k, y, x] = mean_c f1[b, c, y, x] * f2[b, c, y + dy, x + dx]

with ``f2`` zero outside the map. Channels are ordered row-major over
``(dy, dx)``: ``k = iy * n + ix`` with ``n = 2 * (d // s) + 1``. There is no CUDA
extension: the layer loops over the ``n * n`` displacements, each one a
slice-multiply-mean on the whole batch. Its backward is written out
(:class:`_CorrelationFunction`): autograd's own gradient of the loop allocates
and zero-fills a full-size tensor per displacement and slice (212 of them at
the quick preset), which was about half of a generation-1 training step; the
written one accumulates both gradients in place, one fused multiply-add per
displacement and input. The forward is the same loop either way.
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
    r = max_displacement // stride * stride  # largest displacement actually on the grid
    if torch.is_grad_enabled() and (f1.requires_grad or f2.requires_grad):
        return _CorrelationFunction.apply(f1, f2, r, stride)
    return _forward(f1, F.pad(f2, (r, r, r, r)), r, stride)


def _windows(r: int, stride: int, h: int, w: int) -> list[tuple[slice, slice]]:
    """The (rows, cols) window of the padded second map for every displacement, row-major."""
    grid = range(-r, r + 1, stride)
    return [(slice(r + dy, r + dy + h), slice(r + dx, r + dx + w)) for dy in grid for dx in grid]


def _forward(f1: torch.Tensor, f2p: torch.Tensor, r: int, stride: int) -> torch.Tensor:
    """(B, D, H, W) cost volume of ``f1`` against ``f2p`` (``f2`` zero-padded by ``r``)."""
    _, c, h, w = f1.shape
    scale = 1.0 / c
    out = []
    for rows, cols in _windows(r, stride, h, w):
        shifted = f2p[:, :, rows, cols]  # (B, C, H, W)
        out.append((f1 * shifted).sum(dim=1) * scale)  # (B, H, W)
    return torch.stack(out, dim=1)  # (B, D, H, W)


class _CorrelationFunction(torch.autograd.Function):
    """The correlation with its gradient written out (same forward as :func:`_forward`).

    For output channel k with window ``(rows, cols)`` of the padded ``f2p``:
    ``d f1 += g_k * f2p[rows, cols] / C`` and ``d f2p[rows, cols] += g_k * f1 / C``,
    accumulated in place; ``d f2`` is the centre of ``d f2p``.
    """

    @staticmethod
    def forward(ctx, f1: torch.Tensor, f2: torch.Tensor, r: int, stride: int) -> torch.Tensor:
        f2p = F.pad(f2, (r, r, r, r))  # (B, C, H + 2r, W + 2r), zeros outside
        ctx.save_for_backward(f1, f2p)
        ctx.r, ctx.stride = r, stride
        return _forward(f1, f2p, r, stride)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad: torch.Tensor):
        f1, f2p = ctx.saved_tensors
        r, stride = ctx.r, ctx.stride
        _, c, h, w = f1.shape
        need1, need2 = ctx.needs_input_grad[0], ctx.needs_input_grad[1]
        # (D, B, 1, H, W): each displacement's gradient contiguous, broadcast over the channels
        g = (grad * (1.0 / c)).transpose(0, 1).contiguous().unsqueeze(2)
        d1 = torch.zeros_like(f1) if need1 else None
        d2p = torch.zeros_like(f2p) if need2 else None
        for k, (rows, cols) in enumerate(_windows(r, stride, h, w)):
            if d1 is not None:
                d1.addcmul_(g[k], f2p[:, :, rows, cols])
            if d2p is not None:
                d2p[:, :, rows, cols].addcmul_(g[k], f1)
        d2 = d2p[:, :, r : r + h, r : r + w] if d2p is not None else None
        return d1, d2, None, None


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
