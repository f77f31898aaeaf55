"""Training and evaluation pairs for the change detector, as plain arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PairBatch:
    """A batch of (reference, live) image pairs with their change labels.

    Attributes:
        ref: (B, H, W, 3) uint8 reference images.
        live: (B, H, W, 3) uint8 live images (aligned to ``ref`` where alignment ran).
        change: (B, H, W) bool, True where the live image shows a change.
        valid: (B, H, W) bool, False on pixels to ignore in losses and metrics
            (outside the alignment warp).
    """

    ref: np.ndarray
    live: np.ndarray
    change: np.ndarray
    valid: np.ndarray

    def __post_init__(self) -> None:
        if self.ref.ndim != 4 or self.ref.shape[-1] != 3 or self.ref.dtype != np.uint8:
            raise ValueError(
                f"PairBatch.ref must be (B, H, W, 3) uint8, got {self.ref.shape} {self.ref.dtype}"
            )
        if self.live.shape != self.ref.shape or self.live.dtype != np.uint8:
            raise ValueError(
                f"PairBatch.live must match ref {self.ref.shape} uint8, got {self.live.shape} {self.live.dtype}"
            )
        for name in ("change", "valid"):
            arr = getattr(self, name)
            if arr.shape != self.ref.shape[:3] or arr.dtype != np.bool_:
                raise ValueError(
                    f"PairBatch.{name} must be (B, H, W) bool matching ref {self.ref.shape[:3]}, "
                    f"got {arr.shape} {arr.dtype}"
                )

    def __len__(self) -> int:
        return int(self.ref.shape[0])

    def subset(self, index: np.ndarray | slice) -> PairBatch:
        """The pairs selected by ``index`` (an index array or a slice)."""
        return PairBatch(self.ref[index], self.live[index], self.change[index], self.valid[index])

    @staticmethod
    def concat(batches: list[PairBatch]) -> PairBatch:
        """All pairs of ``batches`` in one batch (they must share H and W)."""
        if not batches:
            raise ValueError("PairBatch.concat needs at least one batch")
        return PairBatch(
            np.concatenate([b.ref for b in batches]),
            np.concatenate([b.live for b in batches]),
            np.concatenate([b.change for b in batches]),
            np.concatenate([b.valid for b in batches]),
        )
