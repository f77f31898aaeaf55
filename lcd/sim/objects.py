"""The small objects that appear between drives, in the paper's two groups.

Sizes are real-world (metres). Group 1: smartphone, cable, notepad, pen.
Group 2: handkerchief, wallet, IC card (ISO/IEC 7810 ID-1: 85.60 x 53.98 x 0.76 mm).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from lcd.shapes.meshes import atlas_mesh, repeat_box
from lcd.shapes.parts import Part, yaw_quaternion

GROUPS: dict[int, tuple[str, ...]] = {
    1: ("smartphone", "cable", "notepad", "pen"),
    2: ("handkerchief", "wallet", "ic_card"),
}
CATEGORY_GROUP = {c: g for g, cats in GROUPS.items() for c in cats}
LIFT = 0.001  # metres above the surface, against z-fighting
LINED_PAGE = "print/lined"  # texture name of a lined notepad page (no random draws in it)


@dataclass(frozen=True)
class ObjectModel:
    """A small object ready to build: its parts (one instance) and the textures they use."""

    category: str
    group: int
    size: tuple[float, float, float]  # metres (length, width, height) of its bounding box
    parts: tuple[Part, ...]
    textures: dict[str, np.ndarray] = field(default_factory=dict)


def _rgba(rng: np.random.Generator, lo: float = 0.05, hi: float = 0.95) -> tuple[float, float, float, float]:
    r, g, b = (float(v) for v in rng.uniform(lo, hi, 3))
    return (r, g, b, 1.0)


def _local(x: float, y: float, yaw: float, dx: float, dy: float) -> tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * dx - s * dy, y + s * dx + c * dy)


def _print_texture(rng: np.random.Generator, kind: str, size: int = 64) -> np.ndarray:
    a, b = rng.integers(0, 256, (2, 3), dtype=np.int64)
    if kind == "lined":
        return _lined(size).copy()
    if kind == "checked":
        cell = max(2, size // int(rng.integers(4, 10)))
        return np.array([b, a], np.uint8).take(_checker(size, cell), axis=0)  # a on the even squares
    img = np.empty((size, size, 3), np.uint8)
    if kind == "card":
        img[:] = a
        img[size // 3 : size // 3 + size // 6] = b
        img[size // 2 : size // 2 + size // 5, size // 8 : size // 8 + size // 5] = (200, 170, 60)  # chip
    elif kind == "screen":
        img[:] = np.clip(_ramp(size) + rng.integers(0, 40, 3), 0, 255).astype(np.uint8)
    else:
        raise ValueError(f"unknown print {kind!r}")
    return img


# The parts of the prints that do not depend on the random draws, made once.
@functools.cache
def _lined(size: int) -> np.ndarray:
    img = np.empty((size, size, 3), np.uint8)
    img[:] = (240, 238, 228)
    img[:: max(3, size // 12)] = (120, 140, 200)
    return img


@functools.cache
def _checker(size: int, cell: int) -> np.ndarray:
    idx = np.arange(size) // cell
    return ((idx[:, None] + idx[None, :]) % 2 == 0).astype(np.intp)


@functools.cache
def _ramp(size: int) -> np.ndarray:
    return np.linspace(10, 60, size, dtype=np.float32)[:, None, None]


def _flat_box(
    name: str,
    x: float,
    y: float,
    z: float,
    yaw: float,
    half: tuple[float, float, float],
    rgba: tuple[float, float, float, float],
    texture: str | None = None,
) -> Part:
    return Part("box", half, (x, y, z + half[2] + LIFT), yaw_quaternion(yaw), rgba, texture, None, name=name)


def _atlas(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Two textures side by side: parts map their coordinates into one half each.

    The renderer reads the nearest texel, column ``int(frac(u) * width)``: a
    half whose columns are all alike reads the same one column wide as 64
    wide (the halves still split at u = 0.5), and costs a 64th to load.
    """
    return np.ascontiguousarray(np.concatenate([left, right], axis=1))


