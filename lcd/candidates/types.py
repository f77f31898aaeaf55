"""Candidate types and the fixed feature layout the admission policy observes.

``FEATURES`` is the single place that names, orders and bounds the features;
``FEATURE_NAMES`` is its tuple of names (the columns of
:func:`lcd.candidates.feature_matrix`). Ground truth lives in a separate type,
:class:`CandidateTruth`, and never inside :class:`Candidate`.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np

__all__ = [
    "FEATURES",
    "FEATURE_NAMES",
    "NEUTRAL_FILTER_SCORE",
    "Candidate",
    "CandidateSet",
    "CandidateTruth",
    "FeatureSpec",
    "feature_index",
]

NEUTRAL_FILTER_SCORE = 0.5
"""``filter_score`` feature when no filter scorer was given (``has_filter_score`` is then 0)."""


@dataclass(frozen=True)
class FeatureSpec:
    """One column of the feature vector.

    Attributes:
        name: column name.
        low: smallest value the feature can take.
        high: largest value (``math.inf`` where it grows with the image size).
        meaning: one line on what it measures.
    """

    name: str
    low: float
    high: float
    meaning: str


_INF = math.inf

FEATURES: tuple[FeatureSpec, ...] = (
    # geometry (pixels of an (H, W) frame)
    FeatureSpec("area_px", 1.0, _INF, "component pixels (up to H*W)"),
    FeatureSpec("area_frac", 0.0, 1.0, "component pixels / (H*W)"),
    FeatureSpec("bbox_x", 0.0, 1.0, "bbox left edge x0 / W"),
    FeatureSpec("bbox_y", 0.0, 1.0, "bbox top edge y0 / H"),
    FeatureSpec("bbox_w", 0.0, 1.0, "bbox width / W"),
    FeatureSpec("bbox_h", 0.0, 1.0, "bbox height / H"),
    FeatureSpec("centroid_x", 0.0, 1.0, "(centroid x + 0.5) / W"),
    FeatureSpec("centroid_y", 0.0, 1.0, "(centroid y + 0.5) / H"),
    FeatureSpec("aspect_ratio", 0.0, _INF, "bbox width / bbox height (1/H .. W)"),
    FeatureSpec("fill_ratio", 0.0, 1.0, "area / bbox area"),
    FeatureSpec("border_dist", 0.0, 1.0, "bbox gap to the nearest image edge / ((min(H, W) - 1) / 2)"),
    # change probability
    FeatureSpec("prob_mean", 0.0, 1.0, "mean change probability over the component"),
    FeatureSpec("prob_max", 0.0, 1.0, "max change probability over the component"),
    FeatureSpec("prob_std", 0.0, 0.5, "std of the change probability over the component"),
    # object prior filter
    FeatureSpec("filter_score", 0.0, 1.0, "filter_scorer's realism score, 0.5 without a scorer"),
    FeatureSpec("has_filter_score", 0.0, 1.0, "1 if filter_score came from a scorer, else 0"),
    # alignment
    FeatureSpec("residual_global", 0.0, 1.0, "frame alignment residual / 255 (map: mean over valid)"),
    FeatureSpec("residual_component", 0.0, 1.0, "residual map / 255, mean over the component"),
    FeatureSpec("residual_ring", 0.0, 1.0, "residual map / 255, mean over the valid ring"),
    FeatureSpec("has_residual", 0.0, 1.0, "1 if a residual (scalar or map) was given"),
    FeatureSpec("has_residual_map", 0.0, 1.0, "1 if a per-pixel residual map was given"),
    FeatureSpec("invalid_ring_frac", 0.0, 1.0, "fraction of the ring's in-image pixels outside the warp"),
    # structure (Sobel gradients of grey / 255, magnitude / 4 clipped to [0, 1])
    FeatureSpec("edge_live", 0.0, 1.0, "mean live Sobel magnitude over the valid dilated bbox"),
    FeatureSpec("edge_ref", 0.0, 1.0, "mean reference Sobel magnitude over the valid dilated bbox"),
    FeatureSpec("edge_diff", -1.0, 1.0, "edge_live - edge_ref"),
    FeatureSpec("edge_change", 0.0, 1.0, "mean |live magnitude - reference magnitude| over the dilated bbox"),
    FeatureSpec(
        "grad_corr", -1.0, 1.0, "correlation of live and reference gradient fields (0 if one is flat)"
    ),
    # colour
    FeatureSpec("ref_contrast", 0.0, 1.0, "mean |live - ref| / 255 inside the mask (over channels)"),
    FeatureSpec("ring_contrast", 0.0, 1.0, "live: |mean colour in mask - mean colour in ring| / 255"),
    FeatureSpec("ring_contrast_ref", 0.0, 1.0, "the same contrast measured in the reference image"),
    FeatureSpec("log_brightness", -8.0, 8.0, "log2((live grey + 1) / (ref grey + 1)), means in the mask"),
    FeatureSpec("ratio_std", 0.0, 8.0, "std over the mask of the per-pixel log2 brightness ratio"),
    FeatureSpec("gain_residual", 0.0, 1.0, "mean |live - g * ref| / 255 in the mask, g least-squares gain"),
    FeatureSpec("chroma_change", 0.0, 1.0, "mean L1 change of chromaticity rgb / (r + g + b), halved"),
    # frame context
    FeatureSpec("n_components", 1.0, _INF, "components of at least min_area pixels in the frame"),
    FeatureSpec("frame_change_frac", 0.0, 1.0, "valid pixels above the threshold / valid pixels"),
)

FEATURE_NAMES: tuple[str, ...] = tuple(f.name for f in FEATURES)
"""Names of the feature vector's entries, in order."""

