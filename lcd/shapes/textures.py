"""Procedural textures the project makes itself: wood, tiles, carpet, paint, posters, balls, apples ...

The workspaces' surfaces: every generator in ``GENERATORS`` is a pure function
``(rng, size) -> (size, size, 3) uint8 RGB`` that tiles seamlessly where it is
meant to repeat (floors, walls); ``make_texture`` picks one by name.

The generic bank's spheres and apples (``ball_texture``, ``apple_skin``):
equirectangular (H, W, 3) uint8 textures, column ``u`` the longitude and row
``v`` the polar angle of :func:`lcd.shapes.meshes.ellipsoid`'s UVs.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

__all__ = ["BALL_STYLES", "GENERATORS", "Texture", "apple_skin", "ball_texture", "make_texture"]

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


# -- the generic bank's spheres (colours in [0, 1] until the last step) --------------------
BALL_STYLES = ("soccer", "basketball", "tennis", "beach", "volleyball")

_H, _W = 64, 128  # rows x columns of the sphere textures


def _directions() -> np.ndarray:
    """(H, W, 3) unit direction of each texel."""
    theta = (np.arange(_H) + 0.5) / _H * np.pi
    phi = (np.arange(_W) + 0.5) / _W * 2 * np.pi
    t, f = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], -1)


def _unit_to_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(rgb * 255), 0, 255).astype(np.uint8)


def _icosahedron() -> np.ndarray:
    g = (1 + 5**0.5) / 2
    v: list[tuple[float, float, float]] = [(0, s1, s2 * g) for s1 in (-1, 1) for s2 in (-1, 1)]
    v = v + [(s1, s2 * g, 0) for s1 in (-1, 1) for s2 in (-1, 1)]
    v = v + [(s2 * g, 0, s1) for s1 in (-1, 1) for s2 in (-1, 1)]
    a = np.array(v, np.float64)
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def ball_texture(style: str, rng: np.random.Generator) -> np.ndarray:
    """A ball pattern as an (H, W, 3) uint8 texture.

    Args:
        style: one of ``BALL_STYLES``.
        rng: draws colours and the pattern's orientation.
    """
    if style not in BALL_STYLES:
        raise ValueError(f"unknown ball style {style!r}; valid ones: {BALL_STYLES}")
    d = _directions() @ _random_rotation(rng).T
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    out = np.ones(d.shape, np.float64)
    if style == "soccer":
        near = (d @ _icosahedron().T).max(-1)  # pentagon centres of a truncated icosahedron
        out[near > 0.93] = 0.08
        out *= 0.95 + 0.05 * rng.random()
    elif style == "basketball":
        out[:] = np.array([0.85, 0.38, 0.1]) * rng.uniform(0.85, 1.05)
        seam = (np.abs(x) < 0.035) | (np.abs(z) < 0.035) | (np.abs(np.abs(y) - 0.7) < 0.03)
        out[seam] = 0.05
    elif style == "tennis":
        out[:] = np.array([0.8, 0.9, 0.2]) * rng.uniform(0.9, 1.05)
        phi = np.arctan2(y, x)
        out[np.abs(z - 0.55 * np.sin(2 * phi) * np.sqrt(1 - z**2)) < 0.05] = 0.97
    elif style == "beach":
        phi = np.arctan2(y, x) % (2 * np.pi)
        palette = rng.permutation(
            np.array([[0.9, 0.1, 0.1], [0.1, 0.3, 0.9], [0.95, 0.85, 0.1],
                      [0.1, 0.7, 0.2], [1.0, 1.0, 1.0], [0.95, 0.5, 0.1]])
        )  # fmt: skip
        out[:] = palette[(phi / (2 * np.pi) * 6).astype(int) % 6]
        out[np.abs(z) > 0.93] = 1.0
    else:  # volleyball: three bands of panels in three colours
        colours = rng.permutation(np.array([[0.95, 0.95, 0.92], [0.1, 0.3, 0.8], [0.95, 0.8, 0.1]]))
        axis = np.argmax(np.abs(d), -1)
        out[:] = colours[axis]
        seam = np.sort(np.abs(d), -1)
        out[(seam[..., 2] - seam[..., 1]) < 0.04] = 0.2
    return _unit_to_uint8(out)


def apple_skin(base: tuple[float, float, float], rng: np.random.Generator) -> np.ndarray:
    """An apple skin: ``base`` colour with vertical streaks, a blush and light speckles."""
    u = np.linspace(0.0, 1.0, _W, endpoint=False)
    waves = rng.uniform(0, 2 * np.pi, 3)
    streak = sum(np.sin(2 * np.pi * k * (3 + 2 * i) * u + waves[i]) for i, k in enumerate((1, 2, 3)))
    shade = 1.0 + 0.06 * streak[None, :] / 3.0 + 0.04 * rng.standard_normal((_H, _W))
    blush_colour = np.array(base) * np.array(rng.uniform([0.9, 0.4, 0.3], [1.1, 0.8, 0.6]))
    centre = rng.uniform(0, 1)
    blush = np.clip(np.cos(2 * np.pi * (u - centre)), 0, 1)[None, :, None] ** 2
    rgb = (1 - 0.6 * blush) * np.array(base) + 0.6 * blush * blush_colour
    rgb = rgb * shade[..., None]
    speckle = rng.random((_H, _W)) < 0.01
    rgb[speckle] = rgb[speckle] * 0.4 + 0.6 * np.array([0.95, 0.9, 0.7])
    return _unit_to_uint8(rgb)
