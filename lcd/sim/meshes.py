"""Triangle meshes with tiled texture coordinates, for pybullet visual shapes."""

from __future__ import annotations

import math

import numpy as np

Mesh = tuple[list[list[float]], list[int], list[list[float]], list[list[float]]]
"""(vertices, indices, normals, uvs) as pybullet's createVisualShape(GEOM_MESH) takes them."""

# Each face: (normal, u axis, v axis); the face spans +-half extents along u and v.
_FACES = (
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (1, 0, 0), (0, -1, 0)),
    ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
)


def box_mesh(half: tuple[float, float, float], tile: float | None) -> Mesh:
    """A box of half extents ``half`` (metres) whose texture repeats every ``tile`` metres.

    ``tile=None`` stretches the texture once over each face (posters, screens).
    """
    verts: list[list[float]] = []
    idx: list[int] = []
    normals: list[list[float]] = []
    uvs: list[list[float]] = []
    for n, u, v in _FACES:
        su = abs(u[0]) * half[0] + abs(u[1]) * half[1] + abs(u[2]) * half[2]
        sv = abs(v[0]) * half[0] + abs(v[1]) * half[1] + abs(v[2]) * half[2]
        scale_u = 1.0 if tile is None else 2 * su / tile
        scale_v = 1.0 if tile is None else 2 * sv / tile
        base = len(verts)
        for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            verts.append([n[k] * half[k] + cu * su * u[k] + cv * sv * v[k] for k in range(3)])
            normals.append([float(c) for c in n])
            uvs.append([(cu + 1) / 2 * scale_u, (cv + 1) / 2 * scale_v])
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return verts, idx, normals, uvs


def merge_meshes(meshes: list[tuple[Mesh, tuple[float, float, float], float]]) -> Mesh:
    """One mesh of several, each placed at an (x, y, z) offset and turned by a yaw (radians)."""
    verts, normals, uvs, idx = [], [], [], []
    base = 0
    for (mv, mi, mn, muv), offset, yaw in meshes:
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        verts.append(np.asarray(mv) @ rot.T + np.asarray(offset))
        normals.append(np.asarray(mn) @ rot.T)
        uvs.append(np.asarray(muv))
        idx.append(np.asarray(mi) + base)
        base += len(mv)
    return (
        np.concatenate(verts).tolist(),
        np.concatenate(idx).tolist(),
        np.concatenate(normals).tolist(),
        np.concatenate(uvs).tolist(),
    )


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def prism_mesh(radius: float, length: float, sides: int = 6) -> Mesh:
    """A closed ``sides``-gon prism along x (a pen's body), circumradius ``radius``, metres.

    pybullet tessellates its cylinders and capsules at four times the cost of a
    mesh this size, and at the simulator's resolutions a hexagon reads as round.
    """
    if sides < 3:
        raise ValueError(f"a prism needs at least 3 sides, got {sides}")
    ang = [2 * math.pi * (i + 0.5) / sides for i in range(sides)]
    ring = [(radius * math.cos(a), radius * math.sin(a)) for a in ang]
    hl = length / 2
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
    return verts, idx, normals, uvs
