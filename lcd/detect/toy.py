"""A toy change task for tests, benchmarks and smoke runs: rectangles on textures.

``toy_sampler`` has the :data:`lcd.detect.train.Sampler` signature. The
reference is a smooth random texture; the live image is the same texture with
a little global brightness jitter and pixel noise, plus (with probability
``p_change``) one solid rectangle of 6-20 % of the image width: the change.
A random-width band at one image border is marked invalid, as an alignment
warp would leave it.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from lcd.data.pairs import PairBatch

__all__ = ["toy_pairs", "toy_sampler"]


def _texture(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    coarse = rng.uniform(0, 255, size=(max(2, height // 8), max(2, width // 8), 3))
    img = cv2.resize(coarse.astype(np.float32), (width, height), interpolation=cv2.INTER_LINEAR)
    return img  # (H, W, 3) float32 in [0, 255]


def _one_pair(
    rng: np.random.Generator, height: int, width: int, p_change: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ref = _texture(rng, height, width)
    live = ref * rng.uniform(0.9, 1.1) + rng.normal(0, 3.0, size=ref.shape)
    change = np.zeros((height, width), bool)
    if rng.random() < p_change:
        rh = int(rng.integers(max(2, height * 6 // 100), max(3, height * 20 // 100) + 1))
        rw = int(rng.integers(max(2, width * 6 // 100), max(3, width * 20 // 100) + 1))
        y, x = int(rng.integers(0, height - rh + 1)), int(rng.integers(0, width - rw + 1))
        live[y : y + rh, x : x + rw] = rng.uniform(0, 255, size=3)
        change[y : y + rh, x : x + rw] = True
    valid = np.ones((height, width), bool)
    band = int(rng.integers(0, max(1, width // 10)))
    if band:
        valid[:, :band] = False
    to_u8 = lambda a: np.clip(a, 0, 255).astype(np.uint8)  # noqa: E731
    return to_u8(ref), to_u8(live), change, valid


def toy_pairs(rng: np.random.Generator, n: int, height: int, width: int, p_change: float = 0.8) -> PairBatch:
    """``n`` toy pairs of ``height`` x ``width`` pixels."""
    if n < 0 or height < 8 or width < 8:
        raise ValueError(f"toy_pairs needs n >= 0 and images >= 8x8, got {n}, {width}x{height}")
    parts = [_one_pair(rng, height, width, p_change) for _ in range(n)]
    if not parts:
        z = np.zeros((0, height, width), bool)
        return PairBatch(
            np.zeros((0, height, width, 3), np.uint8), np.zeros((0, height, width, 3), np.uint8), z, z
        )
    ref, live, change, valid = (np.stack(a) for a in zip(*parts, strict=True))
    return PairBatch(ref, live, change, valid)


def toy_sampler(
    height: int, width: int, p_change: float = 0.8
) -> Callable[[np.random.Generator, int], PairBatch]:
    """A sampler of toy pairs at ``height`` x ``width`` pixels."""

    def sample(rng: np.random.Generator, batch_size: int) -> PairBatch:
        return toy_pairs(rng, batch_size, height, width, p_change)

    return sample
