"""Losses for change masks with severe class imbalance (small objects).

Changed pixels are often well under 1 % of an image. Plain BCE then learns to
say "no change" everywhere. The default, ``bce_dice``, is

    loss = BCE(pos_weight)  +  dice_weight * (1 - soft Dice)

- the BCE term (mean over valid pixels, changed pixels weighted by
  ``pos_weight``) gives dense, well-conditioned per-pixel gradients;
- the soft-Dice term (Milletari et al. 2016), computed over the whole batch,
  is a differentiable F-score surrogate: it is invariant to the number of
  background pixels, so tiny objects weigh as much as large ones, and it
  optimises the quantity the project reports (pixelwise F).

Dice is pooled over the batch (not per image) so images without any change
add no 0/0 terms; with smoothing 1 an all-negative batch still pushes the
predictions toward 0 and stays finite. ``focal`` (Lin et al. 2017) is offered as
the alternative. Pixels with ``valid == False`` (outside the alignment warp)
contribute nothing to either loss; a batch without valid pixels has loss 0.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from lcd.detect.config import DetectorConfig

__all__ = ["bce_dice_loss", "change_loss", "focal_loss"]


def _prepare(
    logits: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    if logits.ndim == 4 and logits.shape[1] == 1:
        logits = logits[:, 0]  # (B, H, W)
    if logits.ndim != 3 or logits.shape != target.shape:
        raise ValueError(
            f"logits (B, 1, H, W) or (B, H, W) must match target (B, H, W), got "
            f"{tuple(logits.shape)} and {tuple(target.shape)}"
        )
    if valid is None:
        valid = torch.ones_like(target, dtype=torch.bool)
    if valid.shape != target.shape:
        raise ValueError(f"valid {tuple(valid.shape)} must match target {tuple(target.shape)}")
    return logits, _as_float(target, logits.dtype), _as_float(valid, logits.dtype)


def _as_float(mask: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``mask.to(dtype)``; a bool mask goes through a uint8 view (same 0/1 values; on CPU
    torch's bool-to-float cast is about 8x slower than uint8-to-float)."""
    if mask.dtype == torch.bool:
        mask = mask.view(torch.uint8)
    return mask.to(dtype)


def bce_dice_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    valid: torch.Tensor | None = None,
    pos_weight: float = 5.0,
    dice_weight: float = 1.0,
    smooth: float = 1.0,
) -> torch.Tensor:
    """Weighted BCE (mean over valid pixels) plus batch-pooled soft Dice.

    Args:
        logits: (B, 1, H, W) or (B, H, W) change logits.
        target: (B, H, W) bool or {0, 1} float change mask.
        valid: (B, H, W) bool, False on pixels to ignore; None means all valid.
        pos_weight: BCE weight of changed pixels.
        dice_weight: weight of the Dice term.
        smooth: additive smoothing of the Dice ratio (pixels).
    """
    logits, t, v = _prepare(logits, target, valid)
    n_valid = v.sum().clamp_min(1.0)
    pw = torch.tensor(pos_weight, dtype=logits.dtype, device=logits.device)
    bce = F.binary_cross_entropy_with_logits(logits, t, weight=v, pos_weight=pw, reduction="sum")
    p = torch.sigmoid(logits) * v
    tv = t * v
    dice = (2.0 * (p * tv).sum() + smooth) / (p.sum() + tv.sum() + smooth)
    return bce / n_valid + dice_weight * (1.0 - dice)


def focal_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    valid: torch.Tensor | None = None,
    gamma: float = 2.0,
    alpha: float = 0.75,
) -> torch.Tensor:
    """Binary focal loss, mean over valid pixels (``alpha`` weighs the change class)."""
    logits, t, v = _prepare(logits, target, valid)
    ce = F.binary_cross_entropy_with_logits(logits, t, reduction="none")
    p = torch.sigmoid(logits)
    p_true = p * t + (1.0 - p) * (1.0 - t)
    w = (alpha * t + (1.0 - alpha) * (1.0 - t)) * (1.0 - p_true).pow(gamma)
    return (w * ce * v).sum() / v.sum().clamp_min(1.0)


def change_loss(
    cfg: DetectorConfig, logits: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None
) -> torch.Tensor:
    """The loss ``cfg.loss`` names, with its parameters from ``cfg``."""
    if cfg.loss == "bce_dice":
        return bce_dice_loss(logits, target, valid, cfg.bce_pos_weight, cfg.dice_weight)
    if cfg.loss == "focal":
        return focal_loss(logits, target, valid, cfg.focal_gamma, cfg.focal_alpha)
    raise ValueError(f"unknown loss {cfg.loss!r}")
