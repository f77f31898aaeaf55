"""Pixelwise precision, recall and F-score of change masks.

All functions are pure: bool arrays in, Python numbers out. Scores are
fractions in [0, 1]; reports and tables print them as points (100x), as the
paper does (``Scores.points()``).

Zero-denominator convention (no NaN is ever returned):

- precision = tp / (tp + fp), and 1 when nothing was predicted
  (tp + fp == 0): no false alarm was raised. This is the end point
  scikit-learn's ``precision_recall_curve`` uses (precision 1 at recall 0).
- recall = tp / (tp + fn), and 1 when there is no change (tp + fn == 0):
  nothing could be missed.
- F-score = 2 tp / (2 tp + fp + fn), and 1 when all three are 0. This
  equals the harmonic mean of precision and recall whenever that mean is
  defined, so F is 0 as soon as either precision or recall is 0: an image
  with change and no prediction scores P = 1, R = 0, F = 0; an image
  without change but with a prediction scores P = 0, R = 1, F = 0; an image
  with neither scores P = R = F = 1.

Repositories that add an epsilon to denominators (``tp / (tp + fp + eps)``)
report precision 0 instead of 1 for an empty prediction; F is the same
under both conventions except on images with neither change nor prediction,
which only matter for ``mean_image_scores``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Scores",
    "average_precision",
    "confusion",
    "f_score",
    "mean_image_scores",
    "pooled_scores",
    "scores_from_counts",
    "threshold",
]

MaskStack = np.ndarray | Sequence[np.ndarray]


@dataclass(frozen=True)
class Scores:
    """Precision, recall and F-score, each a fraction in [0, 1]; pixel average precision when scored
    from probabilities (threshold-free, :func:`average_precision`), else None."""

    precision: float  # fraction in [0, 1]
    recall: float  # fraction in [0, 1]
    f_score: float  # fraction in [0, 1]
    average_precision: float | None = None  # fraction in [0, 1]; None when scored from masks

    def points(self) -> tuple[float, float, float]:
        """(precision, recall, F) in points (100x), as reports print them."""
        return (100.0 * self.precision, 100.0 * self.recall, 100.0 * self.f_score)


def _check_mask(name: str, arr: np.ndarray) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.dtype != np.bool_:
        raise ValueError(
            f"{name} must be a bool array, got dtype {arr.dtype} "
            "(threshold probabilities with lcd.metrics.threshold or compare labels first)"
        )
    return arr


def confusion(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> tuple[int, int, int]:
    """Pixel counts (tp, fp, fn) of a predicted change mask against the truth.

    Args:
        pred: bool array of any shape (e.g. (H, W) or (B, H, W)), True = change.
        gt: bool array of the same shape, True = real change.
        valid: optional bool array of the same shape; pixels where it is False
            are left out of every count. None counts every pixel.

    Returns:
        (tp, fp, fn) as Python ints.

    Raises:
        ValueError: on a non-bool input or shapes that differ (no broadcasting).
    """
    pred = _check_mask("pred", pred)
    gt = _check_mask("gt", gt)
    if pred.shape != gt.shape:
        raise ValueError(f"pred and gt must have the same shape, got {pred.shape} and {gt.shape}")
    if valid is not None:
        valid = _check_mask("valid", valid)
        if valid.shape != pred.shape:
            raise ValueError(f"valid must have the shape of pred {pred.shape}, got {valid.shape}")
        pred = pred & valid
        gt = gt & valid
    tp = int(np.count_nonzero(pred & gt))
    fp = int(np.count_nonzero(pred & ~gt))
    fn = int(np.count_nonzero(~pred & gt))
    return tp, fp, fn


def scores_from_counts(tp: int, fp: int, fn: int) -> Scores:
    """Precision, recall and F from pixel counts, with the module's zero conventions.

    Args:
        tp: true positive pixels (>= 0).
        fp: false positive pixels (>= 0).
        fn: false negative pixels (>= 0).

    Returns:
        The scores; 0/0 gives 1 for precision, recall and F (see module docstring).

    Raises:
        ValueError: if a count is negative.
    """
    for name, value in (("tp", tp), ("fp", fp), ("fn", fn)):
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value}")
    precision = tp / (tp + fp) if tp + fp > 0 else 1.0
    recall = tp / (tp + fn) if tp + fn > 0 else 1.0
    denom = 2 * tp + fp + fn
    f = 2 * tp / denom if denom > 0 else 1.0
    return Scores(float(precision), float(recall), float(f))


def f_score(pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> float:
    """F-score of ``pred`` against ``gt`` with all pixels pooled (see ``confusion``)."""
    return scores_from_counts(*confusion(pred, gt, valid)).f_score


def _as_list(name: str, masks: MaskStack) -> list[np.ndarray]:
    if isinstance(masks, np.ndarray):
        if masks.ndim < 1:
            raise ValueError(f"{name} must be a stack of masks (N, ...), got a scalar")
        return list(masks)
    return [np.asarray(m) for m in masks]


def _per_image_counts(
    preds: MaskStack, gts: MaskStack, valids: MaskStack | None
) -> list[tuple[int, int, int]]:
    pred_list = _as_list("preds", preds)
    gt_list = _as_list("gts", gts)
    if len(pred_list) != len(gt_list):
        raise ValueError(f"preds and gts must hold as many images, got {len(pred_list)} and {len(gt_list)}")
    if not pred_list:
        raise ValueError("preds is empty: need at least one image to score")
    if valids is None:
        valid_list: list[np.ndarray | None] = [None] * len(pred_list)
    else:
        valid_list = list(_as_list("valids", valids))
        if len(valid_list) != len(pred_list):
            raise ValueError(
                f"valids must hold as many images as preds ({len(pred_list)}), got {len(valid_list)}"
            )
    return [confusion(p, g, v) for p, g, v in zip(pred_list, gt_list, valid_list, strict=True)]


def pooled_scores(preds: MaskStack, gts: MaskStack, valids: MaskStack | None = None) -> Scores:
    """Scores from counts summed over all images: the paper's headline number.

    Args:
        preds: (N, H, W) bool array or a sequence of N bool masks (sizes may differ).
        gts: the ground truth, same layout as ``preds``.
        valids: optional, same layout; False pixels are ignored.

    Returns:
        The scores of the pooled (tp, fp, fn).

    Raises:
        ValueError: on mismatched lengths or shapes, non-bool masks, or no images.
    """
    counts = np.array(_per_image_counts(preds, gts, valids), dtype=np.int64)
    tp, fp, fn = (int(c) for c in counts.sum(axis=0))
    return scores_from_counts(tp, fp, fn)


def mean_image_scores(preds: MaskStack, gts: MaskStack, valids: MaskStack | None = None) -> Scores:
    """Per-image precision, recall and F averaged over images.

    This is how many change-detection repositories report scores. Each mean
    is taken separately (the mean F is not the harmonic mean of the mean
    precision and mean recall). Images without change and without prediction
    count as 1 for all three (see the module docstring), so this number
    rewards quiet frames, which ``pooled_scores`` does not see.

    Args:
        preds: (N, H, W) bool array or a sequence of N bool masks.
        gts: the ground truth, same layout as ``preds``.
        valids: optional, same layout; False pixels are ignored.

    Returns:
        The mean scores.

    Raises:
        ValueError: on mismatched lengths or shapes, non-bool masks, or no images.
    """
    per_image = [scores_from_counts(*c) for c in _per_image_counts(preds, gts, valids)]
    return Scores(
        float(np.mean([s.precision for s in per_image])),
        float(np.mean([s.recall for s in per_image])),
        float(np.mean([s.f_score for s in per_image])),
    )


def threshold(prob: np.ndarray, t: float = 0.5) -> np.ndarray:
    """The change mask ``prob > t`` of a probability map (any shape).

    Args:
        prob: float array of change probabilities.
        t: threshold in [0, 1]; strictly greater values are change.

    Returns:
        A bool array of the shape of ``prob``.

    Raises:
        ValueError: if ``prob`` is not a float array or ``t`` is outside [0, 1].
    """
    prob = np.asarray(prob)
    if not np.issubdtype(prob.dtype, np.floating):
        raise ValueError(f"prob must be a float array, got dtype {prob.dtype}")
    if not 0.0 <= t <= 1.0:
        raise ValueError(f"t must be in [0, 1], got {t}")
    return prob > t


def average_precision(prob: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> float:
    """Pixel average precision of change probabilities: the area under the step precision-recall curve.

    AP = sum over distinct thresholds, highest first, of (R_n - R_{n-1}) P_n,
    pooled over every valid pixel of every image (scikit-learn's
    ``average_precision_score`` definition; tied scores form one threshold).
    It ranks pixels and ignores calibration, so a detector that fires less at
    0.5 but orders pixels well is not penalised. 1 when there is no change to
    find (nothing can be missed), as for recall.

    Raises:
        ValueError: on mismatched shapes, a non-float ``prob`` or non-bool masks.
    """
    prob = np.asarray(prob)
    if not np.issubdtype(prob.dtype, np.floating):
        raise ValueError(f"prob must be a float array, got dtype {prob.dtype}")
    gt = _check_mask("gt", gt)
    if gt.shape != prob.shape:
        raise ValueError(f"prob {prob.shape} and gt {gt.shape} differ in shape")
    keep = np.ones(prob.shape, bool) if valid is None else _check_mask("valid", valid)
    if keep.shape != prob.shape:
        raise ValueError(f"valid {keep.shape} and prob {prob.shape} differ in shape")
    scores, labels = prob[keep].astype(np.float64), gt[keep]
    positives = int(labels.sum())
    if positives == 0:
        return 1.0
    order = np.argsort(-scores, kind="stable")
    scores, labels = scores[order], labels[order]
    tp = np.cumsum(labels)
    last = np.r_[np.flatnonzero(np.diff(scores)), scores.size - 1]  # the last pixel of each distinct score
    tp = tp[last]
    precision = tp / (last + 1)
    recall = tp / positives
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))
