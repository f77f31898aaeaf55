"""The nine generic categories as procedural objects built from primitives.

Each builder draws sizes, proportions and colours from the ``rng`` it is given
and returns the object as an :class:`~lcd.shapes.parts.Assembly` of parts in its
own frame (metres, z up, resting near the origin) and the textures they name.
``build_object`` is the one entry.
Sizes follow real objects roughly (an apple 7-9 cm across, a handbag 25-32 cm).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lcd.priors.categories import GENERIC_CATEGORIES
from lcd.shapes.meshes import ellipsoid, tube
from lcd.shapes.parts import Assembly, Part, hsv, quat_axis_angle
from lcd.shapes.textures import BALL_STYLES, apple_skin, ball_texture

__all__ = ["BUILDERS", "build_object"]

_WHITE = (1.0, 1.0, 1.0, 1.0)
_Y90 = quat_axis_angle((0, 1, 0), np.pi / 2)  # turns a z-axis cylinder or capsule onto x


def _along(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion turning +z onto the direction from ``a`` to ``b``."""
    d = (b - a) / np.linalg.norm(b - a)
    axis = np.cross([0.0, 0.0, 1.0], d)
    if np.linalg.norm(axis) < 1e-9:
        return (0.0, 0.0, 0.0, 1.0) if d[2] > 0 else (1.0, 0.0, 0.0, 0.0)
    return quat_axis_angle(tuple(axis), float(np.arccos(np.clip(d[2], -1, 1))))


def _shade(rgba: tuple[float, ...], k: float) -> tuple[float, float, float, float]:
    """``rgba``'s colour scaled by ``k``, opaque."""
    return (rgba[0] * k, rgba[1] * k, rgba[2] * k, 1.0)


def _capsule(a: np.ndarray, b: np.ndarray, radius: float, rgba) -> Part:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Part("capsule", (radius, float(np.linalg.norm(b - a))), tuple((a + b) / 2), _along(a, b), rgba)


def _metal_or_plastic(rng: np.random.Generator) -> tuple[float, float, float, float]:
    if rng.random() < 0.65:
        return hsv(rng.uniform(0.55, 0.65), rng.uniform(0.0, 0.08), rng.uniform(0.45, 0.75))
    return hsv(rng.random(), rng.uniform(0.5, 0.9), rng.uniform(0.6, 0.95))


def apple(rng: np.random.Generator) -> Assembly:
    r = rng.uniform(0.035, 0.045)
    rz = r * rng.uniform(0.8, 0.95)
    family = rng.choice(3, p=[0.6, 0.25, 0.15])
    base = [
        hsv(rng.uniform(-0.02, 0.02), rng.uniform(0.7, 0.9), rng.uniform(0.55, 0.85)),
        hsv(rng.uniform(0.2, 0.28), rng.uniform(0.6, 0.8), rng.uniform(0.6, 0.85)),
        hsv(rng.uniform(0.12, 0.15), rng.uniform(0.6, 0.85), rng.uniform(0.8, 0.95)),
    ][family]
    skin = apple_skin(base[:3], rng)
    parts = [Part("mesh", (), rgba=_WHITE, texture="skin", mesh=ellipsoid((r, r, rz)))]
    tilt = quat_axis_angle((1, 0, 0), rng.uniform(-0.4, 0.4))
    stem = rng.uniform(0.012, 0.02)
    parts.append(Part("cylinder", (0.0025, stem), (0.0, 0.0, rz + stem / 2 - 0.004), tilt,
                      hsv(0.08, 0.6, 0.3)))  # fmt: skip
    if rng.random() < 0.5:
        leaf = ellipsoid((0.016, 0.007, 0.0015))
        spin = quat_axis_angle((0, 0, 1), rng.uniform(0, 2 * np.pi))
        parts.append(Part("mesh", (), (0.008, 0.0, rz + 0.006), spin, hsv(0.3, 0.7, 0.5), mesh=leaf))
    return Assembly(tuple(parts), {"skin": skin})


