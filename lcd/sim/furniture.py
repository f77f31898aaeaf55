"""Furniture from primitives, and the builder that collects a layout's parts.

Every piece adds its parts, its footprint (an obstacle for the route and for
floor objects) and, where objects may lie on it, its top surface.
"""

from __future__ import annotations

import math

import numpy as np

from lcd.shapes.parts import Part, yaw_quaternion
from lcd.sim.layout import Layout, Surface

RGBA = tuple[float, float, float, float]
WHITE: RGBA = (1.0, 1.0, 1.0, 1.0)


class SceneBuilder:
    """Collects parts, textures, obstacles and surfaces; ``layout()`` freezes them."""

    def __init__(self, kind: str, seed: int, rng: np.random.Generator) -> None:
        self.kind, self.seed, self.rng = kind, seed, rng
        self.parts: list[Part] = []
        self.textures: dict[str, tuple[str, int]] = {}
        self.obstacles: list[tuple[float, float, float, float]] = []
        self.surfaces: list[Surface] = []

    def texture(self, kind: str) -> str:
        """Register a new texture of ``kind``; returns its name."""
        name = f"{kind}_{len(self.textures):02d}"
        self.textures[name] = (kind, self.seed)
        return name

    def box(
        self,
        name: str,
        centre: tuple[float, float, float],
        half: tuple[float, float, float],
        yaw: float = 0.0,
        texture: str | None = None,
        rgba: RGBA = WHITE,
        tile: float | None = 1.0,
    ) -> None:
        self.parts.append(Part("box", half, centre, yaw_quaternion(yaw), rgba, texture, tile, name=name))

    def cylinder(
        self, name: str, centre: tuple[float, float, float], radius: float, length: float, rgba: RGBA
    ) -> None:
        self.parts.append(Part("cylinder", (radius, length), centre, rgba=rgba, name=name))

    def sphere(self, name: str, centre: tuple[float, float, float], radius: float, rgba: RGBA) -> None:
        self.parts.append(Part("sphere", (radius,), centre, rgba=rgba, name=name))

    def urdf(
        self, name: str, file: str, centre: tuple[float, float, float], scale: float, yaw: float = 0.0
    ) -> None:
        self.parts.append(Part("urdf", (scale,), centre, yaw_quaternion(yaw), urdf=file, name=name))

    def obstacle(self, cx: float, cy: float, hx: float, hy: float) -> None:
        self.obstacles.append((cx - hx, cy - hy, cx + hx, cy + hy))

    def surface(
        self, name: str, cx: float, cy: float, hx: float, hy: float, z: float, margin: float = 0.04
    ) -> None:
        """A top where objects may lie; ``margin`` (metres) keeps them off its edges."""
        if hx > margin and hy > margin:
            self.surfaces.append(Surface(name, (cx, cy), (hx - margin, hy - margin), z))

    def colour(self, lo: float = 0.1, hi: float = 0.9) -> RGBA:
        r, g, b = (float(v) for v in self.rng.uniform(lo, hi, 3))
        return (r, g, b, 1.0)

    def layout(self, size: tuple[float, float], height: float, subgoals: list[tuple[float, float]]) -> Layout:
        return Layout(
            kind=self.kind,
            seed=self.seed,
            size=size,
            wall_height=height,
            parts=tuple(self.parts),
            textures=dict(self.textures),
            surfaces=tuple(self.surfaces),
            obstacles=tuple(self.obstacles),
            subgoals=tuple((float(x), float(y)) for x, y in subgoals),
        )


def shell(
    b: SceneBuilder, length: float, width: float, height: float, floor_kind: str, floor_tile: float
) -> None:
    """Floor, ceiling, four walls with baseboards, and posters on the walls."""
    floor_tex, wall_tex = b.texture(floor_kind), b.texture("paint")
    b.box(
        "floor", (0, 0, -0.01), (length / 2 + 0.1, width / 2 + 0.1, 0.01), texture=floor_tex, tile=floor_tile
    )
    b.box(
        "ceiling", (0, 0, height + 0.01), (length / 2 + 0.1, width / 2 + 0.1, 0.01), rgba=(0.93, 0.93, 0.9, 1)
    )
    base = b.colour(0.1, 0.4)
    for sx in (-1, 1):
        b.box(
            "wall",
            (sx * (length / 2 + 0.05), 0, height / 2),
            (0.05, width / 2, height / 2),
            texture=wall_tex,
            tile=1.5,
        )
        b.box("baseboard", (sx * (length / 2 - 0.005), 0, 0.04), (0.006, width / 2, 0.04), rgba=base)
    for sy in (-1, 1):
        b.box(
            "wall",
            (0, sy * (width / 2 + 0.05), height / 2),
            (length / 2, 0.05, height / 2),
            texture=wall_tex,
            tile=1.5,
        )
        b.box("baseboard", (0, sy * (width / 2 - 0.005), 0.04), (length / 2, 0.006, 0.04), rgba=base)
    for _ in range(int(b.rng.integers(2, 6))):
        poster_on_wall(b, length, width)


def poster_on_wall(b: SceneBuilder, length: float, width: float) -> None:
    w, h = b.rng.uniform(0.4, 1.0), b.rng.uniform(0.4, 0.9)
    z = b.rng.uniform(1.0, 1.7)
    tex = b.texture("poster")
    if b.rng.random() < 0.5:
        sy = float(b.rng.choice([-1, 1]))
        x = b.rng.uniform(-length / 2 + w, length / 2 - w)
        b.box("poster", (x, sy * (width / 2 - 0.006), z), (w / 2, 0.004, h / 2), texture=tex, tile=None)
    else:
        sx = float(b.rng.choice([-1, 1]))
        y = b.rng.uniform(-width / 2 + w, width / 2 - w)
        b.box("poster", (sx * (length / 2 - 0.006), y, z), (0.004, w / 2, h / 2), texture=tex, tile=None)


