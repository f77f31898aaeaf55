"""Hand-made frames for the candidate tests."""

from __future__ import annotations

import cv2
import numpy as np


def mask(rows: list[str]) -> np.ndarray:
    """A bool mask from strings: "x" is True."""
    return np.array([[c == "x" for c in r] for r in rows], dtype=bool)


def prob_from(m: np.ndarray, value: float = 0.9) -> np.ndarray:
    """A float32 probability map: ``value`` on ``m``, 0.1 elsewhere."""
    return np.where(m, np.float32(value), np.float32(0.1)).astype(np.float32)


def floor(height: int, width: int, rng: np.random.Generator, base: int = 170, spread: int = 25) -> np.ndarray:
    """A smooth, mildly textured floor image (H, W, 3) uint8."""
    small = rng.normal(0.0, spread, (max(2, height // 4), max(2, width // 4), 3))
    noise = cv2.resize(small.astype(np.float32), (width, height), interpolation=cv2.INTER_CUBIC)
    tint = np.array([1.0, 0.95, 0.85], np.float32)
    return np.clip(base * tint + noise, 0, 255).astype(np.uint8)


def pair(height: int = 48, width: int = 64, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(live, ref) with live an exact copy of ref."""
    ref = floor(height, width, np.random.default_rng(seed))
    return ref.copy(), ref