def bottle(rng: np.random.Generator) -> Assembly:
    r, h = rng.uniform(0.028, 0.04), rng.uniform(0.12, 0.2)
    glass = [
        hsv(0.33, 0.6, 0.45),
        hsv(0.08, 0.8, 0.4),
        hsv(0.58, 0.5, 0.8),
        hsv(0.55, 0.08, 0.92),
        hsv(rng.random(), 0.7, 0.8),
    ][rng.integers(5)]
    neck_r, neck_l = r * rng.uniform(0.3, 0.42), rng.uniform(0.03, 0.05)
    shoulder = r * rng.uniform(0.6, 1.0)
    parts = [
        Part("cylinder", (r, h), (0.0, 0.0, h / 2), rgba=glass),
        Part("mesh", (), (0.0, 0.0, h), rgba=glass, mesh=ellipsoid((r, r, shoulder))),
        Part("cylinder", (neck_r, neck_l), (0.0, 0.0, h + shoulder * 0.8 + neck_l / 2), rgba=glass),
        Part("cylinder", (neck_r * 1.15, 0.014), (0.0, 0.0, h + shoulder * 0.8 + neck_l + 0.007),
             rgba=hsv(rng.random(), rng.uniform(0.3, 0.9), rng.uniform(0.3, 0.95))),
    ]  # fmt: skip
    if rng.random() < 0.7:
        band = h * rng.uniform(0.3, 0.5)
        colour = hsv(rng.random(), rng.uniform(0.2, 0.9), 0.9)
        parts.append(Part("cylinder", (r * 1.04, band), (0.0, 0.0, h * rng.uniform(0.35, 0.55)), rgba=colour))
    return Assembly(tuple(parts))


def fork(rng: np.random.Generator) -> Assembly:
    colour, t = _metal_or_plastic(rng), rng.uniform(0.0018, 0.0028)
    hl, hw = rng.uniform(0.05, 0.065), rng.uniform(0.005, 0.0075)
    parts = [
        Part("cuboid", (hl, hw, t), (-hl, 0.0, 0.0), rgba=colour),
        Part("cuboid", (0.013, hw * 0.6, t * 0.9), (0.012, 0.0, 0.0), rgba=colour),
        Part("cuboid", (0.01, 0.0115, t * 0.9), (0.034, 0.0, 0.0), rgba=colour),
    ]
    tine = rng.uniform(0.017, 0.022)
    for y in (-0.0095, -0.0032, 0.0032, 0.0095):
        parts.append(Part("cuboid", (tine, 0.0017, t * 0.8), (0.044 + tine, y, 0.0), rgba=colour))
    return Assembly(tuple(parts))


def spoon(rng: np.random.Generator) -> Assembly:
    colour, t = _metal_or_plastic(rng), rng.uniform(0.0018, 0.0026)
    hl = rng.uniform(0.05, 0.065)
    bowl = (rng.uniform(0.022, 0.028), rng.uniform(0.014, 0.018), rng.uniform(0.004, 0.006))
    return Assembly((
        Part("cuboid", (hl, rng.uniform(0.005, 0.007), t), (-hl, 0.0, 0.0), rgba=colour),
        Part("cuboid", (0.012, 0.0035, t * 0.9), (0.01, 0.0, 0.0), rgba=colour),
        Part("mesh", (), (0.02 + bowl[0], 0.0, bowl[2] * 0.3), rgba=colour, mesh=ellipsoid(bowl)),
    ))  # fmt: skip


def toothbrush(rng: np.random.Generator) -> Assembly:
    handle = hsv(rng.random(), rng.uniform(0.5, 0.9), rng.uniform(0.7, 0.95))
    r, half = rng.uniform(0.0045, 0.006), rng.uniform(0.065, 0.08)
    tip = hsv(rng.random(), 0.7, 0.9)
    return Assembly((
        _capsule(np.array([-half, 0, 0]), np.array([half, 0, 0]), r, handle),
        Part("mesh", (), (-half * 0.4, 0.0, 0.0), rgba=hsv(rng.random(), 0.6, 0.8),
             mesh=ellipsoid((half * 0.3, r * 1.15, r * 1.15))),
        Part("cuboid", (0.014, 0.0055, 0.0035), (half + 0.012, 0.0, 0.0), rgba=handle),
        Part("cuboid", (0.012, 0.005, 0.005), (half + 0.012, 0.0, 0.008), rgba=_WHITE),
        Part("cuboid", (0.011, 0.0045, 0.0009), (half + 0.012, 0.0, 0.0135), rgba=tip),
    ))  # fmt: skip


def banana(rng: np.random.Generator) -> Assembly:
    radius, span = rng.uniform(0.09, 0.13), np.deg2rad(rng.uniform(70, 100))
    thick, n = rng.uniform(0.014, 0.019), 24
    t = np.linspace(0.0, 1.0, n + 1)
    ang = -span / 2 + span * t
    pts = np.stack([radius * np.sin(ang), np.zeros_like(ang), -radius * np.cos(ang)], 1)
    profile = thick * (0.3 + 0.7 * np.sin(np.pi * t) ** 0.5)
    skin = hsv(rng.uniform(0.12, 0.17), rng.uniform(0.65, 0.9), rng.uniform(0.8, 0.95))
    parts = [_capsule(pts[i], pts[i + 1], float(profile[i : i + 2].mean()), skin) for i in range(n)]
    brown = hsv(0.08, 0.7, 0.3)
    parts.append(Part("sphere", (float(profile[-1]) * 1.1,), tuple(pts[-1]), rgba=brown))
    stem_end = pts[0] + (pts[0] - pts[1]) / np.linalg.norm(pts[0] - pts[1]) * 0.02
    parts.append(_capsule(pts[0], stem_end, thick * 0.3, hsv(0.2, 0.5, 0.45)))
    return Assembly(tuple(parts))


