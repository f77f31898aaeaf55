"""What a workspace is made of, as plain data: parts, surfaces, obstacles, route.

A layout is a pure function of (kind, seed); ``lcd.sim.world`` turns it into
pybullet bodies. Keeping it as data makes it testable without rendering.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Part:
    """One rigid visual shape of the scene.

    ``shape`` is "box" (``size`` = half extents, metres), "prism" (a
    hexagonal prism along x, ``size`` = (radius, length)), "cylinder" or
    "capsule" (``size`` = (radius, length), along z), "sphere" (``size`` =
    (radius,)), "mesh" (``mesh`` given, ``size`` unused) or "urdf" (``urdf`` = a pybullet_data file, ``size`` = (global scale,)).
    """

    shape: str
    size: tuple[float, ...]
    position: Vec3  # metres
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)  # quaternion (x, y, z, w)
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texture: str | None = None  # key into Layout.textures
    tile: float | None = 1.0  # metres per texture repeat (boxes); None = stretch once per face
    urdf: str | None = None
    name: str = ""
    mesh: tuple | None = None  # (vertices, indices, normals, uvs) for shape "mesh", in the part's frame


@dataclass(frozen=True)
class Surface:
    """An axis-aligned rectangle where small objects may lie (floor or furniture top)."""

    name: str
    centre: tuple[float, float]  # metres
    half: tuple[float, float]  # metres, half extents along x and y
    z: float  # metres, height of the surface

    @property
    def area(self) -> float:
        return 4.0 * self.half[0] * self.half[1]


@dataclass(frozen=True)
class Layout:
    """A procedurally generated workspace."""

    kind: str
    seed: int
    size: tuple[float, float]  # metres, room extent along x and y (room centred at the origin)
    wall_height: float  # metres
    parts: tuple[Part, ...]
    textures: dict[str, tuple[str, int]] = field(default_factory=dict)
    """name -> (texture kind, seed) for ``lcd.sim.textures.make_texture``."""
    surfaces: tuple[Surface, ...] = ()  # furniture tops; the floor is implicit
    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    """Furniture footprints (xmin, ymin, xmax, ymax), metres: no floor object and no path inside."""
    subgoals: tuple[tuple[float, float], ...] = ()  # metres, the route's point goals in order
