"""The five cut-out defects of COCO-like priors, as pure functions on (rgb, mask).

Each function takes an (h, w, 3) uint8 crop, its (h, w) bool mask, a generator
and the strengths it needs, and returns a new crop, a new non-empty mask (both
freshly allocated: the inputs are never written) and the parameters it drew
(JSON-native, for ``meta["defect_params"]``). :mod:`lcd.priors.defects` decides
which prior gets which defect.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from lcd.priors.edges import mask_box

__all__ = ["background_bleed", "coarse_polygon", "occluded", "truncated", "wrong_scale"]

Defected = tuple[np.ndarray, np.ndarray, dict[str, Any]]
_SIDES = ("top", "bottom", "left", "right")


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1])) if bounds[1] > bounds[0] else float(bounds[0])


def _box_diagonal(mask: np.ndarray) -> float:
    y0, y1, x0, x1 = mask_box(mask)
    return float(np.hypot(y1 - y0, x1 - x0))


def coarse_polygon(
    rgb: np.ndarray, mask: np.ndarray, rng: np.random.Generator, tolerance: tuple[float, float], jitter: float
) -> Defected:
    """The mask replaced by a filled coarse polygon of its outline (an annotator's clicks).

    Every outer contour is simplified with ``cv2.approxPolyDP`` at a tolerance of
    ``tolerance`` (drawn from the range) times the mask box's diagonal, its vertices
    moved by Gaussian noise of ``jitter`` pixels, and filled: thin parts and concave
    edges are cut, background between vertices bleeds in, holes are filled. The rgb
    is unchanged (copied).
    """
    tol = _uniform(rng, tolerance)
    eps = tol * _box_diagonal(mask)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    h, w = mask.shape
    polygons, vertices = [], 0
    for contour in contours:
        approx = cv2.approxPolyDP(contour, eps, True).reshape(-1, 2).astype(np.float64)
        approx += rng.normal(0.0, jitter, approx.shape) if jitter > 0 else 0.0
        approx[:, 0] = np.clip(approx[:, 0], 0, w - 1)
        approx[:, 1] = np.clip(approx[:, 1], 0, h - 1)
        polygons.append(np.round(approx * 16).astype(np.int32))  # 4 fractional bits (shift=4)
        vertices += len(approx)
    out = np.zeros((h, w), np.uint8)
    cv2.fillPoly(out, polygons, 1, lineType=cv2.LINE_8, shift=4)
    if not out.any():  # degenerate polygons (a sliver): keep their outline
        cv2.polylines(out, polygons, True, 1, lineType=cv2.LINE_8, shift=4)
    return rgb.copy(), out.astype(bool), {"tolerance": tol, "epsilon_px": eps, "vertices": vertices}


def background_bleed(
    rgb: np.ndarray,
    mask: np.ndarray,
    rng: np.random.Generator,
    pixels: tuple[int, int],
    background: tuple[int, int, int],
) -> Defected:
    """The mask dilated by ``r`` pixels (drawn from ``pixels``), the rgb left as it was.

    The ring of background around the object enters the mask, as in a loose
    annotation; the crop is padded by ``r`` on every side with ``background`` so
    that the ring fits inside it.
    """
    r = int(rng.integers(pixels[0], pixels[1] + 1))
    padded = cv2.copyMakeBorder(rgb, r, r, r, r, cv2.BORDER_CONSTANT, value=tuple(int(c) for c in background))
    grown = np.pad(mask, r).astype(np.uint8)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return padded, cv2.dilate(grown, kernel).astype(bool), {"pixels": r}


def truncated(
    rgb: np.ndarray, mask: np.ndarray, rng: np.random.Generator, fraction: tuple[float, float]
) -> Defected:
    """One side of the object cut off, as by a frame border or a crop of the annotation.

    A share ``f`` (drawn from ``fraction``, below 1) of the mask box's extent is
    removed from a random side, crop and mask together; the object then touches
    the crop's edge there.
    """
    side = _SIDES[int(rng.integers(len(_SIDES)))]
    f = _uniform(rng, fraction)
    y0, y1, x0, x1 = mask_box(mask)
    extent = (y1 - y0) if side in ("top", "bottom") else (x1 - x0)
    cut = min(max(1, round(f * extent)), extent - 1) if extent > 1 else 0
    rows, cols = slice(None), slice(None)
    if side == "top":
        rows = slice(y0 + cut, None)
    elif side == "bottom":
        rows = slice(None, y1 - cut)
    elif side == "left":
        cols = slice(x0 + cut, None)
    else:
        cols = slice(None, x1 - cut)
    return rgb[rows, cols].copy(), mask[rows, cols].copy(), {"side": side, "fraction": f, "cut_px": cut}


def occluder_texture(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """An (h, w, 3) uint8 surface: a random colour with stripes at a random angle and noise."""
    h, w = shape
    base = rng.uniform(20, 235, 3)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    angle, period = rng.uniform(0, np.pi), rng.uniform(3.0, 12.0)
    stripes = np.sin(2 * np.pi * (xx * np.cos(angle) + yy * np.sin(angle)) / period)
    contrast = rng.uniform(5, 45)
    tex = base[None, None, :] + contrast * stripes[:, :, None] + rng.normal(0, 6, (h, w, 1))
    return np.clip(np.round(tex), 0, 255).astype(np.uint8)


def _ellipse(
    shape: tuple[int, int], centre: np.ndarray, radii: tuple[float, float], angle: float
) -> np.ndarray:
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    dx, dy = xx - centre[0], yy - centre[1]
    u = dx * np.cos(angle) + dy * np.sin(angle)
    v = -dx * np.sin(angle) + dy * np.cos(angle)
    return (u / radii[0]) ** 2 + (v / radii[1]) ** 2 <= 1.0


def _place_occluder(mask: np.ndarray, rng: np.random.Generator, target: float) -> tuple[np.ndarray, float]:
    """An elliptical occluder entering from a random direction, covering about ``target`` of the mask."""
    ys, xs = np.nonzero(mask)
    centroid = np.array([xs.mean(), ys.mean()])
    diag = _box_diagonal(mask)
    direction = rng.uniform(0, 2 * np.pi)
    d = np.array([np.cos(direction), np.sin(direction)])
    radii = (max(2.0, rng.uniform(0.5, 0.9) * diag), max(2.0, rng.uniform(0.3, 0.7) * diag))
    angle = rng.uniform(0, np.pi)
    area = float(mask.sum())
    near, far = 0.0, diag + max(radii)  # centre distance from the centroid: coverage falls with it
    best, best_cover = np.zeros_like(mask), 0.0
    for _ in range(14):
        t = 0.5 * (near + far)
        occ = _ellipse(mask.shape, centroid + t * d, radii, angle)
        cover = float((occ & mask).sum()) / area
        if cover > target:
            near = t
        else:
            far = t
            if cover > best_cover or not best.any():
                best, best_cover = occ, cover
    return best, best_cover


def occluded(
    rgb: np.ndarray,
    mask: np.ndarray,
    rng: np.random.Generator,
    fraction: tuple[float, float],
    in_mask: float,
) -> Defected:
    """Part of the object covered by another textured surface.

    An ellipse entering from a random direction covers about a share ``f`` (drawn
    from ``fraction``) of the object; its pixels in the crop show a striped, noisy
    texture. With probability ``in_mask`` the covered pixels stay in the mask (the
    occluder's pixels pasted with the object, as some COCO masks of occluded objects
    are drawn); otherwise they leave it (the visible part only).
    """
    target = _uniform(rng, fraction)
    keep = bool(rng.random() < in_mask)
    occ, cover = _place_occluder(mask, rng, target)
    out = rgb.copy()
    out[occ] = occluder_texture(mask.shape, rng)[occ]
    new_mask = mask.copy() if keep else mask & ~occ
    if not new_mask.any():  # cannot happen with target < 1, kept as a guard
        new_mask = mask.copy()
    return out, new_mask, {"target": target, "covered": cover, "in_mask": keep}


def wrong_scale(
    rgb: np.ndarray,
    mask: np.ndarray,
    rng: np.random.Generator,
    factor: tuple[float, float],
    aspect: float,
    blocky: float,
    background: tuple[int, int, int],
) -> Defected:
    """A small crop blown up: detail lost, aspect wrong, blur or blockiness.

    The crop, padded with ``background`` so that the object keeps a margin, is shrunk
    by ``s`` (log-uniform in ``factor``; at least 4 pixels a side) with area averaging,
    then enlarged back to its area with the aspect ratio multiplied by ``a``
    (log-uniform in ``[1/aspect, aspect]``), by nearest-neighbour interpolation
    (blocky, with probability ``blocky``) or bilinear (blurred), and cut to the new
    mask's box plus 2 pixels.
    """
    s = float(np.exp(rng.uniform(np.log(factor[0]), np.log(factor[1]))))
    a = float(np.exp(rng.uniform(-np.log(aspect), np.log(aspect)))) if aspect > 1 else 1.0
    nearest = bool(rng.random() < blocky)
    pad = int(np.ceil(2 / s))  # two pixels of the small image: no spurs where the object met the border
    rgb = cv2.copyMakeBorder(
        rgb, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=tuple(int(c) for c in background)
    )
    h, w = rgb.shape[:2]
    small = (max(4, round(w * s)), max(4, round(h * s)))  # cv2 sizes are (width, height)
    rgb_s = cv2.resize(rgb, small, interpolation=cv2.INTER_AREA)
    mask_s = cv2.resize(np.pad(mask, pad).astype(np.float32), small, interpolation=cv2.INTER_AREA)
    big = (max(1, round(w / np.sqrt(a))), max(1, round(h * np.sqrt(a))))
    interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
    rgb_b = cv2.resize(rgb_s, big, interpolation=interp)
    mask_f = cv2.resize(mask_s, big, interpolation=interp)
    mask_b = mask_f >= 0.5
    if not mask_b.any():  # a thin object averaged away: keep every pixel it touched
        mask_b = mask_f > 0
    if not mask_b.any():
        mask_b[np.unravel_index(int(np.argmax(mask_f)), mask_f.shape)] = True
    y0, y1, x0, x1 = mask_box(mask_b)
    box = (slice(max(0, y0 - 2), y1 + 2), slice(max(0, x0 - 2), x1 + 2))
    params = {"factor": s, "aspect": a, "interpolation": "nearest" if nearest else "linear"}
    return rgb_b[box].copy(), mask_b[box].copy(), params
