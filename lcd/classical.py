"""The classical change detector a practitioner tries first.

Blur both (aligned) images a little, take a per-pixel colour distance, pick a
threshold with Otsu's method over the valid pixels, clean the mask with a
morphological opening and closing, and drop components smaller than a
minimum area. No learning, no training data: the floor every learned
detector must beat.

Degenerate histograms: Otsu always splits a histogram in two, even one that
is pure sensor noise or all zeros (identical images). The threshold is
therefore floored at ``min_threshold``, so differences below it are never
change, whatever Otsu says.

Invalid pixels (outside the alignment warp) are filled with the reference
before blurring, so the warp's black border does not bleed into valid pixels,
and they are never flagged.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from lcd.images import check_image_pair

__all__ = ["BaselineConfig", "classical_change", "classical_change_batch", "difference_map"]

DISTANCES = ("max", "l2")
THRESHOLDS = ("otsu", "fixed")


@dataclass(frozen=True)
class BaselineConfig:
    """Parameters of the classical difference detector."""

    blur_sigma: float = 1.0  # pixels; Gaussian blur of both images, 0 = none
    distance: str = "max"  # "max": max over channels of |ref - live|; "l2": RGB L2 / sqrt(3)
    threshold: str = "otsu"  # "otsu" over valid pixels, or "fixed" (= min_threshold)
    min_threshold: float = 25.0  # grey levels (0..255); floor on the threshold
    open_radius: int = 1  # pixels; opening removes specks thinner than 2r + 1, 0 = none
    close_radius: int = 1  # pixels; closing fills gaps narrower than 2r + 1, 0 = none
    min_area_px: int = 4  # pixels; smaller connected components are dropped

    def __post_init__(self) -> None:
        if self.distance not in DISTANCES:
            raise ValueError(f"distance must be one of {DISTANCES}, got {self.distance!r}")
        if self.threshold not in THRESHOLDS:
            raise ValueError(f"threshold must be one of {THRESHOLDS}, got {self.threshold!r}")
        if self.blur_sigma < 0:
            raise ValueError(f"blur_sigma must be >= 0, got {self.blur_sigma}")
        if not 0.0 <= self.min_threshold <= 255.0:
            raise ValueError(f"min_threshold must be in [0, 255], got {self.min_threshold}")
        for name in ("open_radius", "close_radius", "min_area_px"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


def _check(ref: np.ndarray, live: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    check_image_pair(ref, live)
    if valid is None:
        return np.ones(ref.shape[:2], dtype=bool)
    valid = np.asarray(valid)
    if valid.dtype != np.bool_ or valid.shape != ref.shape[:2]:
        raise ValueError(
            f"valid must be (H, W) bool matching {ref.shape[:2]}, got {valid.shape} {valid.dtype}"
        )
    return valid


def difference_map(
    ref: np.ndarray,
    live: np.ndarray,
    valid: np.ndarray | None = None,
    config: BaselineConfig = BaselineConfig(),  # noqa: B008 (frozen, immutable)
) -> np.ndarray:
    """The per-pixel change score that ``classical_change`` thresholds.

    Args:
        ref: (H, W, 3) uint8 reference image.
        live: (H, W, 3) uint8 live image aligned to ``ref``.
        valid: optional (H, W) bool; False pixels score 0.
        config: blur and distance.

    Returns:
        (H, W) float32 colour distance in grey levels (0..255); sweep a
        threshold over it for a precision-recall curve.

    Raises:
        ValueError: on non-uint8 or non-(H, W, 3) images, a size mismatch, or a
            ``valid`` that is not (H, W) bool.
    """
    valid = _check(ref, live, valid)
    a: np.ndarray = ref.astype(np.float32)
    b: np.ndarray = np.where(valid[..., None], live, ref).astype(np.float32)
    if config.blur_sigma > 0:
        a = cv2.GaussianBlur(a, (0, 0), config.blur_sigma)
        b = cv2.GaussianBlur(b, (0, 0), config.blur_sigma)
    diff = np.abs(a - b)
    if config.distance == "max":
        score = diff.max(axis=2)
    else:
        score = np.sqrt((diff * diff).sum(axis=2) / 3.0)
    score[~valid] = 0.0
    return score.astype(np.float32)


def _threshold(score: np.ndarray, valid: np.ndarray, config: BaselineConfig) -> float:
    """Otsu over valid pixels (or the fixed value), floored at ``min_threshold``."""
    if config.threshold == "fixed" or not valid.any():
        return config.min_threshold
    levels = np.clip(np.rint(score[valid]), 0, 255).astype(np.uint8)[None, :]
    if levels.min() == levels.max():  # a flat histogram has no two classes
        return config.min_threshold
    otsu, _ = cv2.threshold(levels, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return max(float(otsu), config.min_threshold)


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _clean(mask: np.ndarray, config: BaselineConfig) -> np.ndarray:
    """Opening, closing and minimum-area filtering of a bool mask."""
    out: np.ndarray = mask.astype(np.uint8)
    if config.open_radius > 0:
        out = cv2.morphologyEx(out, cv2.MORPH_OPEN, _disk(config.open_radius))
    if config.close_radius > 0:
        out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, _disk(config.close_radius))
    if config.min_area_px > 1 and out.any():
        count, labels, stats, _ = cv2.connectedComponentsWithStats(out, connectivity=8)
        keep = stats[:, cv2.CC_STAT_AREA] >= config.min_area_px
        keep[0] = False  # the background label
        return keep[labels]
    return out.astype(bool)


def classical_change(
    ref: np.ndarray,
    live: np.ndarray,
    valid: np.ndarray | None = None,
    config: BaselineConfig = BaselineConfig(),  # noqa: B008 (frozen, immutable)
) -> np.ndarray:
    """Change mask by thresholded, cleaned colour difference.

    Args:
        ref: (H, W, 3) uint8 reference image.
        live: (H, W, 3) uint8 live image aligned to ``ref``.
        valid: optional (H, W) bool; False pixels are never change.
        config: detector parameters.

    Returns:
        (H, W) bool change mask.

    Raises:
        ValueError: as ``difference_map``.
    """
    valid = _check(ref, live, valid)
    score = difference_map(ref, live, valid, config)
    mask = (score > _threshold(score, valid, config)) & valid
    return _clean(mask, config) & valid


def classical_change_batch(
    refs: np.ndarray,
    lives: np.ndarray,
    valids: np.ndarray | None = None,
    config: BaselineConfig = BaselineConfig(),  # noqa: B008 (frozen, immutable)
) -> np.ndarray:
    """``classical_change`` on each pair of a batch (Otsu runs per image).

    Args:
        refs: (B, H, W, 3) uint8.
        lives: (B, H, W, 3) uint8.
        valids: optional (B, H, W) bool.
        config: detector parameters.

    Returns:
        (B, H, W) bool change masks.

    Raises:
        ValueError: on mismatched batch shapes or the errors of ``classical_change``.
    """
    refs, lives = np.asarray(refs), np.asarray(lives)
    if refs.ndim != 4 or refs.shape != lives.shape:
        raise ValueError(f"refs and lives must both be (B, H, W, 3), got {refs.shape} and {lives.shape}")
    if valids is not None and np.asarray(valids).shape != refs.shape[:3]:
        raise ValueError(f"valids must be {refs.shape[:3]}, got {np.asarray(valids).shape}")
    masks = np.zeros(refs.shape[:3], dtype=bool)
    for i in range(refs.shape[0]):
        masks[i] = classical_change(refs[i], lives[i], None if valids is None else valids[i], config)
    return masks
