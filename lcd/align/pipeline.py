"""The registration chain: keypoint homography, ECC, dense-flow refinement, each gated, with fallbacks
(the method is described in :mod:`lcd.align`)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from lcd.align.types import _DIS_PRESETS, METHODS, AlignConfig, Alignment
from lcd.images import check_image_pair

__all__ = ["align", "warp_mask"]


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def _corners(height: int, width: int) -> np.ndarray:
    return np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], np.float64)


def _sane(h: np.ndarray, height: int, width: int, config: AlignConfig) -> str | None:
    """None if ``h`` is a plausible live-to-reference warp, else why not."""
    if not np.all(np.isfinite(h)) or abs(h[2, 2]) < 1e-12:
        return "degenerate matrix"
    corners = _corners(height, width)
    moved = cv2.perspectiveTransform(corners[None], h)[0]
    shift = float(np.linalg.norm(moved - corners, axis=1).max())
    if shift > config.max_corner_shift * np.hypot(height, width):
        return f"corner moves {shift:.1f} px"
    if not cv2.isContourConvex(moved.astype(np.float32)):
        return "warp folds the image"
    area = abs(cv2.contourArea(moved.astype(np.float32))) / float((height - 1) * (width - 1))
    if not 1.0 / config.max_area_change <= area <= config.max_area_change:
        return f"area changes by {area:.2f}"
    return None


def _warp_homography(live: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    height, width = live.shape[:2]
    warped = cv2.warpPerspective(
        live, h, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )
    ones = np.full((height, width), 255, np.uint8)
    covered = cv2.warpPerspective(
        ones, h, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )
    return warped, covered == 255


@dataclass(frozen=True)
class _Candidate:
    """A warp under evaluation: its image, coverage and photometric residual."""

    h: np.ndarray
    warped: np.ndarray
    valid: np.ndarray
    diff: np.ndarray  # (H, W) float32 mean absolute difference over channels
    residual: float


def _diff(ref: np.ndarray, other: np.ndarray) -> np.ndarray:
    return np.abs(ref.astype(np.int16) - other.astype(np.int16)).mean(axis=2, dtype=np.float32)


def _evaluate(ref: np.ndarray, live: np.ndarray, h: np.ndarray) -> _Candidate:
    warped, valid = _warp_homography(live, h)
    diff = _diff(ref, warped)
    residual = float(diff[valid].mean()) if valid.any() else float("inf")
    return _Candidate(h, warped, valid, diff, residual)


def _beats_identity(candidate: _Candidate, identity_diff: np.ndarray) -> bool:
    """Whether the warp explains ``ref`` at least as well as no warp, on the pixels it covers."""
    return candidate.residual <= float(identity_diff[candidate.valid].mean())


def _finish(
    warped: np.ndarray,
    valid: np.ndarray,
    diff: np.ndarray,
    h: np.ndarray | None,
    method: str,
    notes: list[str],
    inlier_ratio: float = 0.0,
    flow: np.ndarray | None = None,
) -> Alignment:
    diff = np.where(valid, diff, np.float32(0.0))
    residual = float(diff[valid].mean()) if valid.any() else 0.0
    return Alignment(warped, valid, h, method, float(inlier_ratio), residual, diff, flow, tuple(notes))


# ----------------------------------------------------------------------------- keypoints


def _keypoint_homography(
    ref: np.ndarray, live: np.ndarray, config: AlignConfig
) -> tuple[np.ndarray | None, float, str]:
    """(homography or None, inlier ratio, reason when None)."""
    height, width = ref.shape[:2]
    scale = max(1.0, config.detect_min_side / min(height, width))
    g_ref, g_live = _grey(ref), _grey(live)
    if scale > 1.0:
        size = (round(width * scale), round(height * scale))
        g_ref = cv2.resize(g_ref, size, interpolation=cv2.INTER_CUBIC)
        g_live = cv2.resize(g_live, size, interpolation=cv2.INTER_CUBIC)
    orb = cv2.ORB.create(nfeatures=config.orb_features)
    kp_ref, des_ref = orb.detectAndCompute(g_ref, None)
    kp_live, des_live = orb.detectAndCompute(g_live, None)
    if des_ref is None or des_live is None or len(kp_ref) < 2 or len(kp_live) < 2:
        return None, 0.0, "too few keypoints"
    pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(des_live, des_ref, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < config.ratio * p[1].distance]
    if len(good) < max(config.min_inliers, 4):
        return None, 0.0, f"{len(good)} matches < {max(config.min_inliers, 4)}"
    src = np.array([kp_live[m.queryIdx].pt for m in good], np.float32) / scale
    dst = np.array([kp_ref[m.trainIdx].pt for m in good], np.float32) / scale
    params = cv2.UsacParams()
    params.threshold = config.ransac_px
    params.maxIterations = config.ransac_iterations
    params.randomGeneratorState = config.seed
    params.isParallel = False
    try:
        h, mask = cv2.findHomography(src, dst, params)
    except cv2.error as exc:
        return None, 0.0, f"homography estimation failed ({exc.code})"
    if h is None or mask is None:
        return None, 0.0, "no homography found"
    inliers = int(mask.sum())
    ratio = inliers / len(good)
    if inliers < config.min_inliers or ratio < config.min_inlier_ratio:
        return None, ratio, f"{inliers} inliers ({ratio:.2f} of matches)"
    hull = cv2.convexHull(src[mask.ravel().astype(bool)])
    spread = cv2.contourArea(hull) / float(height * width)
    if spread < config.min_inlier_spread:
        return None, ratio, f"inliers cover {spread:.2f} of the image"
    reason = _sane(h / h[2, 2], height, width, config)
    if reason:
        return None, ratio, f"implausible homography: {reason}"
    return h / h[2, 2], ratio, ""


# ----------------------------------------------------------------------------- ECC


def _ecc_levels(height: int, width: int, wanted: int) -> int:
    levels = 1
    while levels < wanted and min(height, width) >> levels >= 16:
        levels += 1
    return levels


def _ecc_homography(
    ref: np.ndarray,
    live: np.ndarray,
    config: AlignConfig,
    init: np.ndarray | None = None,
    motion_name: str | None = None,
    levels: int | None = None,
) -> tuple[np.ndarray | None, str]:
    """Live-to-reference homography from a coarse-to-fine ECC, or None and why.

    Args:
        ref: reference image.
        live: live image.
        config: gates and iteration limits.
        init: optional live-to-reference starting homography (identity if None).
        motion_name: "affine" or "homography"; ``config.ecc_motion`` if None.
        levels: pyramid levels; ``config.ecc_levels`` (capped by image size) if None.
    """
    height, width = ref.shape[:2]
    levels = _ecc_levels(height, width, config.ecc_levels if levels is None else levels)
    motion_name = config.ecc_motion if motion_name is None else motion_name
    motion = cv2.MOTION_AFFINE if motion_name == "affine" else cv2.MOTION_HOMOGRAPHY
    # ECC estimates the reference -> live map
    warp = np.eye(3, dtype=np.float32) if init is None else np.linalg.inv(init).astype(np.float32)
    warp /= warp[2, 2]
    pyr_ref, pyr_live = [_grey(ref)], [_grey(live)]
    for _ in range(levels - 1):
        pyr_ref.append(cv2.pyrDown(pyr_ref[-1]))
        pyr_live.append(cv2.pyrDown(pyr_live[-1]))
    criteria = (
        cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
        config.ecc_iterations,
        config.ecc_eps,
    )
    rho = 0.0
    for level in range(levels - 1, -1, -1):
        down = np.diag([2.0**-level, 2.0**-level, 1.0]).astype(np.float32)
        up = np.diag([2.0**level, 2.0**level, 1.0]).astype(np.float32)
        guess = down @ warp @ up
        guess = guess[:2] if motion == cv2.MOTION_AFFINE else guess
        try:
            rho, found = cv2.findTransformECC(  # type: ignore[call-overload]  # stubs refuse inputMask=None here
                pyr_ref[level], pyr_live[level], guess.copy(), motion, criteria, None, 3
            )
        except cv2.error:
            return None, f"ECC did not converge at level {level}"
        found = np.vstack([found, [0, 0, 1]]) if found.shape[0] == 2 else found
        warp = (up @ found @ down).astype(np.float32)
    if not np.isfinite(rho) or rho < config.ecc_min_correlation:
        return None, f"ECC correlation {rho:.2f} < {config.ecc_min_correlation}"
    try:
        h = np.linalg.inv(warp.astype(np.float64))
    except np.linalg.LinAlgError:
        return None, "ECC warp is singular"
    h = h / h[2, 2]
    reason = _sane(h, height, width, config)
    if reason:
        return None, f"implausible ECC warp: {reason}"
    return h, ""


def _polish(ref: np.ndarray, live: np.ndarray, h: np.ndarray, config: AlignConfig) -> np.ndarray | None:
    """A keypoint homography refined by full-resolution ECC (None if ECC fails or drifts).

    The refinement is dropped if any image corner moves by more than
    2 x ``ransac_px`` from the keypoint estimate.
    """
    height, width = ref.shape[:2]
    refined, _ = _ecc_homography(ref, live, config, init=h, motion_name="homography", levels=1)
    if refined is None:
        return None
    corners = _corners(height, width)[None]
    moved = cv2.perspectiveTransform(corners, refined) - cv2.perspectiveTransform(corners, h)
    if float(np.linalg.norm(moved[0], axis=1).max()) > 2.0 * config.ransac_px:
        return None
    return refined


# ----------------------------------------------------------------------------- flow


def _flow_refine(
    ref: np.ndarray, live: np.ndarray, h: np.ndarray, config: AlignConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense DIS refinement after the global warp ``h``: (warped, valid, displacement)."""
    height, width = ref.shape[:2]
    globally, _ = _warp_homography(live, h)
    dis = cv2.DISOpticalFlow.create(_DIS_PRESETS[config.flow_preset])
    # ref(x) ~ globally(x + step(x)); flow=None lets OpenCV allocate the output, which its stubs do not allow
    step = dis.calc(_grey(ref), _grey(globally), None)  # type: ignore[call-overload]  # flow=None: see above
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
    pts = np.dstack([xs + step[..., 0], ys + step[..., 1]]).reshape(1, -1, 2)
    src = cv2.perspectiveTransform(pts.astype(np.float64), np.linalg.inv(h))[0]
    map_x = src[:, 0].reshape(height, width).astype(np.float32)
    map_y = src[:, 1].reshape(height, width).astype(np.float32)
    warped = cv2.remap(live, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    valid = (map_x >= 0) & (map_x <= width - 1) & (map_y >= 0) & (map_y <= height - 1)
    displacement = np.dstack([map_x - xs, map_y - ys]).astype(np.float32)
    return warped, valid, displacement


# ----------------------------------------------------------------------------- stages


def _keypoint_stage(
    ref: np.ndarray,
    live: np.ndarray,
    identity_diff: np.ndarray,
    config: AlignConfig,
    notes: list[str],
) -> tuple[_Candidate | None, float]:
    """Keypoint homography, ECC-polished where that lowers the residual, or None."""
    h, ratio, reason = _keypoint_homography(ref, live, config)
    if h is None:
        notes.append(f"homography: {reason}")
        return None, 0.0
    candidate = _evaluate(ref, live, h)
    polished = _polish(ref, live, h, config) if config.polish else None
    if polished is not None:
        refined = _evaluate(ref, live, polished)
        if refined.residual <= candidate.residual:
            candidate = refined
    if not _beats_identity(candidate, identity_diff):
        notes.append("homography: warp does not lower the residual below identity")
        return None, 0.0
    return candidate, ratio


def _ecc_stage(
    ref: np.ndarray,
    live: np.ndarray,
    identity_diff: np.ndarray,
    config: AlignConfig,
    notes: list[str],
) -> _Candidate | None:
    """Coarse-to-fine ECC homography, or None."""
    h, reason = _ecc_homography(ref, live, config)
    if h is None:
        notes.append(f"ecc: {reason}")
        return None
    candidate = _evaluate(ref, live, h)
    if not _beats_identity(candidate, identity_diff):
        notes.append("ecc: warp does not lower the residual below identity")
        return None
    return candidate


# ----------------------------------------------------------------------------- public API


def align(
    ref: np.ndarray,
    live: np.ndarray,
    method: str = "homography",
    config: AlignConfig = AlignConfig(),  # noqa: B008 (frozen, immutable)
) -> Alignment:
    """Register ``live`` to ``ref``.

    Args:
        ref: (H, W, 3) uint8 reference image.
        live: (H, W, 3) uint8 live image of the same size.
        method: "homography", "ecc", "flow" or "none" (see module docstring).
        config: gates, fallbacks and method parameters.

    Returns:
        The ``Alignment``; its ``method`` names the stage that produced it.

    Raises:
        ValueError: on an unknown method, a non-uint8 or non-(H, W, 3) image,
            or images of different sizes.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    check_image_pair(ref, live)
    height, width = ref.shape[:2]
    all_valid = np.ones((height, width), dtype=bool)
    if method == "none":
        return _finish(live.copy(), all_valid, _diff(ref, live), np.eye(3), "none", [])
    identity_diff = _diff(ref, live)
    notes: list[str] = []
    chosen: _Candidate | None = None
    used, ratio = "identity", 0.0
    if method in ("homography", "flow"):
        chosen, ratio = _keypoint_stage(ref, live, identity_diff, config, notes)
        used = "homography"
    if chosen is None and (method == "ecc" or config.fallback):
        chosen, used = _ecc_stage(ref, live, identity_diff, config, notes), "ecc"
    if chosen is None:
        used, ratio = "identity", 0.0
    if method == "flow":
        h = np.eye(3) if chosen is None else chosen.h
        warped, valid, displacement = _flow_refine(ref, live, h, config)
        notes.append(f"flow refined a global {used} warp")
        return _finish(warped, valid, _diff(ref, warped), None, "flow", notes, ratio, displacement)
    if chosen is None:
        return _finish(live.copy(), all_valid, identity_diff, np.eye(3), "identity", notes)
    return _finish(chosen.warped, chosen.valid, chosen.diff, chosen.h, used, notes, ratio)


def warp_mask(alignment: Alignment, mask: np.ndarray) -> np.ndarray:
    """A live-frame (H, W) bool mask (e.g. ground-truth change) carried into the reference frame.

    Uses the alignment's own warp with nearest-neighbour sampling, so labels
    stay binary; pixels outside the warp are False (they are invalid anyway).
    """
    if mask.shape != alignment.valid.shape or mask.dtype != np.bool_:
        raise ValueError(f"mask must be {alignment.valid.shape} bool, got {mask.shape} {mask.dtype}")
    height, width = mask.shape
    src = mask.astype(np.uint8)
    if alignment.flow is not None:
        ys, xs = np.mgrid[0:height, 0:width].astype(np.float32)
        map_x, map_y = xs + alignment.flow[..., 0], ys + alignment.flow[..., 1]
        out = cv2.remap(src, map_x, map_y, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
    elif alignment.homography is None or np.array_equal(alignment.homography, np.eye(3)):
        out = src
    else:
        out = cv2.warpPerspective(
            src,
            alignment.homography,
            (width, height),
            flags=cv2.INTER_NEAREST,
            borderMode=cv2.BORDER_CONSTANT,
        )
    return (out > 0) & alignment.valid
