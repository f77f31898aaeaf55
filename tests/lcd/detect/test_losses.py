"""Imbalance losses: invalid pixels ignored, all-negative images handled."""

from __future__ import annotations

import pytest
import torch

from lcd.detect.losses import bce_dice_loss, focal_loss

LOSSES = [bce_dice_loss, focal_loss]


@pytest.mark.parametrize("loss_fn", LOSSES)
def test_invalid_pixels_do_not_matter(loss_fn) -> None:
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(2, 1, 8, 8, generator=g)
    target = torch.rand(2, 8, 8, generator=g) > 0.8
    valid = torch.ones(2, 8, 8, dtype=torch.bool)
    valid[:, :, :3] = False
    other = logits.clone()
    other[:, 0, :, :3] = 100.0 * torch.randn(2, 8, 3, generator=g)
    target2 = target.clone()
    target2[:, :, :3] = ~target2[:, :, :3]
    torch.testing.assert_close(loss_fn(logits, target, valid), loss_fn(other, target2, valid))


@pytest.mark.parametrize("loss_fn", LOSSES)
def test_all_negative_is_finite_and_prefers_no_change(loss_fn) -> None:
    target = torch.zeros(2, 8, 8, dtype=torch.bool)
    low = loss_fn(torch.full((2, 1, 8, 8), -5.0), target)
    high = loss_fn(torch.full((2, 1, 8, 8), 5.0), target)
    assert torch.isfinite(low) and torch.isfinite(high) and low < high


@pytest.mark.parametrize("loss_fn", LOSSES)
def test_no_valid_pixels_gives_zero(loss_fn) -> None:
    out = loss_fn(
        torch.randn(1, 1, 4, 4), torch.ones(1, 4, 4, dtype=torch.bool), torch.zeros(1, 4, 4, dtype=torch.bool)
    )
    assert float(out) == 0.0


def test_small_object_right_beats_wrong() -> None:
    target = torch.zeros(1, 32, 32, dtype=torch.bool)
    target[0, 10:12, 10:12] = True  # 4 of 1024 pixels
    right = torch.where(target, 5.0, -5.0)[:, None]
    all_bg = torch.full((1, 1, 32, 32), -5.0)
    assert bce_dice_loss(right, target) < 0.5 * bce_dice_loss(all_bg, target)


def test_shape_mismatch_raises() -> None:
    with pytest.raises(ValueError, match="must match"):
        bce_dice_loss(torch.zeros(1, 1, 4, 4), torch.zeros(1, 4, 5, dtype=torch.bool))


def test_bool_masks_give_the_loss_of_their_float_masks_bit_for_bit():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(3, 1, 9, 11, generator=g, requires_grad=True)
    target = torch.rand(3, 9, 11, generator=g) > 0.8
    valid = torch.rand(3, 9, 11, generator=g) > 0.1
    a = bce_dice_loss(logits, target, valid)
    (ga,) = torch.autograd.grad(a, logits)
    b = bce_dice_loss(logits, target.float(), valid.float())
    (gb,) = torch.autograd.grad(b, logits)
    assert torch.equal(a, b) and torch.equal(ga, gb)
    t = target[:, ::2]  # a strided bool view
    assert torch.equal(
        bce_dice_loss(logits[:, :, ::2], t, valid[:, ::2]),
        bce_dice_loss(logits[:, :, ::2], t.float(), valid[:, ::2].float()),
    )
