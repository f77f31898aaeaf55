"""A pybullet world for one layout: builds it (through ``lcd.shapes.bodies``), holds the round's objects, renders frames."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from lcd.seeding import child_rng
from lcd.shapes.bodies import Textures, add_body, visual_shape
from lcd.shapes.parts import Part
from lcd.shapes.textures import make_texture
from lcd.sim.camera import projection_matrix, view_matrix
from lcd.sim.config import SimConfig
from lcd.sim.layout import Layout

TEXTURE_SIZE = 128  # pixels, every generated texture


@dataclass(frozen=True)
class Lighting:
    """The TinyRenderer light of one drive."""

    direction: tuple[float, float, float]  # unit vector towards the light
    colour: tuple[float, float, float]  # linear RGB in [0, 1]
    ambient: float
    diffuse: float
    specular: float
    distance: float = 2.0  # metres (shadow map)


class World:
    """One pybullet DIRECT client holding a built layout.

    Static parts are built once; ``set_objects`` replaces the small objects of
    the current round. Use as a context manager or call ``close()``.
    """

    def __init__(self, cfg: SimConfig, layout: Layout) -> None:
        self.cfg = cfg
        self.layout = layout
        self._client = pb.connect(pb.DIRECT)
        self._textures = Textures(self._client)  # name -> pybullet texture
        self._objects_body = -1  # the round's small objects: one body, a link per part
        self._link_instances = np.zeros(1, np.int32)
        self._projection = projection_matrix(cfg)
        for name, (kind, seed) in sorted(layout.textures.items()):
            self._textures.add(name, make_texture(kind, child_rng(seed, "texture", name), TEXTURE_SIZE))
        self._static_bodies = [add_body(self._client, part, self._textures) for part in layout.parts]
        self._static_links = any(
            pb.getNumJoints(b, physicsClientId=self._client) for b in self._static_bodies
        )

    # -- building -------------------------------------------------------------------
    def add_texture(self, name: str, rgb: np.ndarray) -> None:
        """Register an extra texture (e.g. an object's print) under ``name``, unless one has that name."""
        self._textures.add(name, rgb)

    def set_objects(self, objects: list[list[Part]]) -> None:
        """Replace the round's small objects; ``objects[k]`` gets instance id ``k + 1``.

        All parts of all objects are the links of one fixed pybullet body: one
        ``createMultiBody`` call instead of one per object (a twelve-object round
        costs a quarter as much), and renders identical to separate bodies; the
        segmentation buffer tells the links apart.
        """
        c = self._client
        if self._objects_body >= 0:
            pb.removeBody(self._objects_body, physicsClientId=c)
            self._objects_body = -1
        parts = [(k + 1, part) for k, obj in enumerate(objects) for part in obj]
        self._link_instances = np.zeros(len(parts) + 2, np.int32)  # index = link index + 1 (base 0, last 0)
        if not parts:
            return
        if any(part.shape == "urdf" for _, part in parts):
            raise ValueError("small objects cannot be urdf parts")
        n = len(parts)
        self._objects_body = pb.createMultiBody(
            0,
            -1,
            -1,
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 0.0, 1.0),
            linkMasses=[0.0] * n,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=[visual_shape(c, part) for _, part in parts],
            linkPositions=[part.position for _, part in parts],
            linkOrientations=[part.orientation for _, part in parts],
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
            linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[(0.0, 0.0, 1.0)] * n,
            physicsClientId=c,
        )
        for link, (inst, part) in enumerate(parts):
            self._link_instances[link + 1] = inst
            if part.texture is not None:
                pb.changeVisualShape(
                    self._objects_body, link, textureUniqueId=self._textures.id_of(part), physicsClientId=c
                )

    # -- rendering ------------------------------------------------------------------
    def camera_image(self, pose: np.ndarray, light: Lighting, view: list[float] | None = None) -> tuple:
        """The bare pybullet ``getCameraImage`` call behind ``render`` (benchmarks time it alone).

        ``view`` is ``view_matrix(pose)`` when the caller has it already.
        """
        cfg = self.cfg
        return pb.getCameraImage(
            cfg.width,
            cfg.height,
            view_matrix(pose) if view is None else view,
            self._projection,
            renderer=pb.ER_TINY_RENDERER,
            shadow=int(cfg.shadows),
            lightDirection=light.direction,
            lightColor=light.colour,
            lightDistance=light.distance,
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=self._client,
        )

    def render(
        self, pose: np.ndarray, light: Lighting, view: list[float] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rgb uint8 (H, W, 3), depth float32 metres (H, W), instance ids int32 (H, W)) from ``pose``.

        Instance ids come from the segmentation buffer: 0 where no small
        object of the round is visible, k on the visible pixels of object k.
        ``view`` as in ``camera_image``.
        """
        rgb, depth, instances = self.render_frames([pose], light, None if view is None else [view])
        return rgb[0], depth[0], instances[0]

    def render_frames(
        self,
        poses: list[np.ndarray],
        light: Lighting,
        views: list[list[float]] | None = None,
        on_frame: Callable[[], object] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``render`` of several poses, as arrays with a leading frame axis: (N, H, W, 3), (N, H, W), (N, H, W).

        The frames are rendered one after the other and then turned into rgb,
        depth and instance ids all at once: the same numbers as one by one, for
        a fraction of the per-frame cost. ``on_frame()`` follows each render.
        """
        n, h, w = len(poses), self.cfg.height, self.cfg.width
        buffers = []
        for i, pose in enumerate(poses):
            _, _, c, z, s = self.camera_image(pose, light, None if views is None else views[i])
            buffers.append(
                (
                    _buffer(c, np.uint8, (h, w, 4)),
                    _buffer(z, np.float32, (h, w)),
                    _buffer(s, np.int32, (h, w)),
                )
            )
            if on_frame is not None:
                on_frame()
        # one frame: pybullet's buffers (fresh arrays) as they are; more: stacked
        rgba, zbuf, seg = (b[0][None] if n == 1 else np.array(b) for b in zip(*buffers))
        rgb = cv2.cvtColor(rgba.reshape(n * h, w, 4), cv2.COLOR_RGBA2RGB).reshape(n, h, w, 3)
        return rgb, _linear_depth_in_place(zbuf, self.cfg), self._instances(seg)

    def _instances(self, seg: np.ndarray) -> np.ndarray:
        """Instance ids from a segmentation buffer (which this overwrites)."""
        # segmentation value: body id + (link index + 1) << 24, -1 for the background
        if self._objects_body < 0:
            return np.zeros(seg.shape, np.int32)
        # a static body's links share the high bits: check the body too
        other = (seg & 0xFFFFFF) != self._objects_body if self._static_links else None
        high = np.right_shift(seg, 24, out=seg)
        links = self._link_instances.take(high, mode="wrap")  # the background (-1) reads the last entry, 0
        if other is not None:
            links[other] = 0
        return links

    def close(self) -> None:
        if self._client >= 0:
            pb.disconnect(physicsClientId=self._client)
            self._client = -1
        self._textures.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def _buffer(a: object, dtype: type, shape: tuple[int, ...]) -> np.ndarray:
    """A getCameraImage buffer as an array of ``shape`` (pybullet gives arrays, or lists without numpy)."""
    if isinstance(a, np.ndarray) and a.dtype == dtype:
        return a.reshape(shape)
    return np.asarray(a, dtype).reshape(shape)


def _linear_depth_in_place(zbuffer: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """``camera.linear_depth`` computed in the z-buffer's own memory: float32 throughout."""
    n, fa = cfg.near, cfg.far
    depth = zbuffer  # (fa * n) / (fa - (fa - n) * z), then rounded to mm
    np.multiply(depth, np.float32(fa - n), out=depth)
    np.subtract(np.float32(fa), depth, out=depth)
    np.divide(np.float32(fa * n), depth, out=depth)
    np.multiply(depth, np.float32(1000.0), out=depth)
    np.rint(depth, out=depth)
    np.divide(depth, np.float32(1000.0), out=depth)
    return depth
