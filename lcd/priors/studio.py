"""A pybullet studio: renders one procedural object under bright frontal light.

Its own ``p.DIRECT`` client (every call passes ``physicsClientId``; the parts
become bodies through :mod:`lcd.shapes.bodies`, as the simulator's do), the CPU
tiny renderer, no shadows, a neutral grey background: a deliberately clean,
out-of-domain look, as COCO is out of domain for the indoor workspaces. The
segmentation buffer gives the exact mask; rendering at ``supersample`` times
the size and averaging down anti-aliases the crop (a pixel is in the mask when
at least half of its sub-pixels are).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from lcd.shapes.parts import Assembly, Part, bounding_sphere

__all__ = ["StudioConfig", "StudioRenderer"]


@dataclass(frozen=True)
class StudioConfig:
    """Camera and light of the studio."""

    size: int = 96
    """Side of the square render (pixels) before cropping to the object."""
    supersample: int = 2
    """Render at this many times ``size`` and average down (1: off)."""
    fov: float = 35.0
    """Vertical field of view (degrees)."""
    fill: tuple[float, float] = (0.6, 0.9)
    """Range of the frame's half-height the object's bounding sphere fills (fraction)."""
    elevation: tuple[float, float] = (15.0, 75.0)
    """Range of camera elevation above the object's horizontal plane (degrees)."""
    roll: float = 25.0
    """Largest in-plane camera roll either way (degrees)."""
    background: tuple[int, int, int] = (236, 236, 236)
    """Uniform neutral background colour of the crop (RGB)."""
    ambient: float = 0.55
    diffuse: float = 0.6
    specular: float = 0.3
    """Light coefficients of the tiny renderer (bright, flat studio look)."""
    margin: int = 2
    """Background pixels kept around the mask's box in the crop (pixels)."""

    def __post_init__(self) -> None:
        if self.size < 8 or self.supersample < 1:
            raise ValueError(f"size must be >= 8 and supersample >= 1, got {self}")
        if not 0 < self.fill[0] <= self.fill[1] <= 1:
            raise ValueError(f"fill must satisfy 0 < low <= high <= 1, got {self.fill}")
        if not 0 <= self.elevation[0] <= self.elevation[1] < 90:
            raise ValueError(f"elevation must lie in [0, 90) degrees, got {self.elevation}")


class StudioRenderer:
    """Renders objects (an :class:`~lcd.shapes.parts.Assembly`); use as a context manager or call :meth:`close`."""

    def __init__(self, config: StudioConfig | None = None) -> None:
        import pybullet  # here, with lcd.shapes.bodies, not at the top: importing lcd.priors loads no pybullet

        from lcd.shapes import bodies

        self.config = config or StudioConfig()
        self._p = pybullet
        self._bodies = bodies
        self._client: int | None = self._p.connect(self._p.DIRECT)
        self._textures = bodies.Textures(self._client, prefix="lcd-studio-")

    def __enter__(self) -> StudioRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the pybullet client and remove the texture files."""
        if self._client is not None:
            self._p.disconnect(physicsClientId=self._client)
            self._client = None
            self._textures.close()

    def _camera(self, parts: tuple[Part, ...], rng: np.random.Generator) -> dict[str, Any]:
        cfg = self.config
        centre, radius = bounding_sphere(parts)
        azimuth = rng.uniform(0.0, 2 * np.pi)
        elevation = np.deg2rad(rng.uniform(*cfg.elevation))
        roll = np.deg2rad(rng.uniform(-cfg.roll, cfg.roll))
        fill = rng.uniform(*cfg.fill)
        direction = np.array(
            [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
             np.sin(elevation)]
        )  # fmt: skip
        distance = radius / (np.sin(np.deg2rad(cfg.fov) / 2) * fill)
        # The up vector: world z made orthogonal to the view, then rolled about it.
        up = np.array([0.0, 0.0, 1.0]) - direction[2] * direction
        up /= np.linalg.norm(up)
        side = np.cross(direction, up)
        up = np.cos(roll) * up + np.sin(roll) * side
        light = direction + rng.uniform(-0.3, 0.3, 3) + np.array([0.0, 0.0, 0.3])
        return {
            "eye": centre + distance * direction, "target": centre, "up": up, "light": light,
            "azimuth_deg": float(np.rad2deg(azimuth)), "elevation_deg": float(np.rad2deg(elevation)),
            "roll_deg": float(np.rad2deg(roll)), "near": max(distance - radius * 1.5, 1e-3),
            "far": distance + radius * 1.5,
        }  # fmt: skip

    def render(
        self, obj: Assembly, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """Render ``obj`` from a random viewpoint.

        Args:
            obj: the object's parts, in its own frame, and their textures.
            rng: draws the viewpoint, roll, framing and light jitter.

        Returns:
            ``(rgb, mask, view)``: the (h, w, 3) uint8 crop around the object on the
            neutral background, its (h, w) bool mask, and the viewpoint drawn (degrees).

        Raises:
            RuntimeError: if the renderer is closed or the object is not in view.
        """
        if self._client is None:
            raise RuntimeError("StudioRenderer is closed")
        p, cid, cfg = self._p, self._client, self.config
        p.resetSimulation(physicsClientId=cid)
        self._textures.forget()
        for name, image in obj.textures.items():
            self._textures.add(name, image)
        for part in obj.parts:
            self._bodies.add_body(cid, part, self._textures)
        cam = self._camera(obj.parts, rng)
        side = cfg.size * cfg.supersample
        view = p.computeViewMatrix(cam["eye"].tolist(), cam["target"].tolist(), cam["up"].tolist())
        proj = p.computeProjectionMatrixFOV(cfg.fov, 1.0, cam["near"], cam["far"])
        _, _, rgba, _, seg = p.getCameraImage(
            side, side, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0,
            lightDirection=cam["light"].tolist(), lightColor=[1.0, 1.0, 1.0],
            lightAmbientCoeff=cfg.ambient, lightDiffuseCoeff=cfg.diffuse,
            lightSpecularCoeff=cfg.specular, physicsClientId=cid,
        )  # fmt: skip
        rgb: np.ndarray = np.asarray(rgba, np.uint8).reshape(side, side, 4)[:, :, :3].astype(np.float32)
        cover: np.ndarray = (np.asarray(seg).reshape(side, side) >= 0).astype(np.float32)
        rgb[cover == 0] = cfg.background
        if cfg.supersample > 1:
            rgb = cv2.resize(rgb, (cfg.size, cfg.size), interpolation=cv2.INTER_AREA)
            cover = cv2.resize(cover, (cfg.size, cfg.size), interpolation=cv2.INTER_AREA)
        mask = cover >= 0.5
        if not mask.any():
            raise RuntimeError("the object is not in view (empty segmentation)")
        rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
        m = cfg.margin
        y0, y1 = max(rows[0] - m, 0), min(rows[-1] + 1 + m, cfg.size)
        x0, x1 = max(cols[0] - m, 0), min(cols[-1] + 1 + m, cfg.size)
        crop = np.clip(np.rint(rgb[y0:y1, x0:x1]), 0, 255).astype(np.uint8)
        touches = bool(rows[0] == 0 or cols[0] == 0 or rows[-1] == cfg.size - 1
                       or cols[-1] == cfg.size - 1)  # fmt: skip
        info = {k: cam[k] for k in ("azimuth_deg", "elevation_deg", "roll_deg")}
        info["touches_border"] = touches
        return crop, np.ascontiguousarray(mask[y0:y1, x0:x1]), info
