"""Correlation layer against a naive per-pixel reference."""

from __future__ import annotations

import pytest
import torch

from lcd.detect.correlation import Correlation, correlation, num_displacements


def _naive(f1: torch.Tensor, f2: torch.Tensor, d: int, s: int) -> torch.Tensor:
    b, c, h, w = f1.shape
    grid = range(-(d // s) * s, d + 1, s)
    disps = [(dy, dx) for dy in grid for dx in grid]
    out = torch.zeros(b, len(disps), h, w, dtype=f1.dtype)
    for k, (dy, dx) in enumerate(disps):
        for y in range(h):
            for x in range(w):
                yy, xx = y + dy, x + dx
                if 0 <= yy < h and 0 <= xx < w:
                    out[:, k, y, x] = (f1[:, :, y, x] * f2[:, :, yy, xx]).sum(1) / c
    return out


@pytest.mark.parametrize(("d", "s"), [(0, 1), (1, 1), (2, 1), (3, 2), (4, 2)])
def test_matches_naive_loop(d: int, s: int) -> None:
    g = torch.Generator().manual_seed(d * 10 + s)
    f1 = torch.randn(2, 5, 6, 7, generator=g, dtype=torch.float64)
    f2 = torch.randn(2, 5, 6, 7, generator=g, dtype=torch.float64)
    out = correlation(f1, f2, d, s)
    assert out.shape == (2, num_displacements(d, s), 6, 7)
    torch.testing.assert_close(out, _naive(f1, f2, d, s), rtol=1e-12, atol=1e-12)


def test_zero_displacement_is_channel_mean_of_product() -> None:
    g = torch.Generator().manual_seed(3)
    f1, f2 = torch.randn(2, 3, 4, 5, 6, generator=g)
    torch.testing.assert_close(Correlation(0)(f1, f2), (f1 * f2).mean(1, keepdim=True))


def test_gradients_flow_and_bad_input() -> None:
    f1 = torch.randn(1, 2, 3, 3, requires_grad=True)
    correlation(f1, torch.randn(1, 2, 3, 3), 1).sum().backward()
    assert f1.grad is not None and torch.isfinite(f1.grad).all()
    with pytest.raises(ValueError, match="one shape"):
        correlation(torch.zeros(1, 2, 3, 3), torch.zeros(1, 2, 3, 4), 1)
    with pytest.raises(ValueError, match="stride"):
        num_displacements(2, 0)
