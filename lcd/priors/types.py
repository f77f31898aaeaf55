"""The object prior: one cut-out object that synthesis can paste onto a background."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SOURCES = ("generic", "coco", "detected")


@dataclass(frozen=True)
class ObjectPrior:
    """An object cut out of an image, with where it came from.

    Attributes:
        rgb: (h, w, 3) uint8 crop around the object (its bounding box).
        mask: (h, w) bool, True on the object's pixels inside the crop.
        category: object class name (e.g. "cup", "smartphone", "unknown").
        source: one of ``SOURCES``: "generic" (the project's own bank),
            "coco" (MS-COCO instances) or "detected" (the detector's own output).
        filter_score: probability of "realistic" from the object prior filter,
            None until scored.
        meta: free-form provenance (image id, round, frame, confidence ...).
    """

    rgb: np.ndarray
    mask: np.ndarray
    category: str
    source: str
    filter_score: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise ValueError(
                f"ObjectPrior.rgb must be (h, w, 3) uint8, got {self.rgb.shape} {self.rgb.dtype}"
            )
        if self.mask.shape != self.rgb.shape[:2] or self.mask.dtype != np.bool_:
            raise ValueError(
                f"ObjectPrior.mask must be (h, w) bool matching rgb {self.rgb.shape[:2]}, "
                f"got {self.mask.shape} {self.mask.dtype}"
            )
        if not self.mask.any():
            raise ValueError("ObjectPrior.mask is empty: a prior must cover at least one pixel")
        if self.source not in SOURCES:
            raise ValueError(f"ObjectPrior.source must be one of {SOURCES}, got {self.source!r}")

    @property
    def area(self) -> int:
        """Number of object pixels."""
        return int(self.mask.sum())
