"""Parts into pybullet: the one place a :class:`~lcd.shapes.parts.Part` becomes a visual shape or a body.

The simulator's world (:mod:`lcd.sim.world`) and the generic bank's studio
(:mod:`lcd.priors.studio`) both build through here: :func:`visual_shape` (one
part's visual shape), :func:`add_body` (one part as a fixed body) and
:class:`Textures` (the textures a client has loaded, by name). Every call
names its client (``physicsClientId``).
"""

from __future__ import annotations

import os
import tempfile
import threading

import cv2
import numpy as np
import pybullet as pb
import pybullet_data

from lcd.shapes.meshes import box_mesh, is_permanent, prism_mesh
from lcd.shapes.parts import Part

__all__ = ["Textures", "add_body", "visual_shape"]


class _MeshLists:
    """The list objects every mesh reaches pybullet in, reused call after call.

    pybullet 3.2.7's ``createVisualShape`` takes references to the vertex,
    index, normal and uv lists it is given, and to each inner ``[x, y, z]``,
    and never gives them back, so fresh lists per call are never freed
    (about 0.1 MiB per drive; docs/reliability.md). Here each call copies its
    numbers into lists kept for the process (a fixed set: one outer list per
    argument and length, inner rows shared between lengths; the meshes'
    permanent templates go as they are), so what pybullet holds stops growing; it reads the numbers during the call only, so the
    shapes are the same. A lock keeps two threads' calls apart.
    """

    def __init__(self) -> None:
        self._rows: dict[str, list[list[float]]] = {"vertices": [], "normals": [], "uvs": []}
        self._outer: dict[tuple[str, int], list] = {}
        self.lock = threading.Lock()

    def rows(self, name: str, values: list[list[float]]) -> list[list[float]]:
        """``values`` (rows of numbers) in the kept lists of argument ``name``.

        A permanent template list (``lcd.shapes.meshes.is_permanent``) lives as
        long as the process anyway: it goes to pybullet as it is.
        """
        if is_permanent(values):
            return values
        outer = self._outer.get((name, len(values)))
        if outer is None:
            pool = self._rows[name]
            pool.extend([] for _ in range(len(values) - len(pool)))
            outer = self._outer[(name, len(values))] = pool[: len(values)]
        for row, v in zip(outer, values):
            row[:] = v
        return outer

    def flat(self, name: str, values: list[int]) -> list[int]:
        """``values`` (a flat list) in the kept list of argument ``name`` and this length (permanent: itself)."""
        if is_permanent(values):
            return values
        outer = self._outer.get((name, len(values)))
        if outer is None:
            outer = self._outer[(name, len(values))] = list(values)
        else:
            outer[:] = values
        return outer


_MESH_LISTS = _MeshLists()
_SHM = "/dev/shm"


class Textures:
    """The textures one pybullet client has loaded, by name; call :meth:`close` when done.

    Textures go to pybullet as BMP files (its loader reads them as it reads
    PNG, and writing one costs half: no compression) in a temporary folder, in
    memory (tmpfs, ``/dev/shm``) where the system has one. Every texture gets
    a file name of its own: pybullet caches what it loaded by file name.
    """

    def __init__(self, client: int, prefix: str = "lcd_tex_") -> None:
        self._client = client
        self._in_memory = os.path.isdir(_SHM) and os.access(_SHM, os.W_OK)
        self._tmp = tempfile.TemporaryDirectory(prefix=prefix, dir=_SHM if self._in_memory else None)
        self._ids: dict[str, int] = {}  # name -> pybullet texture id
        self._files = 0

    def add(self, name: str, rgb: np.ndarray) -> None:
        """Load ``rgb`` ((h, w, 3) uint8) under ``name``, unless a texture has that name."""
        if name in self._ids:
            return
        path = os.path.join(self._tmp.name, f"{self._files:03d}.bmp")
        self._files += 1
        if not cv2.imwrite(path, cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write texture {name!r} to {path}")
        self._ids[name] = pb.loadTexture(path, physicsClientId=self._client)
        if self._in_memory:
            os.unlink(path)  # pybullet holds the pixels now

    def id_of(self, part: Part) -> int:
        """The pybullet texture id of ``part``'s texture."""
        if part.texture not in self._ids:
            raise ValueError(f"part {part.name!r}: texture {part.texture!r} is not registered")
        return self._ids[part.texture]

    def forget(self) -> None:
        """Forget every name (after ``resetSimulation``); the file names stay unique."""
        self._ids.clear()

    def close(self) -> None:
        """Remove the texture folder."""
        self._tmp.cleanup()


def visual_shape(client: int, part: Part) -> int:
    """A pybullet visual shape of ``part`` (any shape but "urdf"), in colour ``part.rgba``."""
    if part.shape in ("box", "prism", "mesh"):
        if part.shape == "box":
            verts, idx, normals, uvs = box_mesh(part.size, part.tile)  # type: ignore[arg-type]
        elif part.shape == "prism":
            verts, idx, normals, uvs = prism_mesh(part.size[0], part.size[1])
        elif part.mesh is not None:
            verts, idx, normals, uvs = part.mesh
        else:
            raise ValueError(f"part {part.name!r}: shape 'mesh' needs a mesh")
        kept = _MESH_LISTS
        with kept.lock:
            return pb.createVisualShape(
                pb.GEOM_MESH,
                vertices=kept.rows("vertices", verts),
                indices=kept.flat("indices", idx),
                normals=kept.rows("normals", normals),
                uvs=kept.rows("uvs", uvs),
                rgbaColor=part.rgba,
                physicsClientId=client,
            )
    if part.shape == "cuboid":
        return pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=list(part.size), rgbaColor=part.rgba, physicsClientId=client
        )
    if part.shape in ("cylinder", "capsule"):
        geom = pb.GEOM_CYLINDER if part.shape == "cylinder" else pb.GEOM_CAPSULE
        return pb.createVisualShape(
            geom, radius=part.size[0], length=part.size[1], rgbaColor=part.rgba, physicsClientId=client
        )
    if part.shape == "sphere":
        return pb.createVisualShape(
            pb.GEOM_SPHERE, radius=part.size[0], rgbaColor=part.rgba, physicsClientId=client
        )
    raise ValueError(f"part {part.name!r}: unknown shape {part.shape!r}")


def add_body(client: int, part: Part, textures: Textures) -> int:
    """One fixed body for ``part`` (a "urdf" part loads its file), textured by ``textures`` if it names one."""
    if part.shape == "urdf":
        if part.urdf is None:
            raise ValueError(f"part {part.name!r}: shape 'urdf' needs a urdf file")
        path = os.path.join(pybullet_data.getDataPath(), part.urdf)
        return pb.loadURDF(
            path,
            part.position,
            part.orientation,
            useFixedBase=True,
            globalScaling=part.size[0],
            physicsClientId=client,
        )
    body = pb.createMultiBody(
        0, -1, visual_shape(client, part), part.position, part.orientation, physicsClientId=client
    )
    if part.texture is not None:
        pb.changeVisualShape(body, -1, textureUniqueId=textures.id_of(part), physicsClientId=client)
    return body
