"""The registration's configuration and result types."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["METHODS", "AlignConfig", "Alignment"]

_DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}

METHODS = ("homography", "ecc", "flow", "none")


@dataclass(frozen=True)
class AlignConfig:
    """Parameters of registration, its gates and its fallbacks."""

    orb_features: int = 1000  # keypoints per image
    detect_min_side: int = 240  # pixels; smaller images are upsampled for keypoint detection
    ratio: float = 0.8  # Lowe's ratio test threshold
    ransac_px: float = 3.0  # pixels; inlier reprojection threshold at the image's own scale
    ransac_iterations: int = 2000  # USAC iterations
    seed: int = 0  # USAC sampling seed (fixed, so results are reproducible)
    min_inliers: int = 10  # keypoint matches a homography must explain
    min_inlier_ratio: float = 0.3  # inliers / ratio-test matches
    min_inlier_spread: float = 0.05  # fraction of the image the inliers' convex hull must cover
    max_corner_shift: float = 0.25  # fraction of the image diagonal an image corner may move
    max_area_change: float = 1.5  # the warped image area may change by at most this factor
    ecc_motion: str = "homography"  # "affine" or "homography"
    ecc_levels: int = 3  # pyramid levels (coarsest side stays >= 16 pixels)
    ecc_iterations: int = 50  # per pyramid level
    ecc_eps: float = 1e-4  # convergence threshold on the warp update
    ecc_min_correlation: float = 0.6  # ECC's enhanced correlation coefficient gate
    flow_preset: str = "medium"  # DIS preset: "ultrafast", "fast" or "medium"
    polish: bool = True  # refine a keypoint homography with full-resolution ECC
    fallback: bool = True  # on failure try the next method; False: identity at once

    def __post_init__(self) -> None:
        if self.ecc_motion not in ("affine", "homography"):
            raise ValueError(f"ecc_motion must be 'affine' or 'homography', got {self.ecc_motion!r}")
        if self.flow_preset not in _DIS_PRESETS:
            raise ValueError(f"flow_preset must be one of {tuple(_DIS_PRESETS)}, got {self.flow_preset!r}")
        if not 0.0 < self.ratio <= 1.0:
            raise ValueError(f"ratio must be in (0, 1], got {self.ratio}")
        if not 0.0 <= self.min_inlier_ratio <= 1.0:
            raise ValueError(f"min_inlier_ratio must be in [0, 1], got {self.min_inlier_ratio}")
        if self.max_area_change < 1.0:
            raise ValueError(f"max_area_change must be >= 1, got {self.max_area_change}")
        for name in (
            "orb_features",
            "min_inliers",
            "ecc_levels",
            "ecc_iterations",
            "ransac_iterations",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class Alignment:
    """The live image registered to the reference, and how well.

    Attributes:
        warped: (H, W, 3) uint8 live image in the reference's frame.
        valid: (H, W) bool, False where the warp sampled outside the live image.
        homography: (3, 3) float64 live-to-reference map; the identity for
            ``"identity"`` and ``"none"``; None for ``"flow"``.
        method: the method that produced ``warped`` (see module docstring).
        inlier_ratio: keypoint inliers / ratio-test matches, 0.0 where the
            keypoint stage did not produce the result.
        residual: mean absolute difference (0..255, mean over channels) between
            ``ref`` and ``warped`` over valid pixels; 0.0 if none is valid.
        residual_map: (H, W) float32 per-pixel absolute difference (mean over
            channels), 0 on invalid pixels; a candidate feature for later stages.
        flow: (H, W, 2) float32 displacement (dx, dy) for ``"flow"``:
            ``warped(x) = live(x + flow(x))``; None otherwise.
        notes: why earlier stages were rejected, in the order tried.
    """

    warped: np.ndarray
    valid: np.ndarray
    homography: np.ndarray | None
    method: str
    inlier_ratio: float
    residual: float
    residual_map: np.ndarray
    flow: np.ndarray | None = None
    notes: tuple[str, ...] = ()


# ----------------------------------------------------------------------------- helpers
