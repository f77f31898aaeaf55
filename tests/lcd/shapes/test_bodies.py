"""Parts into pybullet: the kept mesh lists, textures by name, one body per part."""

import numpy as np
import pybullet as pb
import pytest

from lcd.shapes.bodies import Textures, _MeshLists, add_body, visual_shape
from lcd.shapes.meshes import atlas_mesh, box_mesh, ellipsoid, is_permanent, prism_mesh
from lcd.shapes.parts import Part


def test_permanent_mesh_templates_go_to_pybullet_as_they_are():
    """Shared template lists (normals, uvs, indices) are handed over as they are; fresh lists are copied."""
    verts, idx, normals, uvs = box_mesh((0.1, 0.2, 0.3), None)
    assert is_permanent(idx) and is_permanent(normals) and is_permanent(uvs)
    assert not is_permanent(verts)
    assert not is_permanent(box_mesh((0.1, 0.2, 0.3), 1.0)[3])  # tiled uvs depend on the size
    assert not is_permanent(list(normals))  # equal values, another list
    for mesh in (
        prism_mesh(0.01, 0.1),
        atlas_mesh([("box", (0.1, 0.1, 0.1), (0.0, 0.0, 0.0), (0, 0, 1, 1))]),
    ):
        assert not is_permanent(mesh[0]) and all(is_permanent(a) for a in mesh[1:])
    kept = _MeshLists()
    assert kept.rows("normals", normals) is normals
    assert kept.flat("indices", idx) is idx
    copied = kept.rows("vertices", verts)
    assert copied is not verts and copied == verts
    assert kept.rows("vertices", verts) is copied  # the same kept list again


@pytest.fixture
def client():
    c = pb.connect(pb.DIRECT)
    yield c
    pb.disconnect(physicsClientId=c)


def test_every_shape_makes_a_body(client):
    textures = Textures(client)
    try:
        textures.add("print", np.full((4, 4, 3), 200, np.uint8))
        textures.add("print", np.zeros((4, 4, 3), np.uint8))  # a name is loaded once
        parts = [
            Part("box", (0.1, 0.2, 0.3), texture="print"),
            Part("prism", (0.01, 0.1)),
            Part("mesh", (), mesh=ellipsoid((0.1, 0.1, 0.1), 4, 6)),
            Part("cuboid", (0.1, 0.1, 0.1)),
            Part("cylinder", (0.1, 0.2)),
            Part("capsule", (0.1, 0.2)),
            Part("sphere", (0.1,)),
        ]
        bodies = [add_body(client, part, textures) for part in parts]
        assert len(set(bodies)) == len(parts) == pb.getNumBodies(physicsClientId=client)
        with pytest.raises(ValueError, match="not registered"):
            add_body(client, Part("box", (0.1, 0.1, 0.1), texture="wood"), textures)
        textures.forget()
        with pytest.raises(ValueError, match="not registered"):
            add_body(client, parts[0], textures)
        with pytest.raises(ValueError, match="needs a urdf"):
            add_body(client, Part("urdf", (1.0,)), textures)
        assert visual_shape(client, Part("sphere", (0.2,))) >= 0
    finally:
        textures.close()
