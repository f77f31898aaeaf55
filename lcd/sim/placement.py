"""Where the small objects of a round lie: on the floor or on low furniture tops,
in view of the route, off the robot's path, not on top of each other."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from lcd.data.types import CameraIntrinsics
from lcd.sim.camera import camera_pose
from lcd.sim.config import SimConfig
from lcd.sim.layout import Layout, Surface
from lcd.sim.objects import FOOTPRINT_RADIUS, GROUPS
from lcd.sim.route import Waypoint

PATH_CLEARANCE = 0.30  # metres: half the robot's width plus a margin; no object this close to the path
WALL_MARGIN = 0.12  # metres
MAX_TRIES = 4000


@dataclass(frozen=True)
class Placement:
    category: str
    group: int
    position: tuple[float, float, float]  # x, y, surface z (metres)
    yaw: float  # radians
    surface: str


def round_categories(groups: tuple[int, ...], n: int, rng: np.random.Generator) -> list[tuple[str, int]]:
    """``n`` (category, group) pairs covering every category of ``groups`` as evenly as possible."""
    pool = [(c, g) for g in groups for c in GROUPS[g]]
    if not pool:
        raise ValueError(f"no object categories for groups {groups}; valid groups: {sorted(GROUPS)}")
    out: list[tuple[str, int]] = []
    while len(out) < n:
        out += [pool[i] for i in rng.permutation(len(pool))]
    return out[:n]


class _Path:
    """The route's polyline, with what distance queries need computed once."""

    def __init__(self, subgoals: np.ndarray) -> None:
        a = subgoals[:-1]
        ab = subgoals[1:] - a
        norm2 = np.maximum((ab * ab).sum(1), 1e-12)
        self._segments = [tuple(float(v) for v in row) for row in np.column_stack([a, ab, norm2])]

    def distance(self, x: float, y: float) -> float:
        """Metres from (x, y) to the nearest point of the polyline."""
        dx, dy = [], []
        for ax, ay, abx, aby, norm2 in self._segments:  # a handful: plain floats, the arithmetic of numpy's
            t = ((x - ax) * abx + (y - ay) * aby) / norm2
            t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
            dx.append(ax + t * abx - x)
            dy.append(ay + t * aby - y)
        return min(np.hypot(dx, dy).tolist())  # numpy's hypot: math.hypot rounds differently


class Visibility:
    """Is a point in view of some nominal route frame, at a usable distance?"""

    def __init__(self, route: list[Waypoint], cfg: SimConfig, k: CameraIntrinsics) -> None:
        world_to_cam = np.linalg.inv(np.stack([camera_pose(x, y, yaw, cfg) for x, y, yaw in route]))
        # the N rotations stacked as one (3N, 3) matrix: one matrix-vector product per query
        self._rot = np.ascontiguousarray(world_to_cam[:, :3, :3]).reshape(-1, 3)
        self._trans = world_to_cam[:, :3, 3]  # (N, 3)
        self.cfg, self.k = cfg, k
        self._focal, self._centre = np.array([k.fx, k.fy]), np.array([k.cx, k.cy])
        mu, mv = 0.05 * k.width, 0.05 * k.height  # pixels: the point must be this far inside the image
        self._window = (np.array([mu, mv]), np.array([k.width - mu, k.height - mv]))

    def __call__(self, point: tuple[float, float, float]) -> bool:
        cam = (self._rot @ np.asarray(point, dtype=np.float64)).reshape(-1, 3) + self._trans  # (N, 3)
        z = cam[:, 2]
        near = cam[(z >= self.cfg.object_min_distance) & (z <= self.cfg.object_max_distance)]
        if not len(near):
            return False
        uv = near[:, :2] * self._focal / near[:, 2:] + self._centre  # pixels (u, v)
        inside = (uv >= self._window[0]) & (uv <= self._window[1])  # (M, 2): u and v in the window
        return bool((inside[:, 0] & inside[:, 1]).any())


def place_objects(
    layout: Layout, visible: Visibility, cfg: SimConfig, groups: tuple[int, ...], rng: np.random.Generator
) -> list[Placement]:
    """Placements of ``cfg.objects_per_round`` objects of ``groups`` for one round.

    Furniture tops above the camera (``cfg.camera_height`` + 5 cm) are not
    used: the robot's camera could not see an object lying there.
    Raises RuntimeError when the workspace has no room left for an object.
    """
    return Placer(layout, visible, cfg).place(groups, rng)


