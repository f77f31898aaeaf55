"""The meshes: the fast builders give the numbers of the plain ones, bit for bit; ellipsoids and tubes are closed."""

import numpy as np
import pytest

from lcd.shapes.meshes import (
    Mesh,
    atlas_mesh,
    box_mesh,
    ellipsoid,
    merge_meshes,
    prism_mesh,
    repeat_box,
    repeat_mesh,
    tube,
    with_uv_rect,
)


def _same(a, b) -> bool:
    """Equal as float64 bits (so -0.0 differs from 0.0), shapes included."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _same_mesh(m1, m2) -> bool:
    return all(_same(x, y) for x, y in zip(m1, m2))


def test_repeat_box_is_repeat_mesh_of_a_box():
    rng = np.random.default_rng(2)
    for k in (12, 17, 19):
        half = (float(rng.uniform(0.01, 0.04)), 0.0025, 0.0025)
        offsets = np.column_stack([rng.uniform(-0.3, 0.3, (k, 2)), np.zeros(k)])
        yaws = rng.normal(0.0, 2.0, k)
        assert _same_mesh(repeat_box(half, offsets, yaws), repeat_mesh(box_mesh(half, None), offsets, yaws))


def test_atlas_mesh_is_merge_meshes_of_uv_rect_parts():
    rng = np.random.default_rng(3)
    for _ in range(10):
        half = tuple(float(v) for v in rng.uniform(0.001, 0.1, 3))
        length, radius = float(rng.uniform(0.1, 0.2)), float(rng.uniform(0.003, 0.006))
        offset = (0.0, 0.0, float(rng.uniform(0.0, 0.01)))
        boxes = [
            ("box", half, (0.0, 0.0, 0.0), (0.05, 0.05, 0.45, 0.95)),
            ("box", half, offset, (0.5, 0, 1, 1)),
        ]
        plain = merge_meshes(
            [(with_uv_rect(box_mesh(h, None), *r), o, 0.0) for _, h, o, r in boxes]  # type: ignore[arg-type]
        )
        assert _same_mesh(atlas_mesh(boxes), plain)
        prisms = [("prism", (length, radius, radius), (-length * 0.1, 0.0, 0.0), (0.2, 0.4, 0.3, 0.6))]
        plain = merge_meshes(
            [(with_uv_rect(prism_mesh(radius, length), 0.2, 0.4, 0.3, 0.6), prisms[0][2], 0.0)]
        )
        assert _same_mesh(atlas_mesh(prisms), plain)


def test_every_builder_gives_a_mesh_of_lists():
    meshes = [
        box_mesh((0.1, 0.2, 0.3), 1.0),
        prism_mesh(0.01, 0.1),
        repeat_box((0.01, 0.002, 0.002), np.zeros((3, 3)), np.zeros(3)),
        ellipsoid((0.1, 0.2, 0.3), 8, 12),
        tube(np.array([[0, 0, 0], [0, 0, 1.0], [0, 1.0, 2.0]]), np.array([0.1, 0.2, 0.1])),
    ]
    for m in meshes:
        assert isinstance(m, Mesh) and all(isinstance(a, list) for a in m)
        assert len(m.vertices) == len(m.normals) == len(m.uvs) and len(m.indices) % 3 == 0
        assert 0 <= min(m.indices) and max(m.indices) < len(m.vertices)


def test_ellipsoid_and_tube():
    m = ellipsoid((0.1, 0.2, 0.3), 8, 12)
    assert np.abs(m.vertices).max(0) == pytest.approx([0.1, 0.2, 0.3], rel=0.05)
    assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0)
    with pytest.raises(ValueError, match="positive radii"):
        ellipsoid((0.1, 0.0, 0.3))
    with pytest.raises(ValueError, match="distinct"):
        tube(np.zeros((3, 3)), np.full(3, 0.1))
