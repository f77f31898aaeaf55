"""Triangle meshes for pybullet visual shapes: the one ``Mesh`` type and every builder.

Flat-shaded boxes and prisms with tiled texture coordinates (the simulator's
furniture and small objects), merged, repeated and atlas meshes of them, and
smooth-shaded ellipsoids and tubes along curves (the generic bank's fruit,
balls and handles). Pure numpy; units are metres.
"""

from __future__ import annotations

import functools
import math
import operator
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "AtlasPart",
    "Mesh",
    "atlas_mesh",
    "box_mesh",
    "ellipsoid",
    "is_permanent",
    "merge_meshes",
    "prism_mesh",
    "repeat_box",
    "repeat_mesh",
    "tube",
    "with_uv_rect",
]


class Mesh(NamedTuple):
    """A triangle mesh as pybullet's ``createVisualShape(GEOM_MESH)`` takes it (metres).

    A mesh may share lists with other meshes (the permanent templates of
    :func:`is_permanent`): never modify one in place.
    """

    vertices: list[list[float]]
    """(x, y, z) positions."""
    indices: list[int]
    """Three vertex indices per triangle, counter-clockwise seen from outside."""
    normals: list[list[float]]
    """A unit normal per vertex."""
    uvs: list[list[float]]
    """Texture coordinates (u, v) per vertex."""


_PERMANENT: dict[int, object] = {}


def _permanent(obj: list) -> list:
    """Mark ``obj`` (a template list that lives as long as the process, never modified) as permanent."""
    _PERMANENT[id(obj)] = obj  # held here, so its id is never reused
    return obj


def is_permanent(obj: object) -> bool:
    """Whether ``obj`` is one of this module's permanent template lists (shared, never modified).

    ``lcd.shapes.bodies`` hands these to pybullet as they are: pybullet keeps a
    reference to every list it is given, which costs nothing for a list that
    lives as long as the process anyway.
    """
    return _PERMANENT.get(id(obj)) is obj


# Each face: (normal, u axis, v axis); the face spans +-half extents along u and v.
_FACES = (
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
)


def _box_template() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """Unit-box corner signs (24, 3), normals (24, 3), base uvs (24, 2), u/v axes (24, 2), indices."""
    signs: list[np.ndarray] = []
    normals: list[list[float]] = []
    base_uv: list[list[float]] = []
    axes: list[tuple[int, int]] = []
    idx: list[int] = []
    for n, u, v in _FACES:
        ua = int(np.flatnonzero(u)[0])
        va = int(np.flatnonzero(v)[0])
        first = len(signs)
        for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            signs.append(np.asarray(n, float) + cu * np.asarray(u, float) + cv * np.asarray(v, float))
            normals.append([float(c) for c in n])
            base_uv.append([(cu + 1) / 2, (cv + 1) / 2])
            axes.append((ua, va))
        idx += [first, first + 1, first + 2, first, first + 2, first + 3]
    return np.array(signs), np.array(normals), np.array(base_uv), np.array(axes), idx


_BOX_SIGNS, _BOX_NORMALS, _BOX_UV, _BOX_AXES, _BOX_IDX = _box_template()
_permanent(_BOX_IDX)
_BOX_NORMALS_LIST = _permanent(_BOX_NORMALS.tolist())
_BOX_UV_LIST = _permanent(_BOX_UV.tolist())


def box_mesh(half: tuple[float, float, float], tile: float | None) -> Mesh:
    """A box of half extents ``half`` (metres) whose texture repeats every ``tile`` metres.

    ``tile=None`` stretches the texture once over each face (posters, screens).
    """
    h = np.asarray(half, dtype=np.float64)
    verts = _BOX_SIGNS * h
    if tile is None:
        return Mesh(verts.tolist(), _BOX_IDX, _BOX_NORMALS_LIST, _BOX_UV_LIST)  # shared: do not modify
    return Mesh(verts.tolist(), _BOX_IDX, _BOX_NORMALS_LIST, (_BOX_UV * (2.0 * h[_BOX_AXES] / tile)).tolist())


def merge_meshes(meshes: list[tuple[Mesh, tuple[float, float, float], float]]) -> Mesh:
    """One mesh of several, each placed at an (x, y, z) offset and turned by a yaw (radians)."""
    verts, normals, uvs, idx = [], [], [], []
    base = 0
    for (mv, mi, mn, muv), offset, yaw in meshes:
        rot = _turn(yaw)
        verts.append(np.asarray(mv) @ rot.T + np.asarray(offset))
        normals.append(np.asarray(mn) @ rot.T)
        uvs.append(np.asarray(muv))
        idx.append(np.asarray(mi) + base)
        base += len(mv)
    return Mesh(
        np.concatenate(verts).tolist(),
        np.concatenate(idx).tolist(),
        np.concatenate(normals).tolist(),
        np.concatenate(uvs).tolist(),
    )


