"""Frames, rounds and datasets: what a drive produces, simulated or recorded.

Conventions:
- Images are (H, W, 3) uint8 RGB; masks (H, W) bool; instance ids (H, W) int32
  (0 = no object, k = the round's object ``k``); depth (H, W) float32 metres
  (0 = no measurement).
- A pose is the 4x4 camera-to-world transform in the OpenCV camera frame
  (x right, y down, z forward); the world frame has z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

ROLES = ("reference", "retrain", "validation", "test")


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; pixel centres at integer coordinates."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int  # pixels
    height: int  # pixels

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1]], dtype=np.float64)

    def to_dict(self) -> dict[str, float | int]:
        return {k: getattr(self, k) for k in ("fx", "fy", "cx", "cy", "width", "height")}


@dataclass(frozen=True)
class PlacedObject:
    """A small object placed in a round (the ground truth behind the change masks)."""

    instance_id: int  # value in Frame.instance_ids, >= 1
    category: str  # e.g. "smartphone"
    group: int  # object group (1 or 2)
    position: tuple[float, float, float]  # metres, world frame, centre of the footprint
    yaw_deg: float  # degrees about the world z axis
    size: tuple[float, float, float]  # metres, bounding box (length, width, height)
    surface: str  # "floor" or the furniture it lies on

    def to_dict(self) -> dict[str, Any]:
        return {
            "instance_id": self.instance_id,
            "category": self.category,
            "group": self.group,
            "position": list(self.position),
            "yaw_deg": self.yaw_deg,
            "size": list(self.size),
            "surface": self.surface,
        }


@dataclass(frozen=True)
class Frame:
    """One camera frame of a drive."""

    index: int  # position in its round
    rgb: np.ndarray  # (H, W, 3) uint8
    pose: np.ndarray  # (4, 4) float64 camera-to-world
    intrinsics: CameraIntrinsics
    reference_index: int | None = None  # frame of the reference round to compare with
    change_mask: np.ndarray | None = None  # (H, W) bool; None when not labelled
    instance_ids: np.ndarray | None = None  # (H, W) int32; None when not labelled
    depth: np.ndarray | None = None  # (H, W) float32 metres; None when not recorded

    def __post_init__(self) -> None:
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.rgb.shape != (h, w, 3) or self.rgb.dtype != np.uint8:
            raise ValueError(
                f"frame {self.index}: rgb must be ({h}, {w}, 3) uint8 as its intrinsics say, "
                f"got {self.rgb.shape} {self.rgb.dtype}"
            )
        if self.pose.shape != (4, 4):
            raise ValueError(f"frame {self.index}: pose must be 4x4, got {self.pose.shape}")
        for name, dtype in (("change_mask", np.bool_), ("instance_ids", np.int32), ("depth", np.float32)):
            arr = getattr(self, name)
            if arr is not None and (arr.shape != (h, w) or arr.dtype != dtype):
                raise ValueError(
                    f"frame {self.index}: {name} must be ({h}, {w}) {np.dtype(dtype).name}, "
                    f"got {arr.shape} {arr.dtype}"
                )


@dataclass(frozen=True)
class Round:
    """One drive along the route: its frames and, when simulated, what was placed."""

    name: str  # e.g. "reference", "group1", "val_group2", "extra_003"
    frames: tuple[Frame, ...]
    groups: tuple[int, ...] = ()  # object groups present (empty for the reference drive)
    objects: tuple[PlacedObject, ...] = ()
    meta: dict[str, Any] = field(default_factory=dict)  # lighting, noise, seed ...

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def labelled(self) -> bool:
        """True when every frame has a change mask."""
        return all(f.change_mask is not None for f in self.frames)


@dataclass(frozen=True)
class Dataset:
    """The paper's protocol for one workspace and test group, e.g. "LR-1".

    ``reference`` trains generation 1, ``retrain`` (the other group) feeds the
    lifelong retraining, ``validation`` (a fresh placement of the retrain group
    on its own drive) gives rewards, ``test`` (the named group) is held out.
    ``extra`` rounds serve many-generation lifelong runs. ``test_seen`` (optional)
    is a held-out placement of the retrain group: a second test, of what was learnt.
    ``validation_extra`` (optional) are further validation drives, pooled with
    ``validation`` into one validation score.
    """

    name: str
    workspace: str
    reference: Round
    retrain: Round
    validation: Round
    test: Round
    extra: tuple[Round, ...] = ()
    test_seen: Round | None = None
    validation_extra: tuple[Round, ...] = ()

    @property
    def validations(self) -> tuple[Round, ...]:
        """Every validation drive: ``validation``, then ``validation_extra``."""
        return (self.validation, *self.validation_extra)

    def rounds(self) -> dict[str, Round]:
        """Every round by its name (roles, extras and the seen-group test together)."""
        out = {r.name: r for r in (self.reference, self.retrain, self.validation, self.test)}
        out.update({r.name: r for r in self.extra})
        if self.test_seen is not None:
            out[self.test_seen.name] = self.test_seen
        out.update({r.name: r for r in self.validation_extra})
        return out

    def reference_frame(self, frame: Frame) -> Frame:
        """The reference frame that ``frame`` is compared with."""
        if frame.reference_index is None:
            raise ValueError(f"frame {frame.index} has no reference_index")
        return self.reference.frames[frame.reference_index]
