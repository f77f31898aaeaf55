"""Training data of the object prior filter: random background crops and edge batches."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["batches", "sample_background_crops"]


def _check_backgrounds(backgrounds: Sequence[np.ndarray]) -> None:
    if not backgrounds:
        raise ValueError("backgrounds is empty: give at least one image to crop negatives from")
    for i, image in enumerate(backgrounds):
        if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
            shape = getattr(image, "shape", type(image).__name__)
            raise ValueError(f"backgrounds[{i}] must be an (H, W, 3) uint8 image, got {shape}")
        if image.dtype != np.uint8:
            raise ValueError(f"backgrounds[{i}] must be uint8, got {image.dtype}")


def sample_background_crops(
    backgrounds: Sequence[np.ndarray],
    n: int,
    sizes: Sequence[tuple[int, int]],
    rng: np.random.Generator,
    box_scale: tuple[float, float] = (0.5, 2.0),
    min_box: int = 8,
) -> list[np.ndarray]:
    """Random boxes of background images, sized like the positives, as RGB crops.

    Each crop picks a background image and a positive's ``(h, w)`` at random, scales
    both sides by one log-uniform factor in ``box_scale``, clamps the sides to
    ``[min_box, image side]`` and places the box uniformly inside the image.

    Args:
        backgrounds: (H, W, 3) uint8 images.
        n: number of crops (>= 0).
        sizes: ``(h, w)`` box sizes to imitate (pixels), e.g. of the positives.
        rng: draws images, sizes, scales and positions.
        box_scale: range of the scale factor.
        min_box: smallest side (pixels).

    Returns:
        ``n`` crops (copies, not views).
    """
    _check_backgrounds(backgrounds)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    if not sizes:
        raise ValueError("sizes is empty: give the box sizes (h, w) to imitate")
    crops = []
    log_lo, log_hi = np.log(box_scale[0]), np.log(box_scale[1])
    for _ in range(n):
        image = backgrounds[int(rng.integers(len(backgrounds)))]
        h, w = sizes[int(rng.integers(len(sizes)))]
        scale = float(np.exp(rng.uniform(log_lo, log_hi)))
        H, W = image.shape[:2]
        bh = int(np.clip(round(h * scale), min(min_box, H), H))
        bw = int(np.clip(round(w * scale), min(min_box, W), W))
        y = int(rng.integers(H - bh + 1))
        x = int(rng.integers(W - bw + 1))
        crops.append(image[y : y + bh, x : x + bw].copy())
    return crops


def batches(n: int, batch_size: int, rng: np.random.Generator) -> list[np.ndarray]:
    """A random partition of ``range(n)`` into batches of ``batch_size``.

    A last batch of one is merged into the one before (batch norm needs two samples).
    """
    if n < 2:
        raise ValueError(f"training needs at least 2 samples, got {n}")
    order = rng.permutation(n)
    out = [order[i : i + batch_size] for i in range(0, n, batch_size)]
    if len(out) > 1 and len(out[-1]) == 1:
        last = out.pop()
        out[-1] = np.concatenate([out[-1], last])
    return out
