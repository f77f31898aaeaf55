"""Parts: the rigid visual shapes objects and rooms are made of, described without pybullet.

A :class:`Part` is one shape placed in its parent's frame (metres, z up);
:mod:`lcd.shapes.bodies` turns it into a pybullet body or link. An
:class:`Assembly` is an object's parts with the textures they name. The
quaternion and colour helpers the object catalogues build parts with are here
too. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import colorsys
import math
from dataclasses import dataclass, field

import numpy as np

from lcd.shapes.meshes import Mesh

__all__ = [
    "SHAPES",
    "Assembly",
    "Part",
    "Quat",
    "Vec3",
    "bounding_sphere",
    "hsv",
    "quat_axis_angle",
    "quat_mul",
    "rotate",
    "yaw_quaternion",
]

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

SHAPES = ("box", "prism", "mesh", "cuboid", "cylinder", "capsule", "sphere", "urdf")
_RADIUS_FIRST = ("prism", "cylinder", "capsule", "sphere")


@dataclass(frozen=True)
class Part:
    """One rigid visual shape.

    ``shape`` and what ``size`` holds (metres):

    - "box": a triangle-mesh box (:func:`~lcd.shapes.meshes.box_mesh`), ``size`` =
      half extents; its texture repeats every ``tile`` metres (None: once per face);
    - "prism": a hexagonal prism along x (:func:`~lcd.shapes.meshes.prism_mesh`),
      ``size`` = (radius, length);
    - "mesh": the triangles of ``mesh``, ``size`` unused;
    - "cuboid": pybullet's own box primitive (GEOM_BOX), ``size`` = half extents;
    - "cylinder", "capsule": pybullet primitives along z, ``size`` = (radius, length)
      (a capsule's length excludes its caps);
    - "sphere": ``size`` = (radius,);
    - "urdf": ``urdf`` = a pybullet_data file, ``size`` = (global scale,).
    """

    shape: str
    size: tuple[float, ...]
    position: Vec3 = (0.0, 0.0, 0.0)  # metres, in the parent's frame
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)  # quaternion (x, y, z, w)
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texture: str | None = None  # the name of a texture registered with the body's textures
    tile: float | None = 1.0  # metres per texture repeat ("box"); None = stretch once per face
    urdf: str | None = None
    name: str = ""
    mesh: Mesh | None = None  # the triangles of shape "mesh", in the part's frame

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"part {self.name!r}: shape must be one of {SHAPES}, got {self.shape!r}")
        if self.shape == "mesh" and self.mesh is None:
            raise ValueError(f"part {self.name!r}: shape 'mesh' needs a mesh")
        if self.shape in _RADIUS_FIRST and self.size[0] <= 0:
            raise ValueError(f"part {self.name!r}: a {self.shape!r} needs radius > 0, got {self.size}")
        if self.shape in ("box", "cuboid") and min(self.size) <= 0:
            raise ValueError(
                f"part {self.name!r}: a {self.shape!r} needs positive half extents, got {self.size}"
            )

    def extent(self) -> float:
        """Radius of a sphere about ``position`` that holds the part (metres)."""
        if self.shape == "sphere":
            return self.size[0]
        if self.shape in ("box", "cuboid"):
            return float(np.linalg.norm(self.size))
        if self.shape in ("cylinder", "prism"):
            return float(np.hypot(self.size[0], self.size[1] / 2))
        if self.shape == "capsule":
            return self.size[1] / 2 + self.size[0]
        if self.shape == "urdf":
            raise ValueError(f"part {self.name!r}: the extent of a urdf part is not known")
        assert self.mesh is not None
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())


@dataclass(frozen=True)
class Assembly:
    """An object as parts in its own frame, and the textures (name -> (h, w, 3) uint8 RGB) they name."""

    parts: tuple[Part, ...]
    textures: dict[str, np.ndarray] = field(default_factory=dict)


def bounding_sphere(parts: tuple[Part, ...] | list[Part]) -> tuple[np.ndarray, float]:
    """Centre and radius (metres) of a sphere holding all parts (box of the part spheres)."""
    centres = np.array([p.position for p in parts], np.float64)
    radii = np.array([p.extent() for p in parts])
    lo, hi = (centres - radii[:, None]).min(0), (centres + radii[:, None]).max(0)
    centre = (lo + hi) / 2
    return centre, float((np.linalg.norm(centres - centre, axis=1) + radii).max())


def yaw_quaternion(yaw: float) -> Quat:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def quat_axis_angle(axis: tuple[float, float, float], angle: float) -> Quat:
    """Unit quaternion (x, y, z, w) of a rotation by ``angle`` radians about ``axis``."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    s = np.sin(angle / 2)
    return (a[0] * s, a[1] * s, a[2] * s, float(np.cos(angle / 2)))


def quat_mul(q: tuple[float, ...], r: tuple[float, ...]) -> Quat:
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