def _solid(rgba: tuple[float, float, float, float], height: int = 1) -> np.ndarray:
    """A one-colour texture, one texel wide."""
    return np.full((height, 1, 3), [round(255 * c) for c in rgba[:3]], np.uint8)


def _smartphone(rng, name, x, y, z, yaw) -> ObjectModel:
    length, width, thick = rng.uniform(0.140, 0.165), rng.uniform(0.068, 0.078), 0.008
    case_rgba = _rgba(rng, 0.02, 0.8)
    case_half = (length / 2, width / 2, thick / 2)
    if rng.random() >= 0.7:  # face down: only the case shows
        case = _flat_box(name, x, y, z, yaw, case_half, case_rgba)
        return ObjectModel("smartphone", 1, (length, width, thick + 0.001), (case,))
    # face up: case and screen as one mesh over a two-part texture (one body)
    screen_tex = _print_texture(rng, "screen")  # rows of one colour each
    atlas = _atlas(_solid(case_rgba, len(screen_tex)), screen_tex[:, :1])
    screen_half = (length / 2 - 0.004, width / 2 - 0.003, 0.0005)
    mesh = atlas_mesh(
        [
            ("box", case_half, (0.0, 0.0, 0.0), (0.05, 0.05, 0.45, 0.95)),
            ("box", screen_half, (0.0, 0.0, thick / 2 + 0.0005), (0.52, 0.02, 0.98, 0.98)),
        ]
    )
    part = Part(
        "mesh",
        (),
        (x, y, z + thick / 2 + LIFT),
        yaw_quaternion(yaw),
        texture=f"{name}/atlas",
        name=name,
        mesh=mesh,
    )
    return ObjectModel("smartphone", 1, (length, width, thick + 0.001), (part,), {f"{name}/atlas": atlas})


def _cable(rng, name, x, y, z, yaw) -> ObjectModel:
    radius = rng.uniform(0.002, 0.003)
    n_seg = int(rng.integers(12, 20))
    seg = rng.uniform(0.5, 0.9) / n_seg
    colour = (0.95, 0.95, 0.93, 1.0) if rng.random() < 0.5 else (0.05, 0.05, 0.05, 1.0)
    heading, px, py = yaw, 0.0, 0.0
    pts = []
    for turn in rng.normal(0.0, 0.45, n_seg).tolist():  # the draws of n_seg scalar calls, in one
        heading += turn
        nx, ny = px + seg * math.cos(heading), py + seg * math.sin(heading)
        pts.append(((px + nx) / 2, (py + ny) / 2, heading))
        px, py = nx, ny
    centres = np.array([(mx, my, 0.0) for mx, my, _ in pts])
    centres[:, :2] -= centres[:, :2].mean(axis=0)
    mesh = repeat_box((seg / 2 + radius, radius, radius), centres, np.array([h for _, _, h in pts]))
    parts = [Part("mesh", (), (x, y, z + radius + LIFT), rgba=colour, name=name, mesh=mesh)]
    xs = [p[0] for p in pts]
    ys = [p[1] for p in pts]
    return ObjectModel(
        "cable", 1, (max(xs) - min(xs) + seg, max(ys) - min(ys) + seg, 2 * radius), tuple(parts)
    )


def _notepad(rng, name, x, y, z, yaw) -> ObjectModel:
    length, width = (0.148, 0.105) if rng.random() < 0.6 else (0.210, 0.148)  # A6 or A5
    thick = rng.uniform(0.004, 0.012)
    if rng.random() < 0.5:
        tex = {LINED_PAGE: _print_texture(rng, "lined")}  # the same for every notepad: loaded once
        part = _flat_box(name, x, y, z, yaw, (length / 2, width / 2, thick / 2), (1, 1, 1, 1), LINED_PAGE)
    else:
        tex = {}
        part = _flat_box(name, x, y, z, yaw, (length / 2, width / 2, thick / 2), _rgba(rng))
    return ObjectModel("notepad", 1, (length, width, thick), (part,), tex)


