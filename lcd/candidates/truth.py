"""Ground-truth overlap of candidates: for analysis and oracle policies, never a policy's input."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from lcd.candidates.types import Candidate, CandidateTruth

__all__ = ["candidate_truth"]


def _gt_labels(gt_mask: np.ndarray, valid: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """8-connected labels of the (valid) ground truth and each label's area."""
    if not isinstance(gt_mask, np.ndarray) or gt_mask.ndim != 2 or gt_mask.dtype != np.bool_:
        raise ValueError(
            f"gt_mask must be an (H, W) bool array, got {getattr(gt_mask, 'shape', None)} "
            f"{getattr(gt_mask, 'dtype', None)}"
        )
    truth = gt_mask
    if valid is not None:
        if not isinstance(valid, np.ndarray) or valid.shape != gt_mask.shape or valid.dtype != np.bool_:
            raise ValueError(f"valid must be a {gt_mask.shape} bool array like gt_mask")
        truth = gt_mask & valid
    _, labels, stats, _ = cv2.connectedComponentsWithStats(truth.view(np.uint8), connectivity=8,
                                                           ltype=cv2.CV_32S)  # fmt: skip
    return labels, stats[:, cv2.CC_STAT_AREA]


def _one(c: Candidate, labels: np.ndarray, areas: np.ndarray, real_precision: float) -> CandidateTruth:
    x0, y0, w, h = c.bbox
    hit = labels[y0 : y0 + h, x0 : x0 + w][c.mask]  # gt label under each candidate pixel
    area = hit.size
    counts = np.bincount(hit, minlength=len(areas))
    precision = float(area - counts[0]) / area
    counts[0] = 0
    best, iou, coverage = 0, 0.0, 0.0
    if counts.any():
        overlap = counts.astype(np.float64)
        ious = overlap / (area + areas - overlap)
        best = int(np.argmax(ious))  # ties: the lowest label
        iou, coverage = float(ious[best]), float(overlap[best] / areas[best])
    return CandidateTruth(c.frame_id, c.index, precision, iou, coverage, best, precision >= real_precision)


def candidate_truth(
    candidates: Sequence[Candidate],
    gt_mask: np.ndarray,
    valid: np.ndarray | None = None,
    *,
    real_precision: float = 0.5,
) -> list[CandidateTruth]:
    """How each candidate of one frame overlaps that frame's true change.

    Args:
        candidates: candidates of one frame (all of one ``image_shape``).
        gt_mask: (H, W) bool true change mask of that frame, in the same (aligned,
            reference) pixel frame as the candidates: a simulator's mask is in the
            live camera's pixels, so warp it with the alignment first.
        valid: optional (H, W) bool; true change outside it is ignored (it cannot
            be detected), so ground-truth components are cut to the valid pixels.
        real_precision: a candidate ``is_real`` when at least this fraction of its
            pixels is truly changed.

    Returns:
        One :class:`CandidateTruth` per candidate, in order. ``precision`` is over
        the candidate's pixels (all valid by construction); ``iou`` and
        ``gt_coverage`` are against the 8-connected ground-truth component with the
        highest IoU (0 and label 0 where it overlaps none).

    Raises:
        ValueError: on a non-bool or wrongly shaped mask, or a candidate of another size.
    """
    if not 0.0 < real_precision <= 1.0:
        raise ValueError(f"real_precision must be in (0, 1], got {real_precision}")
    labels, areas = _gt_labels(gt_mask, valid)
    for c in candidates:
        if c.image_shape != gt_mask.shape:
            raise ValueError(
                f"candidate {c.index} is from a {c.image_shape} frame, gt_mask is {gt_mask.shape}"
            )
    return [_one(c, labels, areas, real_precision) for c in candidates]
