"""Per-component feature computation (see ``FEATURES`` in :mod:`lcd.candidates.types`).

The frame-wide work (grey images, residual statistics) is done once in
:func:`frame_context`; :func:`component_features` then only touches the
component's bbox grown by ``ring_px`` pixels on each side (Sobel gradients are
computed on that crop, equal to the whole frame's). All functions are pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from lcd.candidates.types import FEATURE_NAMES, NEUTRAL_FILTER_SCORE, feature_index

__all__ = [
    "FrameContext",
    "Region",
    "component_features",
    "frame_context",
    "gradients",
    "make_region",
    "patch_gradients",
    "set_filter_scores",
]

_SOBEL_MAX = 4.0  # a 3x3 Sobel of a [0, 1] image reaches 4 per axis; magnitudes are divided by it
_FLAT = 1e-12  # gradient energy below this counts as a flat patch


@dataclass(frozen=True)
class FrameContext:
    """Frame-wide arrays shared by all components of one frame."""

    prob: np.ndarray  # (H, W) float32
    live: np.ndarray  # (H, W, 3) uint8
    ref: np.ndarray  # (H, W, 3) uint8
    valid: np.ndarray  # (H, W) bool
    grey_live: np.ndarray  # (H, W) float32, 0..255
    grey_ref: np.ndarray  # (H, W) float32, 0..255
    residual_map: np.ndarray | None  # (H, W) float32, 0..255, or None
    residual_global: float  # 0..255
    has_residual: bool
    n_components: int
    change_frac: float  # valid pixels above the threshold / valid pixels


@dataclass(frozen=True)
class Region:
    """One component inside its bbox grown by the ring width (a crop of the frame)."""

    rows: slice
    cols: slice
    mask: np.ndarray  # (h', w') bool, the component
    ring: np.ndarray  # (h', w') bool, dilated component minus the component (in-image pixels)
    bbox: tuple[int, int, int, int]  # x0, y0, w, h of the component
    centroid: tuple[float, float]  # x, y pixels


def gradients(grey: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(gx, gy, magnitude) of a 0..255 grey image: 3x3 Sobel of grey / 255, replicated border.

    The magnitude is divided by 4 (the most a 3x3 Sobel of a [0, 1] image reaches
    per axis) and clipped to [0, 1]. All three are (h, w) float32.
    """
    g = grey / np.float32(255.0)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, borderType=cv2.BORDER_REPLICATE)
    mag = np.minimum(np.sqrt(gx * gx + gy * gy) / np.float32(_SOBEL_MAX), np.float32(1.0))
    return gx, gy, mag


