"""Checks shared by everything that takes a (reference, live) image pair."""

from __future__ import annotations

import numpy as np


def check_image_pair(ref: np.ndarray, live: np.ndarray) -> None:
    """Raise ValueError unless ``ref`` and ``live`` are (H, W, 3) uint8 arrays of one size."""
    for name, img in (("ref", ref), ("live", live)):
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8:
            raise ValueError(f"{name} must be a uint8 array, got {getattr(img, 'dtype', type(img))}")
        if img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"{name} must be (H, W, 3), got {img.shape}")
    if ref.shape != live.shape:
        raise ValueError(f"ref and live must have the same size, got {ref.shape} and {live.shape}")
