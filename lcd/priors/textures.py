"""Procedural textures (pure numpy) for the generic bank's spheres and apples.

Textures are equirectangular: column ``u`` is the longitude, row ``v`` the polar
angle of :func:`lcd.priors.meshes.ellipsoid`'s UVs. Colours are RGB in [0, 1].
"""

from __future__ import annotations

import numpy as np

__all__ = ["BALL_STYLES", "apple_skin", "ball_texture"]

BALL_STYLES = ("soccer", "basketball", "tennis", "beach", "volleyball")

_H, _W = 64, 128  # texture rows x columns


def _directions() -> np.ndarray:
    """(H, W, 3) unit direction of each texel."""
    theta = (np.arange(_H) + 0.5) / _H * np.pi
    phi = (np.arange(_W) + 0.5) / _W * 2 * np.pi
    t, f = np.meshgrid(theta, phi, indexing="ij")
    return np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], -1)


def _to_uint8(rgb: np.ndarray) -> np.ndarray:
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
    return _to_uint8(out)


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
    return _to_uint8(rgb)
