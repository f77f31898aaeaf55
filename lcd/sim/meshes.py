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
    h = np.asarray(half, dtype=np.float64)
    verts, idx, normals, uvs = [], [], [], []
    for n, u, v in _FACES:
        n, u, v = (np.asarray(a, dtype=np.float64) for a in (n, u, v))
        centre = n * h
        su, sv = float(np.abs(u) @ h), float(np.abs(v) @ h)
        scale_u = 1.0 if tile is None else 2 * su / tile
        scale_v = 1.0 if tile is None else 2 * sv / tile
        base = len(verts)
        for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            verts.append((centre + cu * su * u + cv * sv * v).tolist())
            normals.append(n.tolist())
            uvs.append([(cu + 1) / 2 * scale_u, (cv + 1) / 2 * scale_v])
        idx += [base, base + 1, base + 2, base, base + 2, base + 3]
    return verts, idx, normals, uvs


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def quaternion_multiply(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """Hamilton product ``a * b`` of (x, y, z, w) quaternions (apply b first, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )
