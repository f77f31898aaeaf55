"""Split a change-probability map into candidates, and turn candidates into priors."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from numbers import Real

import cv2
import numpy as np

from lcd.candidates.features import (
    Region,
    component_features,
    frame_context,
    make_region,
    set_filter_scores,
)
from lcd.candidates.types import FEATURE_NAMES, Candidate, CandidateSet, feature_index
from lcd.priors.types import ObjectPrior

__all__ = ["default_ring_px", "extract_candidates", "feature_matrix", "to_prior"]

FilterScorer = Callable[[list[ObjectPrior]], np.ndarray]


def default_ring_px(height: int, width: int) -> int:
    """Ring width used when ``ring_px`` is None: 2% of the shorter side, at least 2 pixels."""
    return max(2, round(0.02 * min(height, width)))


# ----------------------------------------------------------------------------- checks


def _check_image(name: str, img: np.ndarray, shape: tuple[int, int]) -> None:
    if not isinstance(img, np.ndarray) or img.dtype != np.uint8:
        raise ValueError(f"{name} must be a uint8 array, got {getattr(img, 'dtype', type(img).__name__)}")
    if img.shape != (*shape, 3):
        raise ValueError(f"{name} must be (H, W, 3) = {(*shape, 3)} to match prob, got {img.shape}")


def _check_prob(prob: np.ndarray) -> np.ndarray:
    if not isinstance(prob, np.ndarray) or prob.ndim != 2 or min(prob.shape) < 1:
        raise ValueError(
            f"prob must be a non-empty (H, W) array, got {getattr(prob, 'shape', type(prob).__name__)}"
        )
    if not np.issubdtype(prob.dtype, np.floating):
        raise ValueError(f"prob must be a float array of probabilities, got dtype {prob.dtype}")
    if not np.all(np.isfinite(prob)):
        raise ValueError(f"prob holds {int((~np.isfinite(prob)).sum())} NaN or infinite values")
    if prob.min() < 0.0 or prob.max() > 1.0:
        raise ValueError(f"prob must lie in [0, 1], got [{prob.min()}, {prob.max()}]")
    return prob.astype(np.float32, copy=False)


def _check_valid(valid: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    if valid is None:
        return np.ones(shape, bool)
    if not isinstance(valid, np.ndarray) or valid.dtype != np.bool_ or valid.shape != shape:
        raise ValueError(
            f"valid must be a {shape} bool array, got {getattr(valid, 'shape', None)} {getattr(valid, 'dtype', None)}"
        )
    return valid


def _check_residual(residual: np.ndarray | float | None, shape: tuple[int, int]) -> np.ndarray | float | None:
    if residual is None:
        return None
    if isinstance(residual, np.ndarray) and residual.ndim == 2:
        if residual.shape != shape or not np.issubdtype(residual.dtype, np.floating):
            raise ValueError(
                f"residual map must be a {shape} float array, got {residual.shape} {residual.dtype}"
            )
        if not np.all(np.isfinite(residual)) or residual.min() < 0:
            raise ValueError("residual map must be finite and non-negative (0..255 mean absolute difference)")
        return residual
    if isinstance(residual, np.ndarray) and residual.ndim == 0:
        residual = residual.item()
    if not isinstance(residual, Real) or isinstance(residual, bool):
        raise ValueError(f"residual must be None, a scalar or an (H, W) map, got {type(residual).__name__}")
    if not np.isfinite(residual) or residual < 0:  # type: ignore[call-overload]  # stubs lack numbers.Real; float() first would pass Fractions np refuses
        raise ValueError(f"residual must be finite and non-negative, got {residual}")
    return float(residual)


def _check_params(threshold: float, min_area: int, max_candidates: int | None, ring_px: int | None) -> None:
    if not 0.0 <= threshold < 1.0:
        raise ValueError(f"threshold must be in [0, 1), got {threshold}")
    if not isinstance(min_area, (int, np.integer)) or min_area < 1:
        raise ValueError(f"min_area must be an int >= 1 (pixels), got {min_area!r}")
    if max_candidates is not None and (
        not isinstance(max_candidates, (int, np.integer)) or max_candidates < 0
    ):
        raise ValueError(f"max_candidates must be None or an int >= 0, got {max_candidates!r}")
    if ring_px is not None and (not isinstance(ring_px, (int, np.integer)) or ring_px < 1):
        raise ValueError(f"ring_px must be None or an int >= 1 (pixels), got {ring_px!r}")


# ----------------------------------------------------------------------------- ordering


def _rank(labels: np.ndarray, stats: np.ndarray, prob: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Labels in ``keep`` sorted by (-max prob, -mean prob, -area, y0, x0, label)."""
    n = stats.shape[0]
    fg = labels > 0
    lab, p = labels[fg], prob[fg].astype(np.float64)
    pmax = np.zeros(n)
    np.maximum.at(pmax, lab, p)
    pmean = np.bincount(lab, weights=p, minlength=n) / np.maximum(stats[:, cv2.CC_STAT_AREA], 1)
    k = keep
    order = np.lexsort((k, stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_TOP], -stats[k, cv2.CC_STAT_AREA],
                        -pmean[k], -pmax[k]))  # fmt: skip
    return k[order]


def _score_filter(scorer: FilterScorer, priors: list[ObjectPrior]) -> np.ndarray:
    scores = np.asarray(scorer(priors), dtype=np.float64)
    if scores.shape != (len(priors),):
        raise ValueError(f"filter_scorer must return ({len(priors)},) scores, got shape {scores.shape}")
    if not np.all(np.isfinite(scores)) or scores.min() < 0.0 or scores.max() > 1.0:
        raise ValueError("filter_scorer must return finite scores in [0, 1]")
    return scores


# ----------------------------------------------------------------------------- public API


def extract_candidates(
    prob: np.ndarray,
    live: np.ndarray,
    ref: np.ndarray,
    valid: np.ndarray | None = None,
    *,
    threshold: float = 0.5,
    min_area: int = 1,
    residual: np.ndarray | float | None = None,
    frame_id: int | str | None = None,
    round_name: str = "",
    filter_scorer: FilterScorer | None = None,
    max_candidates: int | None = None,
    ring_px: int | None = None,
) -> CandidateSet:
    """The connected components of ``prob > threshold`` inside ``valid``, with features.

    Components are 8-connected (``cv2.connectedComponentsWithStats``) on
    ``(prob > threshold) & valid``, so invalid pixels never join a candidate.
    Components smaller than ``min_area`` are left out (counted in ``n_small``).
    The rest are ranked by descending max probability, then descending mean
    probability, descending area, bbox top edge y0, bbox left edge x0 and finally
    the cv2 label (raster order of the first pixel), a total order;
    ``max_candidates`` keeps the top of that ranking and counts the rest in
    ``n_dropped``.

    Args:
        prob: (H, W) float change probability in [0, 1] (float32 or float64).
        live: (H, W, 3) uint8 live image aligned to the reference.
        ref: (H, W, 3) uint8 reference image.
        valid: (H, W) bool, False outside the alignment warp; None: all valid.
        threshold: a pixel is a change where ``prob > threshold``.
        min_area: smallest kept component (pixels); the paper keeps every one (1).
        residual: alignment residual, 0..255: a scalar (``Alignment.residual``) or an
            (H, W) map (``Alignment.residual_map``); None if unknown.
        frame_id: id stored in each candidate (e.g. the frame's index in its round).
        round_name: round name stored in each candidate.
        filter_scorer: maps a list of priors (:func:`to_prior` of the kept candidates)
            to (N,) realism scores in [0, 1], e.g. ``PriorFilter.score``; None leaves
            ``filter_score`` at ``NEUTRAL_FILTER_SCORE`` with ``has_filter_score`` 0.
        max_candidates: keep at most this many (the top ranked); None keeps all.
        ring_px: width of the ring around a component and of the bbox margin for
            the edge features (pixels); None: :func:`default_ring_px`.

    Returns:
        A :class:`CandidateSet` (a sequence of :class:`Candidate`) with the counts of
        components left out.

    Raises:
        ValueError: on a wrong shape or dtype, NaN / out-of-range probabilities,
            bad parameters, or a filter scorer returning the wrong number of scores.
    """
    prob = _check_prob(prob)
    shape = (int(prob.shape[0]), int(prob.shape[1]))
    _check_image("live", live, shape)
    _check_image("ref", ref, shape)
    valid = _check_valid(valid, shape)
    residual = _check_residual(residual, shape)
    _check_params(threshold, min_area, max_candidates, ring_px)
    ring = default_ring_px(*shape) if ring_px is None else int(ring_px)

    binary = ((prob > threshold) & valid).view(np.uint8)
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(binary, connectivity=8, ltype=cv2.CV_32S)
    big = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_area)
    big = big[big > 0]  # label 0 is the background
    ranked = _rank(labels, stats, prob, big)
    kept = ranked if max_candidates is None else ranked[:max_candidates]

    ctx = frame_context(prob, live, ref, valid, residual, len(big), int(binary.sum()))
    regions = [make_region(labels, int(lab), stats[lab], centroids[lab], ring) for lab in kept]
    features = np.stack([component_features(ctx, r) for r in regions]) if regions else _empty_features()
    if filter_scorer is not None and regions:
        priors = [_prior(live, r.bbox, r.mask[_bbox_slices(r)], frame_id, round_name, i, float(f[_PMEAN]))
                  for i, (r, f) in enumerate(zip(regions, features))]  # fmt: skip
        features = set_filter_scores(features, _score_filter(filter_scorer, priors))
    candidates = tuple(
        Candidate(frame_id, round_name, i, int(lab), r.bbox, r.mask[_bbox_slices(r)], features[i], shape)
        for i, (lab, r) in enumerate(zip(kept, regions))
    )
    return CandidateSet(candidates, len(big), int(n - 1 - len(big)), len(ranked) - len(kept), shape)


