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


def _autograd_loop(f1: torch.Tensor, f2: torch.Tensor, d: int, s: int) -> torch.Tensor:
    """The correlation loop differentiated by autograd (the layer's gradient before it was written out)."""
    r = d // s * s
    f2p = torch.nn.functional.pad(f2, (r, r, r, r))
    h, w = f1.shape[-2:]
    grid = range(-r, r + 1, s)
    out = [(f1 * f2p[:, :, r + dy : r + dy + h, r + dx : r + dx + w]).mean(1) for dy in grid for dx in grid]
    return torch.stack(out, 1)


@pytest.mark.parametrize(("d", "s"), [(0, 1), (1, 1), (2, 1), (3, 2), (4, 2)])
def test_written_gradient_passes_gradcheck(d: int, s: int) -> None:
    g = torch.Generator().manual_seed(100 + d * 10 + s)
    f1 = torch.randn(2, 3, 5, 6, generator=g, dtype=torch.float64, requires_grad=True)
    f2 = torch.randn(2, 3, 5, 6, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: correlation(a, b, d, s), (f1, f2))


@pytest.mark.parametrize("channels_last", [False, True])
def test_written_gradient_equals_autograds_of_the_loop(channels_last: bool) -> None:
    g = torch.Generator().manual_seed(7)
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    a = torch.randn(3, 8, 12, 16, generator=g).contiguous(memory_format=fmt)
    b = torch.randn(3, 8, 12, 16, generator=g).contiguous(memory_format=fmt)
    upstream = torch.randn(3, num_displacements(4, 1), 12, 16, generator=g)
    grads = []
    for fn in (lambda x, y: correlation(x, y, 4, 1), lambda x, y: _autograd_loop(x, y, 4, 1)):
        x, y = a.clone().requires_grad_(), b.clone().requires_grad_()
        out = fn(x, y)
        (out * upstream).sum().backward()
        grads.append((out.detach(), x.grad, y.grad))
    (o1, x1, y1), (o2, x2, y2) = grads
    assert torch.equal(o1, o2) or torch.allclose(o1, o2, rtol=0, atol=1e-6)
    torch.testing.assert_close(x1, x2, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(y1, y2, rtol=1e-5, atol=1e-6)


def test_gradient_to_one_input_only() -> None:
    g = torch.Generator().manual_seed(9)
    f1 = torch.randn(1, 4, 6, 6, generator=g, requires_grad=True)
    f2 = torch.randn(1, 4, 6, 6, generator=g)
    correlation(f1, f2, 2, 1).sum().backward()
    x = f1.detach().clone().requires_grad_()
    _autograd_loop(x, f2, 2, 1).sum().backward()
    torch.testing.assert_close(f1.grad, x.grad, rtol=1e-5, atol=1e-6)
    assert f2.grad is None


def test_forward_without_grad_is_the_same_loop() -> None:
    g = torch.Generator().manual_seed(11)
    f1, f2 = torch.randn(2, 2, 4, 7, 9, generator=g)
    with torch.no_grad():
        plain = correlation(f1, f2, 3, 1)
    tracked = correlation(f1.requires_grad_(), f2, 3, 1)
    assert torch.equal(plain, tracked.detach())
