"""Procedural triangle meshes for the generic bank: ellipsoids and tubes along curves.

Pure numpy. Each mesh carries per-vertex normals and texture coordinates so
pybullet's tiny renderer can shade and texture it. Units are metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Mesh", "ellipsoid", "tube"]


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: (n, 3) float64 positions (metres).
        normals: (n, 3) float64 unit normals.
        uvs: (n, 2) float64 texture coordinates in [0, 1].
        indices: (3 m,) int32 vertex indices, counter-clockwise seen from outside.
    """

    vertices: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray


def _grid_indices(rows: int, cols: int) -> np.ndarray:
    """Two triangles per cell of a (rows+1) x (cols+1) vertex grid."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b = a + cols + 1
    return np.stack([a, a + 1, b, a + 1, b + 1, b], axis=1).ravel().astype(np.int32)


def ellipsoid(radii: tuple[float, float, float], rings: int = 16, segments: int = 24) -> Mesh:
    """An axis-aligned ellipsoid centred at the origin, equirectangular UVs.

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
    return Mesh(unit * r, normals, uvs, _grid_indices(rings, segments))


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
    return Mesh(np.vstack(verts), np.vstack(norms), np.vstack(coords), np.concatenate(indices))