_PMEAN = feature_index("prob_mean")
_PMAX = feature_index("prob_max")
_FILTER = feature_index("filter_score")
_HAS_FILTER = feature_index("has_filter_score")


def _empty_features() -> np.ndarray:
    return np.zeros((0, len(FEATURE_NAMES)), np.float32)


def _bbox_slices(region: Region) -> tuple[slice, slice]:
    """The component's bbox inside its region crop."""
    x0, y0, w, h = region.bbox
    r0, c0 = y0 - region.rows.start, x0 - region.cols.start
    return slice(r0, r0 + h), slice(c0, c0 + w)


def _prior(
    live: np.ndarray,
    bbox: tuple[int, int, int, int],
    mask: np.ndarray,
    frame_id: int | str | None,
    round_name: str,
    index: int,
    confidence: float,
    prob_max: float | None = None,
    filter_score: float | None = None,
) -> ObjectPrior:
    x0, y0, w, h = bbox
    meta = {"frame_id": frame_id, "round": round_name, "index": index, "bbox": [x0, y0, w, h],
            "confidence": confidence}  # fmt: skip
    if prob_max is not None:
        meta["prob_max"] = prob_max
    rgb = np.ascontiguousarray(live[y0 : y0 + h, x0 : x0 + w])
    return ObjectPrior(rgb, np.array(mask, bool), "unknown", "detected", filter_score, meta)


def to_prior(candidate: Candidate, live: np.ndarray) -> ObjectPrior:
    """The candidate as an object prior: the live frame's pixels in its bbox, and its mask.

    Args:
        candidate: a candidate of ``live``.
        live: (H, W, 3) uint8, the aligned live image the candidate was extracted from.

    Returns:
        An ``ObjectPrior`` with source "detected", category "unknown", ``filter_score``
        from the candidate if it was scored, and meta ``frame_id``, ``round``, ``index``,
        ``bbox`` ([x0, y0, w, h]), ``confidence`` (mean probability) and ``prob_max``.
    """
    _check_image("live", live, candidate.image_shape)
    f = candidate.features
    score = float(f[_FILTER]) if f[_HAS_FILTER] > 0 else None
    return _prior(live, candidate.bbox, candidate.mask, candidate.frame_id, candidate.round_name,
                  candidate.index, float(f[_PMEAN]), float(f[_PMAX]), score)  # fmt: skip


def feature_matrix(candidates: Sequence[Candidate]) -> np.ndarray:
    """(N, F) float32 features of ``candidates``, rows in order, columns ``FEATURE_NAMES``."""
    if len(candidates) == 0:
        return _empty_features()
    return np.stack([c.features for c in candidates]).astype(np.float32, copy=False)