def cup(rng: np.random.Generator) -> Assembly:
    r, h = rng.uniform(0.035, 0.045), rng.uniform(0.08, 0.11)
    colour = hsv(rng.random(), rng.uniform(0.0, 0.8), rng.uniform(0.75, 0.98))
    inside = _shade(colour, 0.55)
    a = np.linspace(-np.pi / 2 + 0.3, np.pi / 2 - 0.3, 12)
    ha, hb = rng.uniform(0.025, 0.035), h * rng.uniform(0.28, 0.36)
    centres = np.stack([r * 0.9 + ha * np.cos(a), np.zeros_like(a), h * 0.52 + hb * np.sin(a)], 1)
    parts = [
        Part("cylinder", (r, h), (0.0, 0.0, h / 2), rgba=colour),
        Part("cylinder", (r * 0.88, 0.0012), (0.0, 0.0, h + 0.0006), rgba=inside),
        Part("mesh", (), rgba=colour, mesh=tube(centres, np.full(len(a), rng.uniform(0.004, 0.006)))),
    ]
    if rng.random() < 0.4:
        stripe = hsv(rng.random(), 0.8, 0.8)
        parts.append(
            Part("cylinder", (r * 1.04, h * 0.15), (0.0, 0.0, h * rng.uniform(0.3, 0.7)), rgba=stripe)
        )
    return Assembly(tuple(parts))


def handbag(rng: np.random.Generator) -> Assembly:
    hx, hy, hz = rng.uniform(0.12, 0.16), rng.uniform(0.04, 0.06), rng.uniform(0.08, 0.11)
    leather = [
        hsv(0.07, 0.7, 0.45),
        hsv(0.0, 0.0, 0.15),
        hsv(0.09, 0.5, 0.75),
        hsv(0.98, 0.75, 0.6),
        hsv(0.62, 0.6, 0.35),
        hsv(rng.random(), 0.5, 0.8),
    ]
    colour = leather[rng.integers(len(leather))]
    trim = _shade(colour, 0.7)
    a = np.linspace(0.15, np.pi - 0.15, 14)
    arch = rng.uniform(0.07, 0.12)
    centres = np.stack([hx * 0.55 * np.cos(a), np.zeros_like(a), 2 * hz + arch * np.sin(a)], 1)
    return Assembly((
        Part("cuboid", (hx, hy, hz), (0.0, 0.0, hz), rgba=colour),
        Part("cuboid", (hx * 0.98, 0.002, hz * 0.45), (0.0, -hy - 0.002, hz * 1.55), rgba=trim),
        Part("cuboid", (0.012, 0.002, 0.008), (0.0, -hy - 0.005, hz * 1.15), rgba=hsv(0.12, 0.5, 0.85)),
        Part("mesh", (), rgba=trim, mesh=tube(centres, np.full(len(a), rng.uniform(0.008, 0.012)))),
    ))  # fmt: skip


def sports_ball(rng: np.random.Generator) -> Assembly:
    style = BALL_STYLES[rng.integers(len(BALL_STYLES))]
    r = {"tennis": 0.033, "soccer": 0.11, "basketball": 0.12, "beach": 0.15, "volleyball": 0.105}
    radius = r[style] * rng.uniform(0.9, 1.1)
    mesh = ellipsoid((radius,) * 3, 20, 32)
    return Assembly(
        (Part("mesh", (), rgba=_WHITE, texture="ball", mesh=mesh),), {"ball": ball_texture(style, rng)}
    )


BUILDERS: dict[str, Callable[[np.random.Generator], Assembly]] = {
    "apple": apple, "bottle": bottle, "fork": fork, "spoon": spoon, "toothbrush": toothbrush,
    "banana": banana, "cup": cup, "handbag": handbag, "sports ball": sports_ball,
}  # fmt: skip
assert tuple(BUILDERS) == GENERIC_CATEGORIES


def build_object(category: str, rng: np.random.Generator) -> Assembly:
    """One random instance of ``category`` (one of the nine generic ones): its parts and textures."""
    if category not in BUILDERS:
        raise ValueError(f"unknown generic category {category!r}; valid ones: {list(BUILDERS)}")
    return BUILDERS[category](rng)
