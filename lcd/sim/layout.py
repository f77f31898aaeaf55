"""What a workspace is made of, as plain data: parts, surfaces, obstacles, route.

A layout is a pure function of (kind, seed); ``lcd.sim.world`` turns its parts
(:class:`lcd.shapes.parts.Part`) into pybullet bodies. Keeping it as data makes
it testable without rendering.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lcd.shapes.parts import Part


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
    """name -> (texture kind, seed) for ``lcd.shapes.textures.make_texture``."""
    surfaces: tuple[Surface, ...] = ()  # furniture tops; the floor is implicit
    obstacles: tuple[tuple[float, float, float, float], ...] = ()
    """Furniture footprints (xmin, ymin, xmax, ymax), metres: no floor object and no path inside."""
    subgoals: tuple[tuple[float, float], ...] = ()  # metres, the route's point goals in order