def _turn(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


_UNTURNED_T = _turn(0.0).T  # what merge_meshes turns a part at yaw 0 by (the same bits)

AtlasPart = tuple[
    str, tuple[float, float, float], tuple[float, float, float], tuple[float, float, float, float]
]
"""One part of an ``atlas_mesh``: shape ("box" or "prism"), scale, (x, y, z) offset, uv rectangle (u0, v0, u1, v1).

The scale of a box is its half extents; of a prism, (length, radius, radius).
"""


def atlas_mesh(parts: Sequence[AtlasPart]) -> Mesh:
    """One mesh of unturned boxes and hexagonal prisms, each in its own rectangle of one texture atlas.

    The same numbers as ``merge_meshes`` over ``with_uv_rect(box_mesh(half, None), *rect)``
    and ``with_uv_rect(prism_mesh(radius, length), *rect)`` parts at yaw 0. Only the
    vertices depend on the parts' sizes and offsets: the indices, normals and
    texture coordinates are made once per arrangement of shapes and rectangles,
    and shared between meshes (do not modify them).
    """
    idx, normals, uvs = _atlas_template(tuple((shape, rect) for shape, _, _, rect in parts))
    verts = [
        (_UNIT_VERTICES[shape]() * np.asarray(scale, dtype=np.float64)) @ _UNTURNED_T + np.asarray(offset)
        for shape, scale, offset, _ in parts
    ]
    return Mesh(np.concatenate(verts).tolist(), idx, normals, uvs)


@functools.cache
def _atlas_template(
    arrangement: tuple[tuple[str, tuple[float, float, float, float]], ...],
) -> tuple[list[int], list[list[float]], list[list[float]]]:
    unit = {"box": box_mesh((1.0, 1.0, 1.0), None), "prism": prism_mesh(1.0, 1.0)}
    _, idx, normals, uvs = merge_meshes(
        [(with_uv_rect(unit[shape], *rect), (0.0, 0.0, 0.0), 0.0) for shape, rect in arrangement]
    )
    return _permanent(idx), _permanent(normals), _permanent(uvs)


def _unit_prism(sides: int) -> Mesh:
    """A unit prism along x: circumradius 1, length 1 (scaled by ``prism_mesh``)."""
    ang = [2 * math.pi * (i + 0.5) / sides for i in range(sides)]
    ring = [(math.cos(a), math.sin(a)) for a in ang]
    hl = 0.5
    verts: list[list[float]] = []
    idx: list[int] = []
    normals: list[list[float]] = []
    uvs: list[list[float]] = []
    for i in range(sides):  # side faces, flat shaded
        (y0, z0), (y1, z1) = ring[i], ring[(i + 1) % sides]
        mid = (ang[i] + ang[(i + 1) % sides] + (2 * math.pi if i == sides - 1 else 0.0)) / 2
        n = [0.0, math.cos(mid), math.sin(mid)]
        base = len(verts)
        for x, y, z, u in ((-hl, y0, z0, 0.0), (hl, y0, z0, 1.0), (hl, y1, z1, 1.0), (-hl, y1, z1, 0.0)):
            verts.append([x, y, z])
            normals.append(n)
            uvs.append([u, i / sides])
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    for sx in (-1.0, 1.0):  # end caps as triangle fans
        centre = len(verts)
        verts.append([sx * hl, 0.0, 0.0])
        normals.append([sx, 0.0, 0.0])
        uvs.append([0.5, 0.5])
        for y, z in ring:
            verts.append([sx * hl, y, z])
            normals.append([sx, 0.0, 0.0])
            uvs.append([0.5, 0.5])
        for i in range(sides):
            a, b = centre + 1 + i, centre + 1 + (i + 1) % sides
            idx += [centre, a, b] if sx > 0 else [centre, b, a]
    return Mesh(verts, idx, normals, uvs)


_PRISMS: dict[int, tuple[np.ndarray, list[int], list[list[float]], list[list[float]]]] = {}


def prism_mesh(radius: float, length: float, sides: int = 6) -> Mesh:
    """A closed ``sides``-gon prism along x (a pen's body), circumradius ``radius``, metres.

    pybullet tessellates its cylinders and capsules at four times the cost of a
    mesh this size, and at the simulator's resolutions a hexagon reads as round.
    """
    verts, idx, normals, uvs = _prism_template(sides)
    return Mesh((verts * np.array([length, radius, radius])).tolist(), idx, normals, uvs)


def _prism_template(sides: int) -> tuple[np.ndarray, list[int], list[list[float]], list[list[float]]]:
    """The unit prism of ``sides`` sides, made once (vertices as an array; do not modify any of it)."""
    if sides < 3:
        raise ValueError(f"a prism needs at least 3 sides, got {sides}")
    if sides not in _PRISMS:
        v, i, n, uv = _unit_prism(sides)
        _PRISMS[sides] = (np.asarray(v), _permanent(i), _permanent(n), _permanent(uv))
    return _PRISMS[sides]


def _prism_unit(sides: int = 6) -> np.ndarray:
    return _prism_template(sides)[0]


_UNIT_VERTICES = {"box": lambda: _BOX_SIGNS, "prism": _prism_unit}


def repeat_mesh(mesh: Mesh, offsets: np.ndarray, yaws: np.ndarray) -> Mesh:
    """One mesh of ``len(offsets)`` copies of ``mesh``, copy k turned by ``yaws[k]`` and moved to ``offsets[k]``."""
    v, i, n, uv = (np.asarray(a) for a in mesh)
    verts, normals = _repeat(v, n, offsets, yaws)
    idx = i[None, :] + len(v) * np.arange(len(yaws))[:, None]
    return Mesh(verts, idx.reshape(-1).tolist(), normals, np.tile(uv, (len(yaws), 1)).tolist())


def repeat_box(half: tuple[float, float, float], offsets: np.ndarray, yaws: np.ndarray) -> Mesh:
    """``repeat_mesh(box_mesh(half, None), offsets, yaws)`` (a cable's segments), the same numbers made faster.

    A box's 24 vertices are 8 corners and its 24 normals 6 faces: those are
    turned (the same arithmetic, element by element) and the vertex lists
    refer to them; indices and uvs are made once per count.
    """
    rot = _yaw_stack(yaws)
    h = np.asarray(half, dtype=np.float64)
    corners = np.einsum("kij,vj->kvi", rot, _BOX_CORNERS * h) + np.asarray(offsets)[:, None, :]
    faces = np.einsum("kij,vj->kvi", rot, _BOX_FACES)
    pick_corners, pick_faces, idx, uvs = _repeated_box_template(len(yaws))
    return Mesh(
        list(pick_corners(corners.reshape(-1, 3).tolist())),
        idx,
        list(pick_faces(faces.reshape(-1, 3).tolist())),
        uvs,
    )


def _yaw_stack(yaws: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaws), np.sin(yaws)
    rot = np.zeros((len(yaws), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


def _repeat(
    v: np.ndarray, n: np.ndarray, offsets: np.ndarray, yaws: np.ndarray
) -> tuple[list[list[float]], list[list[float]]]:
    rot = _yaw_stack(yaws)
    verts = np.einsum("kij,vj->kvi", rot, v) + np.asarray(offsets)[:, None, :]  # (K, V, 3)
    normals = np.einsum("kij,vj->kvi", rot, n)
    return verts.reshape(-1, 3).tolist(), normals.reshape(-1, 3).tolist()


_BOX_CORNERS, _CORNER_OF = np.unique(_BOX_SIGNS, axis=0, return_inverse=True)  # (8, 3), (24,)
_BOX_FACES, _FACE_OF = np.unique(_BOX_NORMALS, axis=0, return_inverse=True)  # (6, 3), (24,)


@functools.cache
def _repeated_box_template(k: int) -> tuple[Callable, Callable, list[int], list[list[float]]]:
    copies = np.arange(k)[:, None]
    pick_corners = operator.itemgetter(*(8 * copies + _CORNER_OF.ravel()[None, :]).ravel().tolist())
    pick_faces = operator.itemgetter(*(6 * copies + _FACE_OF.ravel()[None, :]).ravel().tolist())
    idx = np.asarray(_BOX_IDX)[None, :] + len(_BOX_SIGNS) * copies
    return (
        pick_corners,
        pick_faces,
        _permanent(idx.reshape(-1).tolist()),
        _permanent(np.tile(_BOX_UV, (k, 1)).tolist()),
    )


def with_uv_rect(mesh: Mesh, u0: float, v0: float, u1: float, v1: float) -> Mesh:
    """``mesh`` with its [0, 1] texture coordinates squeezed into the rectangle (u0, v0)-(u1, v1).

    Several parts of one object can then share one texture atlas, and so one
    pybullet link (one segmentation id, one visual shape per object).
    """
    verts, idx, normals, uvs = mesh
    uv = np.clip(np.asarray(uvs, dtype=np.float64), 0.0, 1.0)
    uv = np.column_stack([u0 + uv[:, 0] * (u1 - u0), v0 + uv[:, 1] * (v1 - v0)])
    return Mesh(verts, idx, normals, uv.tolist())


def _grid_indices(rows: int, cols: int) -> np.ndarray:
    """Two triangles per cell of a (rows+1) x (cols+1) vertex grid."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b = a + cols + 1
    return np.stack([a, a + 1, b, a + 1, b + 1, b], axis=1).ravel().astype(np.int32)


def ellipsoid(radii: tuple[float, float, float], rings: int = 16, segments: int = 24) -> Mesh:
    """An axis-aligned ellipsoid centred at the origin, smooth normals, equirectangular UVs.

    Args:
        radii: semi-axes (x, y, z) in metres, all > 0.
        rings: latitude bands (>= 2).
        segments: longitude bands (>= 3).
    """
    r = np.asarray(radii, np.float64)
    if r.shape != (3,) or (r <= 0).any() or rings < 2 or segments < 3:
        raise ValueError(
            f"ellipsoid needs 3 positive radii, rings >= 2, segments >= 3, got {radii}, {rings}, {segments}"
        )
    theta = np.linspace(0.0, np.pi, rings + 1)[:, None]  # polar angle from +z
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)[None, :]
    unit = np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta) + 0 * phi], -1
    ).reshape(-1, 3)
    normals = unit / r
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    u, v = np.meshgrid(np.linspace(0, 1, segments + 1), np.linspace(0, 1, rings + 1))
    uvs = np.stack([u.ravel(), v.ravel()], 1)
    return Mesh((unit * r).tolist(), _grid_indices(rings, segments).tolist(), normals.tolist(), uvs.tolist())


def tube(centres: np.ndarray, radii: np.ndarray, segments: int = 12) -> Mesh:
    """A tube of circular cross-section swept along a polyline, with capped ends.

    Args:
        centres: (k, 3) points of the centre line (metres), k >= 2, consecutive points distinct.
        radii: (k,) radius at each point (metres), > 0.
        segments: sides of the cross-section (>= 3).
    """
    c = np.asarray(centres, np.float64)
    rad = np.asarray(radii, np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or len(c) < 2 or rad.shape != (len(c),) or (rad <= 0).any():
        raise ValueError(f"tube needs (k>=2, 3) centres and k positive radii, got {c.shape}, {rad.shape}")
    tangents = np.gradient(c, axis=0)
    lengths = np.linalg.norm(tangents, axis=1, keepdims=True)
    if (lengths < 1e-12).any():
        raise ValueError("tube centres must be distinct consecutive points")
    tangents /= lengths
    # A frame that turns with the curve: a fixed reference vector made orthogonal per point.
    ref = np.array([0.0, 0.0, 1.0])
    if np.abs(tangents @ ref).max() > 0.9:
        ref = np.array([1.0, 0.0, 0.0])
    n1 = ref - (tangents @ ref)[:, None] * tangents
    n1 /= np.linalg.norm(n1, axis=1, keepdims=True)
    n2 = np.cross(tangents, n1)
    ang = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    ring = np.cos(ang)[None, :, None] * n1[:, None] + np.sin(ang)[None, :, None] * n2[:, None]
    side = (c[:, None] + rad[:, None, None] * ring).reshape(-1, 3)
    normals = ring.reshape(-1, 3)
    u, v = np.meshgrid(np.linspace(0, 1, segments + 1), np.linspace(0, 1, len(c)))
    uvs = np.stack([u.ravel(), v.ravel()], 1)
    indices = [_grid_indices(len(c) - 1, segments)]
    verts, norms, coords = [side], [normals], [uvs]
    for end, sign in ((0, -1.0), (len(c) - 1, 1.0)):  # caps: a fan around the end point
        base = sum(len(x) for x in verts)
        rim = c[end] + rad[end] * ring[end]
        verts.append(np.vstack([c[end], rim]))
        norms.append(np.repeat(sign * tangents[end][None], segments + 2, axis=0))
        coords.append(np.full((segments + 2, 2), 0.5))
        k = np.arange(segments)
        fan = np.stack([np.full(segments, base), base + 1 + k, base + 2 + k], 1)
        indices.append((fan if sign > 0 else fan[:, ::-1]).ravel().astype(np.int32))
    return Mesh(
        np.vstack(verts).tolist(),
        np.concatenate(indices).tolist(),
        np.vstack(norms).tolist(),
        np.vstack(coords).tolist(),
    )