_INDEX = {name: i for i, name in enumerate(FEATURE_NAMES)}


def feature_index(name: str) -> int:
    """Column of feature ``name`` in a feature vector or matrix."""
    if name not in _INDEX:
        raise KeyError(f"unknown candidate feature {name!r}; known: {FEATURE_NAMES}")
    return _INDEX[name]


def _frozen_copy(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Candidate:
    """One connected component of a thresholded change map, with its features.

    Attributes:
        frame_id: id of the live frame it came from (caller's choice, e.g. a frame index).
        round_name: name of the round (drive) of that frame.
        index: rank in the frame's deterministic order (0 = highest score).
        label: cv2 component label (1..n, raster order of the first pixel).
        bbox: ``(x0, y0, w, h)`` pixels.
        mask: (h, w) bool, the component cropped to its bbox (read-only copy).
        features: (F,) float32 in ``FEATURE_NAMES`` order (read-only copy).
        image_shape: ``(H, W)`` of the frame.
    """

    frame_id: int | str | None
    round_name: str
    index: int
    label: int
    bbox: tuple[int, int, int, int]
    mask: np.ndarray
    features: np.ndarray
    image_shape: tuple[int, int]

    def __post_init__(self) -> None:
        x0, y0, w, h = self.bbox
        height, width = self.image_shape
        if w < 1 or h < 1 or x0 < 0 or y0 < 0 or x0 + w > width or y0 + h > height:
            raise ValueError(f"Candidate.bbox {self.bbox} does not fit the image {self.image_shape}")
        if self.mask.shape != (h, w) or self.mask.dtype != np.bool_ or not self.mask.any():
            raise ValueError(
                f"Candidate.mask must be a non-empty ({h}, {w}) bool array, got {self.mask.shape} {self.mask.dtype}"
            )
        if self.features.shape != (len(FEATURE_NAMES),) or self.features.dtype != np.float32:
            raise ValueError(
                f"Candidate.features must be ({len(FEATURE_NAMES)},) float32, "
                f"got {self.features.shape} {self.features.dtype}"
            )
        if not np.all(np.isfinite(self.features)):
            raise ValueError("Candidate.features must be finite")
        object.__setattr__(self, "mask", _frozen_copy(self.mask))
        object.__setattr__(self, "features", _frozen_copy(self.features))

    @property
    def area(self) -> int:
        """Component pixels."""
        return int(self.mask.sum())

    @property
    def confidence(self) -> float:
        """Mean change probability over the component."""
        return float(self.features[_INDEX["prob_mean"]])

    def feature(self, name: str) -> float:
        """The value of feature ``name``."""
        return float(self.features[feature_index(name)])

    def feature_dict(self) -> dict[str, float]:
        """All features by name."""
        return {name: float(v) for name, v in zip(FEATURE_NAMES, self.features)}

    def full_mask(self) -> np.ndarray:
        """(H, W) bool mask of the component in the whole frame."""
        x0, y0, w, h = self.bbox
        out = np.zeros(self.image_shape, bool)
        out[y0 : y0 + h, x0 : x0 + w] = self.mask
        return out


@dataclass(frozen=True)
class CandidateSet(Sequence[Candidate]):
    """The candidates of one frame, in order, plus what was left out and why.

    Behaves as a read-only sequence of :class:`Candidate` (``len``, indexing, iteration).

    Attributes:
        candidates: the kept candidates, ``index`` 0, 1, ... in order.
        n_components: components of at least ``min_area`` pixels (kept + ``n_dropped``).
        n_small: components left out for having fewer than ``min_area`` pixels.
        n_dropped: components left out by ``max_candidates`` (the lowest ranked).
        image_shape: ``(H, W)`` of the frame.
    """

    candidates: tuple[Candidate, ...]
    n_components: int
    n_small: int
    n_dropped: int
    image_shape: tuple[int, int]

    def __len__(self) -> int:
        return len(self.candidates)

    @overload
    def __getitem__(self, i: int) -> Candidate: ...

    @overload
    def __getitem__(self, i: slice) -> tuple[Candidate, ...]: ...

    def __getitem__(self, i: int | slice) -> Candidate | tuple[Candidate, ...]:
        return self.candidates[i]

    def __iter__(self) -> Iterator[Candidate]:
        return iter(self.candidates)


@dataclass(frozen=True)
class CandidateTruth:
    """How a candidate overlaps the ground-truth change (analysis and oracle policies only).

    Attributes:
        frame_id: the candidate's frame id.
        index: the candidate's index in its frame.
        precision: fraction of the candidate's pixels that are truly changed, in [0, 1].
        iou: intersection over union with the best-overlapping ground-truth component
            (8-connected), 0 if it overlaps none.
        gt_coverage: fraction of that ground-truth component the candidate covers, 0 if none.
        gt_label: label of that component in the frame's ground-truth labelling, 0 if none.
        is_real: ``precision >= real_precision`` (0.5 by default).
    """

    frame_id: int | str | None
    index: int
    precision: float
    iou: float
    gt_coverage: float
    gt_label: int
    is_real: bool