class Placer:
    """``place_objects`` for one workspace, with what does not change between rounds worked out once."""

    def __init__(self, layout: Layout, visible: Visibility, cfg: SimConfig) -> None:
        self.layout, self.visible, self.cfg = layout, visible, cfg
        self._tops = [s for s in layout.surfaces if s.z <= cfg.camera_height + 0.05 and s.z > 0.05]
        self._low = [(_box(s), s) for s in layout.surfaces if s.z <= 0.05]  # rugs: part of the floor
        self._top_cdf = _cdf(_area_weights(self._tops)) if self._tops else None
        self._path = _Path(np.asarray(layout.subgoals, dtype=np.float64))
        # obstacle footprints grown by each category's radius
        self._grown = {
            r: [(o[0] - r, o[1] - r, o[2] + r, o[3] + r) for o in layout.obstacles]
            for r in set(FOOTPRINT_RADIUS.values())
        }

    def place(self, groups: tuple[int, ...], rng: np.random.Generator) -> list[Placement]:
        """The placements of one round (see ``place_objects``)."""
        categories = round_categories(groups, self.cfg.objects_per_round, rng)
        draws = _Draws(rng)
        try:
            return self._place(categories, draws)
        finally:
            draws.close()

    def _place(self, categories: list[tuple[str, int]], rng: _Draws) -> list[Placement]:
        layout, cfg, tops, path, visible = self.layout, self.cfg, self._tops, self._path, self.visible
        placed: list[Placement] = []
        hx, hy = layout.size[0] / 2 - WALL_MARGIN, layout.size[1] / 2 - WALL_MARGIN
        for category, group in categories:
            radius = FOOTPRINT_RADIUS[category]
            clearance = PATH_CLEARANCE + radius
            grown = self._grown[radius]
            for _ in range(MAX_TRIES):
                on_floor = not tops or rng.random() < cfg.floor_object_fraction
                if on_floor:
                    x, y, z, name = rng.uniform(-hx, hx), rng.uniform(-hy, hy), 0.0, "floor"
                    if any(g[0] <= x <= g[2] and g[1] <= y <= g[3] for g in grown):
                        continue
                    if path.distance(x, y) < clearance:
                        continue
                    for box, s in self._low:
                        if box[0] <= x <= box[2] and box[1] <= y <= box[3]:
                            z, name = s.z, s.name
                else:
                    s = tops[rng.choice(self._top_cdf)]  # type: ignore[arg-type]  # _top_cdf is None only when tops is empty
                    x = rng.uniform(s.centre[0] - s.half[0], s.centre[0] + s.half[0])
                    y = rng.uniform(s.centre[1] - s.half[1], s.centre[1] + s.half[1])
                    z, name = s.z, s.name
                if any(
                    math.hypot(x - p.position[0], y - p.position[1]) < radius + FOOTPRINT_RADIUS[p.category]
                    for p in placed
                ):
                    continue
                if not visible((x, y, z + 0.01)):
                    continue
                yaw = float(rng.uniform(0, 2 * math.pi))
                placed.append(Placement(category, group, (float(x), float(y), float(z)), yaw, name))
                break
            else:
                raise RuntimeError(
                    f"could not place a {category} in {layout.kind} (seed {layout.seed}) after {MAX_TRIES} "
                    f"tries: lower objects_per_round ({cfg.objects_per_round}) or widen the distance range"
                )
        return placed


class _Draws:
    """``rng.random()``, ``rng.uniform(lo, hi)`` and ``rng.choice(n, p=p)`` of a numpy Generator, read ahead.

    Each of those draws one double: ``uniform`` is ``lo + (hi - lo) * d`` and
    ``choice`` is ``searchsorted(cdf(p), d, side="right")``. For PCG64 the doubles
    come in blocks (one call instead of one per draw) and ``close()`` puts
    ``rng`` where the calls one by one would have left it (other bit
    generators are called one by one).
    """

    BLOCK = 64

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._ahead = type(rng.bit_generator) in (np.random.PCG64, np.random.PCG64DXSM)
        self._start = rng.bit_generator.state if self._ahead else None
        self._block: list[float] = []
        self._next = 0
        self._used = 0

    def random(self) -> float:
        if not self._ahead:
            return self._rng.random()
        if self._next == len(self._block):
            self._block, self._next = self._rng.random(self.BLOCK).tolist(), 0
        d = self._block[self._next]
        self._next += 1
        self._used += 1
        return d

    def uniform(self, lo: float, hi: float) -> float:
        if hi < lo:
            raise ValueError(f"uniform({lo}, {hi}): high < low")
        return lo + (hi - lo) * self.random()

    def choice(self, cdf: np.ndarray) -> int:
        return int(cdf.searchsorted(self.random(), side="right"))

    def close(self) -> None:
        if not self._ahead:
            return
        bits = self._rng.bit_generator
        start = self._start
        assert start is not None
        bits.state = start
        ahead = cast(np.random.PCG64, bits)  # _ahead: a PCG64 or PCG64DXSM, both of which advance
        ahead.advance(self._used)  # doubles are whole 64-bit outputs; advance drops a pending half word:
        state = dict(bits.state)
        state["has_uint32"], state["uinteger"] = start["has_uint32"], start["uinteger"]
        bits.state = state


def _cdf(p: np.ndarray) -> np.ndarray:
    cdf = p.cumsum()  # as Generator.choice makes it
    cdf /= cdf[-1]
    return cdf


def _box(s: Surface) -> tuple[float, float, float, float]:
    return (
        s.centre[0] - s.half[0],
        s.centre[1] - s.half[1],
        s.centre[0] + s.half[0],
        s.centre[1] + s.half[1],
    )


def _area_weights(surfaces: list[Surface]) -> np.ndarray:
    a = np.array([s.area for s in surfaces])
    return a / a.sum()
