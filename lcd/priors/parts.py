"""Primitive parts of a procedural object, described without pybullet (pure, testable).

An object is a list of :class:`Part` in its own frame (metres, z up). The
renderer turns each part into one pybullet body.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from lcd.priors.meshes import Mesh

__all__ = ["KINDS", "Part", "bounding_sphere", "hsv", "quat_axis_angle", "quat_mul", "rotate"]

KINDS = ("sphere", "box", "cylinder", "capsule", "mesh")


@dataclass(frozen=True)
class Part:
    """One primitive of an object.

    Attributes:
        kind: one of ``KINDS``. Cylinders and capsules run along their local z axis.
        rgba: colour, 4 floats in [0, 1].
        position: (3,) centre in the object frame (metres).
        orientation: (4,) unit quaternion (x, y, z, w).
        radius: sphere, cylinder and capsule radius (metres).
        length: cylinder and capsule length along z (metres; a capsule's excludes its caps).
        half_extents: box half sizes (metres).
        mesh: the triangles of a "mesh" part.
        texture: optional (h, w, 3) uint8 image wrapped on the part by its UVs.
    """

    kind: str
    rgba: tuple[float, float, float, float]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    radius: float = 0.0
    length: float = 0.0
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    mesh: Mesh | None = None
    texture: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Part.kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "mesh" and self.mesh is None:
            raise ValueError("a 'mesh' part needs a mesh")
        if self.kind in ("sphere", "cylinder", "capsule") and self.radius <= 0:
            raise ValueError(f"a {self.kind!r} part needs radius > 0, got {self.radius}")
        if self.kind == "box" and min(self.half_extents) <= 0:
            raise ValueError(f"a box part needs positive half_extents, got {self.half_extents}")

    def extent(self) -> float:
        """Radius of a sphere about ``position`` that holds the part (metres)."""
        if self.kind == "sphere":
            return self.radius
        if self.kind == "box":
            return float(np.linalg.norm(self.half_extents))
        if self.kind == "cylinder":
            return float(np.hypot(self.radius, self.length / 2))
        if self.kind == "capsule":
            return self.length / 2 + self.radius
        assert self.mesh is not None
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())


def bounding_sphere(parts: list[Part]) -> tuple[np.ndarray, float]:
    """Centre and radius (metres) of a sphere holding all parts (box of the part spheres)."""
    centres = np.array([p.position for p in parts], np.float64)
    radii = np.array([p.extent() for p in parts])
    lo, hi = (centres - radii[:, None]).min(0), (centres + radii[:, None]).max(0)
    centre = (lo + hi) / 2
    return centre, float((np.linalg.norm(centres - centre, axis=1) + radii).max())


def quat_axis_angle(axis: tuple[float, float, float], angle: float) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) of a rotation by ``angle`` radians about ``axis``."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    s = np.sin(angle / 2)
    return (a[0] * s, a[1] * s, a[2] * s, float(np.cos(angle / 2)))


def quat_mul(q: tuple[float, ...], r: tuple[float, ...]) -> tuple[float, float, float, float]:
    """Hamilton product ``q * r`` (apply ``r`` first), quaternions as (x, y, z, w)."""
    x1, y1, z1, w1 = q
    x2, y2, z2, w2 = r
    return (
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )


def rotate(q: tuple[float, ...], v: np.ndarray) -> np.ndarray:
    """Vector ``v`` (3,) rotated by the unit quaternion ``q``."""
    u, w = np.asarray(q[:3]), q[3]
    v = np.asarray(v, np.float64)
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def hsv(h: float, s: float, v: float, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """An RGBA colour from hue (wraps), saturation and value in [0, 1]."""
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, min(max(s, 0.0), 1.0), min(max(v, 0.0), 1.0))
    return (r, g, b, alpha)