def table(
    b: SceneBuilder,
    name: str,
    cx: float,
    cy: float,
    length: float,
    width: float,
    height: float,
    top_texture: str | None = None,
    surface: bool = True,
) -> None:
    """A table with its long side along x."""
    top_t, leg = 0.03, 0.025
    tex = top_texture or b.texture("wood")
    b.box(name, (cx, cy, height - top_t / 2), (length / 2, width / 2, top_t / 2), texture=tex, tile=0.8)
    leg_rgba = b.colour(0.05, 0.5)
    for sx in (-1, 1):
        for sy in (-1, 1):
            b.box(
                name,
                (cx + sx * (length / 2 - 0.06), cy + sy * (width / 2 - 0.06), (height - top_t) / 2),
                (leg, leg, (height - top_t) / 2),
                rgba=leg_rgba,
            )
    b.obstacle(cx, cy, length / 2, width / 2)
    if surface:
        b.surface(name, cx, cy, length / 2, width / 2, height)


def chair(b: SceneBuilder, cx: float, cy: float, yaw: float, rgba: RGBA) -> None:
    """A chair facing direction ``yaw`` (radians)."""
    s, seat_h = 0.23, 0.45
    b.box("chair", (cx, cy, seat_h), (s, s, 0.03), yaw=yaw, rgba=rgba)
    bx, by = cx - math.cos(yaw) * (s - 0.03), cy - math.sin(yaw) * (s - 0.03)
    b.box("chair", (bx, by, seat_h + 0.25), (0.025, s, 0.22), yaw=yaw, rgba=rgba)
    b.cylinder("chair", (cx, cy, seat_h / 2), 0.025, seat_h, (0.2, 0.2, 0.22, 1))
    b.obstacle(cx, cy, s + 0.02, s + 0.02)


def shelf_unit(
    b: SceneBuilder,
    cx: float,
    cy: float,
    length: float,
    depth: float,
    height: float,
    levels: int,
    double_sided: bool,
) -> None:
    """A shop shelf along x, stocked with product facings on every level."""
    frame = b.colour(0.5, 0.95)
    b.box("shelf", (cx, cy, height / 2), (length / 2, 0.01, height / 2), rgba=frame)  # back panel
    for sx in (-1, 1):
        b.box("shelf", (cx + sx * length / 2, cy, height / 2), (0.015, depth / 2, height / 2), rgba=frame)
    sides = (-1, 1) if double_sided else (1,)
    for i in range(levels):
        z = 0.08 + i * (height - 0.1) / levels
        b.box("shelf", (cx, cy, z), (length / 2, depth / 2, 0.01), rgba=frame)
        for sy in sides:
            product_h = (height - 0.1) / levels * 0.7
            y = cy + sy * depth / 4
            b.box(
                "products",
                (cx, y, z + 0.01 + product_h / 2),
                (length / 2 - 0.02, depth / 4 - 0.02, product_h / 2),
                texture=b.texture("products"),
                tile=0.5,
            )
    b.obstacle(cx, cy, length / 2 + 0.02, depth / 2)


def sofa(b: SceneBuilder, cx: float, cy: float, length: float, depth: float, back_dir: int) -> None:
    """A sofa along x; its back towards ``back_dir`` (+1: +y) ."""
    tex = b.texture("fabric")
    b.box("sofa", (cx, cy, 0.2), (length / 2, depth / 2, 0.2), texture=tex, tile=0.5)
    b.box(
        "sofa", (cx, cy + back_dir * (depth / 2 - 0.1), 0.6), (length / 2, 0.1, 0.25), texture=tex, tile=0.5
    )
    for sx in (-1, 1):
        b.box("sofa", (cx + sx * (length / 2 - 0.1), cy, 0.5), (0.1, depth / 2, 0.12), texture=tex, tile=0.5)
    b.obstacle(cx, cy, length / 2, depth / 2)
    seat_cy = cy - back_dir * 0.1
    b.surface("sofa", cx, seat_cy, length / 2 - 0.2, depth / 2 - 0.2, 0.4)


def plant(b: SceneBuilder, cx: float, cy: float) -> None:
    pot_r = b.rng.uniform(0.12, 0.2)
    b.cylinder("plant", (cx, cy, 0.18), pot_r, 0.36, b.colour(0.2, 0.7))
    green = (0.1 + 0.1 * b.rng.random(), 0.35 + 0.2 * b.rng.random(), 0.1, 1.0)
    b.sphere("plant", (cx, cy, 0.36 + pot_r * 1.6), pot_r * 1.7, green)
    b.obstacle(cx, cy, pot_r * 1.7, pot_r * 1.7)


def cabinet(
    b: SceneBuilder, name: str, cx: float, cy: float, hx: float, hy: float, height: float, kind: str
) -> None:
    """A closed box of furniture (counter, stand, fridge ...) with a usable top."""
    b.box(name, (cx, cy, height / 2), (hx, hy, height / 2), texture=b.texture(kind), tile=0.6)
    b.obstacle(cx, cy, hx, hy)
    if height < 1.3:
        b.surface(name, cx, cy, hx, hy, height)
