"""Procedural textures the project makes itself: wood, tiles, carpet, paint, posters ...

Every generator is a pure function ``(rng, size) -> (size, size, 3) uint8 RGB``
that tiles seamlessly where it is meant to repeat (floors, walls).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

Texture = np.ndarray


def _smooth_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Seamless value noise in [0, 1]: a random grid upsampled with wrap-around."""
    grid = rng.random((cells, cells), dtype=np.float32)
    tiled = np.tile(grid, (3, 3))
    up = cv2.resize(tiled, (3 * size, 3 * size), interpolation=cv2.INTER_CUBIC)
    return np.clip(up[size : 2 * size, size : 2 * size], 0.0, 1.0)


def _to_uint8(img: np.ndarray) -> Texture:
    return np.clip(img, 0, 255).astype(np.uint8)


def _colour(rng: np.random.Generator, base: tuple[int, int, int], spread: float) -> np.ndarray:
    return np.clip(np.array(base, np.float32) + rng.normal(0, spread, 3), 0, 255)


def wood(rng: np.random.Generator, size: int = 128) -> Texture:
    """Planks along x: per-plank tone, fine grain along the plank, dark seams."""
    base = _colour(rng, (150, 100, 60), 25)
    n_planks = int(rng.choice([4, 8]))
    rows = np.arange(size) * n_planks // size
    tone = rng.uniform(0.8, 1.1, n_planks)[rows][:, None]
    grain = cv2.blur(rng.random((size, size), dtype=np.float32), (size // 4 | 1, 1))
    streak = _smooth_noise(rng, size, 6)
    shade = tone * (0.85 + 0.2 * grain + 0.1 * streak)
    seam = (np.arange(size) % (size // n_planks)) < max(1, size // 128)
    shade[seam, :] *= 0.6
    return _to_uint8(base[None, None, :] * shade[..., None])


def tiles(rng: np.random.Generator, size: int = 128) -> Texture:
    n = int(rng.choice([2, 4]))
    light = _colour(rng, (215, 210, 200), 20)
    dark = light * rng.uniform(0.6, 1.0) if rng.random() < 0.5 else light
    idx = np.arange(size) * n // size
    checker = ((idx[:, None] + idx[None, :]) % 2).astype(np.float32)[..., None]
    img = light * (1 - checker) + dark * checker
    img = img * (0.93 + 0.07 * _smooth_noise(rng, size, 16))[..., None]
    grout = (np.arange(size) % (size // n)) < max(1, size // 64)
    img[grout, :] = img[grout, :] * 0.55
    img[:, grout] = img[:, grout] * 0.55
    return _to_uint8(img)


def carpet(rng: np.random.Generator, size: int = 128) -> Texture:
    base = _colour(rng, (110, 100, 120), 40)
    fine = rng.random((size, size), dtype=np.float32)
    blotch = _smooth_noise(rng, size, 6)
    shade = 0.8 + 0.15 * fine + 0.15 * blotch
    return _to_uint8(base[None, None, :] * shade[..., None])


def paint(rng: np.random.Generator, size: int = 128) -> Texture:
    base = _colour(rng, (220, 215, 205), 25)
    shade = 0.95 + 0.05 * _smooth_noise(rng, size, 8)
    return _to_uint8(base[None, None, :] * shade[..., None])


def fabric(rng: np.random.Generator, size: int = 128) -> Texture:
    base = _colour(rng, (90, 110, 140), 50)
    y, x = np.mgrid[0:size, 0:size]
    weave = 0.85 + 0.15 * (((x // 2) + (y // 2)) % 2)
    shade = weave * (0.9 + 0.1 * _smooth_noise(rng, size, 8))
    return _to_uint8(base[None, None, :] * shade[..., None])


def poster(rng: np.random.Generator, size: int = 128) -> Texture:
    """A framed composition of coloured shapes and text-like lines."""
    img = np.empty((size, size, 3), np.float32)
    img[:] = _colour(rng, (230, 230, 225), 20)
    for _ in range(int(rng.integers(3, 7))):
        c = tuple(float(v) for v in rng.integers(0, 256, 3))
        x0, y0 = (int(v) for v in rng.integers(0, size, 2))
        w, h = (int(v) for v in rng.integers(size // 8, size // 2, 2))
        if rng.random() < 0.5:
            cv2.rectangle(img, (x0, y0), (x0 + w, y0 + h), c, -1)
        else:
            cv2.circle(img, (x0, y0), w // 2, c, -1)
    for row in range(int(size * 0.72), int(size * 0.92), max(2, size // 16)):
        length = int(rng.integers(size // 3, int(size * 0.85)))
        cv2.line(img, (size // 10, row), (size // 10 + length, row), (40, 40, 40), max(1, size // 64))
    border = max(2, size // 24)
    img[:border] = img[-border:] = 30
    img[:, :border] = img[:, -border:] = 30
    return _to_uint8(img)


def products(rng: np.random.Generator, size: int = 128) -> Texture:
    """A shelf face: a row of colourful packages with labels."""
    img = np.zeros((size, size, 3), np.float32)
    x = 0
    while x < size:
        w = int(rng.integers(size // 16, size // 6))
        top = int(rng.integers(0, size // 4))
        c = rng.integers(30, 256, 3).astype(np.float32)
        img[top:, x : x + w] = c
        label = rng.integers(150, 256, 3).astype(np.float32)
        img[size // 2 : size // 2 + size // 8, x + 1 : x + w - 1] = label
        x += w + 1
    return _to_uint8(img)


def books(rng: np.random.Generator, size: int = 128) -> Texture:
    img = np.full((size, size, 3), 40, np.float32)
    x = 0
    while x < size:
        w = int(rng.integers(size // 32 + 2, size // 10 + 3))
        top = int(rng.integers(0, size // 3))
        img[top:, x : x + w] = rng.integers(30, 220, 3)
        x += w
    return _to_uint8(img)


def door(rng: np.random.Generator, size: int = 128) -> Texture:
    img = wood(rng, size).astype(np.float32)
    m = size // 8
    for y0, y1 in ((m, size // 2 - m // 2), (size // 2 + m // 2, size - m)):
        img[y0:y1, m : size - m] *= 0.85
    return _to_uint8(img)


def metal(rng: np.random.Generator, size: int = 128) -> Texture:
    base = _colour(rng, (170, 172, 178), 15)
    brushed = cv2.blur(rng.random((size, size), dtype=np.float32), (9, 1))
    return _to_uint8(base[None, None, :] * (0.85 + 0.2 * brushed)[..., None])


GENERATORS: dict[str, Callable[[np.random.Generator, int], Texture]] = {
    "wood": wood,
    "tiles": tiles,
    "carpet": carpet,
    "paint": paint,
    "fabric": fabric,
    "poster": poster,
    "products": products,
    "books": books,
    "door": door,
    "metal": metal,
}


def make_texture(kind: str, rng: np.random.Generator, size: int = 128) -> Texture:
    """A texture of ``kind`` (one of ``GENERATORS``)."""
    if kind not in GENERATORS:
        raise ValueError(f"unknown texture kind {kind!r}; valid: {', '.join(GENERATORS)}")
    return GENERATORS[kind](rng, size)