def _pen(rng, name, x, y, z, yaw) -> ObjectModel:
    length, radius = rng.uniform(0.13, 0.15), rng.uniform(0.004, 0.0055)
    body_rgba, cap_rgba = _rgba(rng), _rgba(rng)
    atlas = _atlas(_solid(body_rgba), _solid(cap_rgba))
    mesh = atlas_mesh(
        [
            ("prism", (length * 0.8, radius, radius), (-length * 0.1, 0.0, 0.0), (0.2, 0.4, 0.3, 0.6)),
            (
                "prism",
                (length * 0.2, radius * 1.1, radius * 1.1),
                (length * 0.4, 0.0, radius * 0.1),
                (0.7, 0.4, 0.8, 0.6),
            ),
        ]
    )
    part = Part(
        "mesh",
        (),
        (x, y, z + radius + LIFT),
        yaw_quaternion(yaw),
        texture=f"{name}/atlas",
        name=name,
        mesh=mesh,
    )
    return ObjectModel("pen", 1, (length, 2 * radius, 2 * radius), (part,), {f"{name}/atlas": atlas})


def _handkerchief(rng, name, x, y, z, yaw) -> ObjectModel:
    side = rng.uniform(0.20, 0.28) if rng.random() < 0.4 else rng.uniform(0.10, 0.14)  # spread or folded
    thick = rng.uniform(0.002, 0.005)
    tex = {f"{name}/cloth": _print_texture(rng, "checked")}
    part = _flat_box(name, x, y, z, yaw, (side / 2, side / 2, thick / 2), (1, 1, 1, 1), f"{name}/cloth")
    return ObjectModel("handkerchief", 2, (side, side, thick), (part,), tex)


def _wallet(rng, name, x, y, z, yaw) -> ObjectModel:
    length, width = (0.110, 0.090) if rng.random() < 0.6 else (0.190, 0.095)  # bifold or long
    thick = rng.uniform(0.012, 0.025)
    leather = [(0.35, 0.2, 0.1, 1.0), (0.05, 0.05, 0.05, 1.0), (0.6, 0.4, 0.25, 1.0), (0.5, 0.05, 0.08, 1.0)]
    colour = leather[int(rng.integers(len(leather)))]
    part = _flat_box(name, x, y, z, yaw, (length / 2, width / 2, thick / 2), colour)
    return ObjectModel("wallet", 2, (length, width, thick), (part,))


def _ic_card(rng, name, x, y, z, yaw) -> ObjectModel:
    tex = {f"{name}/print": _print_texture(rng, "card")}
    part = _flat_box(
        name, x, y, z, yaw, (0.0856 / 2, 0.05398 / 2, 0.00076 / 2), (1, 1, 1, 1), f"{name}/print"
    )
    return ObjectModel("ic_card", 2, (0.0856, 0.05398, 0.00076), (part,), tex)


Builder = Callable[[np.random.Generator, str, float, float, float, float], ObjectModel]
BUILDERS: dict[str, Builder] = {
    "smartphone": _smartphone,
    "cable": _cable,
    "notepad": _notepad,
    "pen": _pen,
    "handkerchief": _handkerchief,
    "wallet": _wallet,
    "ic_card": _ic_card,
}
# Radius (metres) of the footprint each category needs free around its centre.
FOOTPRINT_RADIUS = {
    "smartphone": 0.09,
    "cable": 0.25,
    "notepad": 0.13,
    "pen": 0.08,
    "handkerchief": 0.16,
    "wallet": 0.11,
    "ic_card": 0.05,
}


def build_object(
    category: str, rng: np.random.Generator, name: str, position: tuple[float, float, float], yaw: float
) -> ObjectModel:
    """An instance of ``category`` lying on the surface at ``position`` (x, y, surface z), turned by ``yaw``."""
    if category not in BUILDERS:
        raise ValueError(f"unknown object category {category!r}; valid: {', '.join(BUILDERS)}")
    x, y, z = position
    return BUILDERS[category](rng, name, x, y, z, yaw)