def patch_gradients(grey: np.ndarray, rows: slice, cols: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`gradients` of the whole frame, cropped to ``rows, cols``, at the cost of the crop.

    The crop is filtered with one extra pixel of context on each side (where the
    image has one), so the result equals cropping the whole frame's gradients.
    """
    height, width = grey.shape
    r0, c0 = max(0, rows.start - 1), max(0, cols.start - 1)
    r1, c1 = min(height, rows.stop + 1), min(width, cols.stop + 1)
    inner = (slice(rows.start - r0, rows.stop - r0), slice(cols.start - c0, cols.stop - c0))
    gx, gy, mag = gradients(grey[r0:r1, c0:c1])
    return gx[inner], gy[inner], mag[inner]


def frame_context(
    prob: np.ndarray,
    live: np.ndarray,
    ref: np.ndarray,
    valid: np.ndarray,
    residual: np.ndarray | float | None,
    n_components: int,
    n_above: int,
) -> FrameContext:
    """Precompute what every component's features need (inputs already checked)."""
    grey_live = cv2.cvtColor(live, cv2.COLOR_RGB2GRAY).astype(np.float32)
    grey_ref = cv2.cvtColor(ref, cv2.COLOR_RGB2GRAY).astype(np.float32)
    residual_map: np.ndarray | None = None
    if residual is None:
        residual_global = 0.0
    elif isinstance(residual, np.ndarray) and residual.ndim == 2:
        residual_map = residual.astype(np.float32, copy=False)
        residual_global = float(residual_map[valid].mean()) if valid.any() else 0.0
    else:
        residual_global = float(residual)
    n_valid = int(valid.sum())
    return FrameContext(
        prob, live, ref, valid, grey_live, grey_ref,
        residual_map, residual_global, residual is not None, n_components,
        n_above / n_valid if n_valid else 0.0,
    )  # fmt: skip


def make_region(
    labels: np.ndarray, label: int, stats: np.ndarray, centroid: np.ndarray, ring_px: int
) -> Region:
    """The component ``label`` and its ring, cropped to its bbox grown by ``ring_px``."""
    height, width = labels.shape
    x0, y0, w, h = (int(v) for v in stats[:4])
    rows = slice(max(0, y0 - ring_px), min(height, y0 + h + ring_px))
    cols = slice(max(0, x0 - ring_px), min(width, x0 + w + ring_px))
    mask = labels[rows, cols] == label
    kernel = np.ones((2 * ring_px + 1, 2 * ring_px + 1), np.uint8)
    ring = cv2.dilate(mask.view(np.uint8), kernel).astype(bool) & ~mask
    return Region(rows, cols, mask, ring, (x0, y0, w, h), (float(centroid[0]), float(centroid[1])))


def _mean(values: np.ndarray, default: float = 0.0) -> float:
    return float(values.mean()) if values.size else default


def _geometry(region: Region, height: int, width: int) -> dict[str, float]:
    x0, y0, w, h = region.bbox
    area = float(region.mask.sum())
    gap = min(x0, y0, width - x0 - w, height - y0 - h)
    half = max(1.0, (min(height, width) - 1) / 2.0)
    return {
        "area_px": area,
        "area_frac": area / (height * width),
        "bbox_x": x0 / width,
        "bbox_y": y0 / height,
        "bbox_w": w / width,
        "bbox_h": h / height,
        "centroid_x": (region.centroid[0] + 0.5) / width,
        "centroid_y": (region.centroid[1] + 0.5) / height,
        "aspect_ratio": w / h,
        "fill_ratio": area / (w * h),
        "border_dist": min(1.0, gap / half),
    }


def _probability(ctx: FrameContext, region: Region) -> dict[str, float]:
    p = ctx.prob[region.rows, region.cols][region.mask].astype(np.float64)
    return {"prob_mean": float(p.mean()), "prob_max": float(p.max()), "prob_std": float(p.std())}


def _alignment(ctx: FrameContext, region: Region, ring_valid: np.ndarray) -> dict[str, float]:
    glob = min(1.0, ctx.residual_global / 255.0)
    comp = ring = glob
    if ctx.residual_map is not None:
        crop = ctx.residual_map[region.rows, region.cols]
        comp = min(1.0, _mean(crop[region.mask]) / 255.0)
        ring = min(1.0, _mean(crop[ring_valid], comp * 255.0) / 255.0)
    valid = ctx.valid[region.rows, region.cols]
    n_ring = int(region.ring.sum())
    return {
        "residual_global": glob,
        "residual_component": comp,
        "residual_ring": ring,
        "has_residual": float(ctx.has_residual),
        "has_residual_map": float(ctx.residual_map is not None),
        "invalid_ring_frac": float((region.ring & ~valid).sum()) / n_ring if n_ring else 0.0,
    }


def _structure(ctx: FrameContext, region: Region) -> dict[str, float]:
    area = ctx.valid[region.rows, region.cols]  # the valid part of the dilated bbox
    gx_l, gy_l, m_l = patch_gradients(ctx.grey_live, region.rows, region.cols)
    gx_r, gy_r, m_r = patch_gradients(ctx.grey_ref, region.rows, region.cols)
    gx_l, gy_l, m_l = (a[area].astype(np.float64) for a in (gx_l, gy_l, m_l))  # (n,)
    gx_r, gy_r, m_r = (a[area].astype(np.float64) for a in (gx_r, gy_r, m_r))
    energy = float((gx_l * gx_l + gy_l * gy_l).sum()) * float((gx_r * gx_r + gy_r * gy_r).sum())
    corr = float((gx_l * gx_r + gy_l * gy_r).sum()) / np.sqrt(energy) if energy > _FLAT else 0.0
    edge_live, edge_ref = _mean(m_l), _mean(m_r)
    return {
        "edge_live": edge_live,
        "edge_ref": edge_ref,
        "edge_diff": edge_live - edge_ref,
        "edge_change": _mean(np.abs(m_l - m_r)),
        "grad_corr": float(np.clip(corr, -1.0, 1.0)),
    }


def _ring_contrast(image: np.ndarray, inside: np.ndarray, ring: np.ndarray) -> float:
    if not ring.any():
        return 0.0
    a = image[inside].astype(np.float64).mean(axis=0)
    b = image[ring].astype(np.float64).mean(axis=0)
    return float(np.abs(a - b).mean()) / 255.0


def _colour(ctx: FrameContext, region: Region, ring_valid: np.ndarray) -> dict[str, float]:
    live_crop, ref_crop = ctx.live[region.rows, region.cols], ctx.ref[region.rows, region.cols]
    lv = live_crop[region.mask].astype(np.float64)  # (n, 3)
    rf = ref_crop[region.mask].astype(np.float64)
    gl = ctx.grey_live[region.rows, region.cols][region.mask].astype(np.float64)  # (n,)
    gr = ctx.grey_ref[region.rows, region.cols][region.mask].astype(np.float64)
    log_ratio = np.log2((gl + 1.0) / (gr + 1.0))
    denom = float((rf * rf).sum())
    gain = float((lv * rf).sum()) / denom if denom > 0 else 0.0
    chroma_l = (lv + 1.0) / (lv.sum(axis=1, keepdims=True) + 3.0)
    chroma_r = (rf + 1.0) / (rf.sum(axis=1, keepdims=True) + 3.0)
    return {
        "ref_contrast": float(np.abs(lv - rf).mean()) / 255.0,
        "ring_contrast": _ring_contrast(live_crop, region.mask, ring_valid),
        "ring_contrast_ref": _ring_contrast(ref_crop, region.mask, ring_valid),
        "log_brightness": float(np.log2((gl.mean() + 1.0) / (gr.mean() + 1.0))),
        "ratio_std": float(log_ratio.std()),
        "gain_residual": min(1.0, float(np.abs(lv - gain * rf).mean()) / 255.0),
        "chroma_change": float(np.abs(chroma_l - chroma_r).sum(axis=1).mean()) / 2.0,
    }


def component_features(ctx: FrameContext, region: Region) -> np.ndarray:
    """The (F,) float32 feature vector of one component, ``filter_score`` neutral.

    Returns:
        Features in ``FEATURE_NAMES`` order; ``filter_score`` is ``NEUTRAL_FILTER_SCORE``
        and ``has_filter_score`` 0 (see :func:`set_filter_scores`).
    """
    height, width = ctx.prob.shape
    ring_valid = region.ring & ctx.valid[region.rows, region.cols]
    values: dict[str, float] = {}
    values.update(_geometry(region, height, width))
    values.update(_probability(ctx, region))
    values["filter_score"] = NEUTRAL_FILTER_SCORE
    values["has_filter_score"] = 0.0
    values.update(_alignment(ctx, region, ring_valid))
    values.update(_structure(ctx, region))
    values.update(_colour(ctx, region, ring_valid))
    values["n_components"] = float(ctx.n_components)
    values["frame_change_frac"] = ctx.change_frac
    return np.array([values[name] for name in FEATURE_NAMES], np.float32)


def set_filter_scores(features: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """A copy of the (N, F) ``features`` with ``filter_score`` = ``scores`` and the flag set."""
    out = features.copy()
    out[:, feature_index("filter_score")] = scores.astype(np.float32)
    out[:, feature_index("has_filter_score")] = 1.0
    return out
