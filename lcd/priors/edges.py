"""Edge images of object crops, the object prior filter's input (the paper's section 3.3).

A prior is cropped to its object's bounding box, turned to grey, filtered with
3x3 Sobel kernels in x and y, and the gradient magnitude is divided by its
maximum so every edge image lies in [0, 1] (a flat crop gives all zeros). The
result is resized to a square: 224x224 at the paper preset, smaller at the
cheap ones (``EDGE_SIZES``). All functions are pure.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from lcd.presets import PRESET_NAMES, preset_fields
from lcd.priors.types import ObjectPrior

__all__ = [
    "EDGE_SIZES",
    "crop_to_mask",
    "edge_image",
    "edge_images",
    "mask_box",
    "sobel_magnitude",
]

EDGE_SIZES: dict[str, int] = {p: int(preset_fields(p, "edges")["size"]) for p in PRESET_NAMES}
"""Side of the square edge image per preset (pixels)."""

_FLAT = 1e-6  # magnitudes below this (of a 0..1 grey image) count as no edge at all


def _check_rgb(rgb: np.ndarray) -> None:
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3:
        shape = getattr(rgb, "shape", type(rgb).__name__)
        raise ValueError(f"rgb must be an (h, w, 3) array, got {shape}")
    if rgb.dtype != np.uint8:
        raise ValueError(f"rgb must be uint8, got {rgb.dtype}")
    if rgb.shape[0] < 1 or rgb.shape[1] < 1:
        raise ValueError(f"rgb must not be empty, got {rgb.shape}")


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """The bounding box ``(y0, y1, x0, x1)`` (end exclusive) of a non-empty bool mask."""
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise ValueError(f"mask must be (h, w) bool, got {mask.shape} {mask.dtype}")
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        raise ValueError("mask is empty: no bounding box")
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def crop_to_mask(rgb: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``rgb`` and ``mask`` cropped to the mask's bounding box."""
    _check_rgb(rgb)
    if mask.shape != rgb.shape[:2]:
        raise ValueError(f"mask {mask.shape} does not match rgb {rgb.shape[:2]}")
    y0, y1, x0, x1 = mask_box(mask)
    return rgb[y0:y1, x0:x1], mask[y0:y1, x0:x1]


def sobel_magnitude(rgb: np.ndarray) -> np.ndarray:
    """Normalised Sobel gradient magnitude of an RGB crop.

    Args:
        rgb: (h, w, 3) uint8.

    Returns:
        (h, w) float32 in [0, 1]: the magnitude divided by its maximum; all zeros
        where the crop is flat.
    """
    _check_rgb(rgb)
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32) / 255.0
    gx = cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    magnitude = np.sqrt(gx * gx + gy * gy)
    peak = float(magnitude.max())
    if peak < _FLAT:
        return np.zeros(grey.shape, np.float32)
    return (magnitude / peak).astype(np.float32)


def edge_image(
    rgb: np.ndarray,
    mask: np.ndarray | None = None,
    size: int = EDGE_SIZES["paper"],
    masked: bool = False,
) -> np.ndarray:
    """The filter's input for one crop: box crop, Sobel magnitude, square resize.

    Args:
        rgb: (h, w, 3) uint8 image or crop.
        mask: optional (h, w) bool object mask; the crop is its bounding box.
            None uses the whole of ``rgb``.
        size: side of the square output (pixels).
        masked: if True (needs ``mask``), pixels outside the mask are set to the mean
            colour of the object before filtering, so only the object's own edges and
            outline remain. The paper filters the whole box (False, the default).

    Returns:
        (size, size) float32 in [0, 1].
    """
    if not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"size must be a positive int (pixels), got {size!r}")
    _check_rgb(rgb)
    if mask is not None:
        rgb, mask = crop_to_mask(rgb, mask)
        if masked:
            rgb = rgb.copy()
            rgb[~mask] = rgb[mask].mean(axis=0).round().astype(np.uint8)
    elif masked:
        raise ValueError("masked=True needs a mask")
    edges = sobel_magnitude(rgb)
    h, w = edges.shape
    interpolation = cv2.INTER_AREA if h >= size and w >= size else cv2.INTER_LINEAR
    out = cv2.resize(edges, (int(size), int(size)), interpolation=interpolation)
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def edge_images(items: Sequence[ObjectPrior | np.ndarray], size: int, masked: bool = False) -> np.ndarray:
    """Edge images of priors (cropped to their masks) or plain RGB crops, stacked.

    Returns:
        (N, size, size) float32 in [0, 1].
    """
    out = np.zeros((len(items), size, size), np.float32)
    for i, item in enumerate(items):
        if isinstance(item, ObjectPrior):
            out[i] = edge_image(item.rgb, item.mask, size, masked)
        elif isinstance(item, np.ndarray):
            out[i] = edge_image(item, None, size)
        else:
            raise TypeError(f"item {i} must be an ObjectPrior or an RGB array, got {type(item)}")
    return out
