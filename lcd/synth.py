"""Copy-paste synthesis of training pairs for the change detector.

As in the paper, a training pair is a reference frame of the route (the
background) and a live copy of it with object priors pasted at random
positions, sizes and orientations; the pasted pixels are the change. On top
of that the live image can get a small affine jitter (so the detector learns
to tolerate residual misalignment) and a global photometric jitter (lighting
differs between drives).

Geometry of the labels:

- Objects are composited with an alpha map: alpha is the object's pixel
  coverage after resizing and rotation, binarised at 0.5 for hard edges or
  Gaussian-feathered for soft edges. A pixel is change where alpha >= 0.5, so
  faint feathered fringes (alpha < 0.5) blend into the live image without
  being labelled.
- The affine jitter warps the composited live image and its alpha map
  together, so ``change`` follows the live image. ``valid`` is False where the
  warped live image samples outside the original frame (the reference is
  always fully defined), and ``change`` is False there too.

Object size is the square root of the object's pixel area as a fraction of
the image height, so one config gives the same apparent sizes at 64x48,
128x96 and 640x480 (0.06 is a phone of about 29 px at 480 rows and 6 px at
96 rows).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from lcd.data.pairs import PairBatch
from lcd.priors.types import ObjectPrior

__all__ = ["SynthConfig", "make_sampler", "synthesize_batch", "synthesize_pair"]

Backgrounds = np.ndarray | Sequence[np.ndarray]
Sampler = Callable[[np.random.Generator, int], PairBatch]

CHANGE_ALPHA = 0.5  # alpha at or above which a pixel is labelled change


@dataclass(frozen=True)
class SynthConfig:
    """Parameters of copy-paste pair synthesis. Ranges are inclusive (low, high)."""

    objects_per_pair: tuple[int, int] = (1, 3)  # objects pasted on a positive pair
    negative_prob: float = 0.1  # probability of a pair with no object (empty mask)
    size_range: tuple[float, float] = (0.03, 0.15)  # sqrt(object area) / image height
    min_size_px: float = 2.0  # pixels; floor on sqrt(object area) at small images
    rotation_deg: float = 180.0  # degrees; object rotation drawn from [-r, r]
    hflip_prob: float = 0.5  # probability of mirroring an object left-right
    vflip_prob: float = 0.0  # probability of mirroring an object top-bottom
    feather_sigma: float = 0.0  # pixels; 0 = hard edges, > 0 = Gaussian-feathered alpha
    object_brightness: float = 0.2  # object gain drawn from [1 - b, 1 + b]
    object_contrast: float = 0.2  # object contrast factor drawn from [1 - c, 1 + c]
    object_saturation: float = 0.2  # object saturation factor drawn from [1 - s, 1 + s]
    object_hue_deg: float = 10.0  # degrees; object hue shift drawn from [-h, h]
    shift_px: float = 1.0  # pixels; live translation drawn from [-s, s] per axis
    jitter_rotation_deg: float = 0.5  # degrees; live rotation about the image centre
    jitter_scale: float = 0.005  # live scale drawn from [1 - j, 1 + j]
    live_brightness: float = 0.1  # live gain drawn from [1 - b, 1 + b]
    live_contrast: float = 0.1  # live contrast factor drawn from [1 - c, 1 + c]
    live_gamma: float = 0.1  # live gamma drawn from [1 - g, 1 + g]
    white_balance: float = 0.0  # live per-channel gain drawn from [1 - w, 1 + w] (colour temperature)
    noise_std: float = 0.0  # 8-bit levels; live read noise std drawn from [0, n] (independent of ref)

    def __post_init__(self) -> None:
        lo, hi = self.objects_per_pair
        if not 1 <= lo <= hi:
            raise ValueError(f"objects_per_pair must satisfy 1 <= low <= high, got {(lo, hi)}")
        s_lo, s_hi = self.size_range
        if not 0.0 < s_lo <= s_hi <= 1.0:
            raise ValueError(f"size_range must satisfy 0 < low <= high <= 1, got {(s_lo, s_hi)}")
        for name in ("negative_prob", "hflip_prob", "vflip_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("object_brightness", "object_contrast", "object_saturation", "jitter_scale"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        for name in ("live_brightness", "live_contrast", "live_gamma", "white_balance"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {getattr(self, name)}")
        for name in ("min_size_px", "rotation_deg", "feather_sigma", "object_hue_deg", "noise_std"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("shift_px", "jitter_rotation_deg"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")

    @property
    def has_geometric_jitter(self) -> bool:
        """Whether the live image is warped at all."""
        return self.shift_px > 0 or self.jitter_rotation_deg > 0 or self.jitter_scale > 0

    @property
    def has_photometric_jitter(self) -> bool:
        """Whether the live image's brightness, contrast or gamma is changed."""
        return (
            self.live_brightness > 0
            or self.live_contrast > 0
            or self.live_gamma > 0
            or self.white_balance > 0
        )

    @property
    def has_noise(self) -> bool:
        """Whether the live image gets read noise of its own."""
        return self.noise_std > 0


# ----------------------------------------------------------------------------- validation


def _check_background(background: np.ndarray, name: str = "background") -> None:
    if not isinstance(background, np.ndarray) or background.dtype != np.uint8:
        dtype = getattr(background, "dtype", type(background).__name__)
        raise ValueError(f"{name} must be a uint8 array, got {dtype}")
    if background.ndim != 3 or background.shape[2] != 3:
        raise ValueError(f"{name} must be (H, W, 3), got {background.shape}")
    if background.shape[0] < 2 or background.shape[1] < 2:
        raise ValueError(f"{name} must be at least 2x2 pixels, got {background.shape}")


def _check_priors(priors: Sequence[ObjectPrior]) -> None:
    if len(priors) == 0:
        raise ValueError("priors is empty: synthesis needs at least one ObjectPrior")
    for i, prior in enumerate(priors):
        if not isinstance(prior, ObjectPrior):
            raise ValueError(f"priors[{i}] must be an ObjectPrior, got {type(prior).__name__}")


def _as_background_list(backgrounds: Backgrounds) -> list[np.ndarray]:
    if isinstance(backgrounds, np.ndarray):
        if backgrounds.ndim != 4:
            raise ValueError(f"backgrounds must be (N, H, W, 3), got {backgrounds.shape}")
        items = list(backgrounds)
    else:
        items = list(backgrounds)
    if not items:
        raise ValueError("backgrounds is empty: synthesis needs at least one reference frame")
    for i, bg in enumerate(items):
        _check_background(bg, f"backgrounds[{i}]")
        if bg.shape != items[0].shape:
            raise ValueError(f"backgrounds must share one size, got {items[0].shape} and {bg.shape} at {i}")
    return items


# ----------------------------------------------------------------------------- objects


def _jitter_colour(
    rgb: np.ndarray, alpha: np.ndarray, rng: np.random.Generator, config: SynthConfig
) -> np.ndarray:
    """Brightness, contrast, saturation and hue jitter of a float RGB crop in [0, 1]."""
    gain = 1.0 + rng.uniform(-config.object_brightness, config.object_brightness)
    contrast = 1.0 + rng.uniform(-config.object_contrast, config.object_contrast)
    saturation = 1.0 + rng.uniform(-config.object_saturation, config.object_saturation)
    hue = rng.uniform(-config.object_hue_deg, config.object_hue_deg)
    weight = alpha[..., None]
    mean = float((rgb * weight).sum() / max(3.0 * float(alpha.sum()), 1e-6))
    out = (rgb - mean) * contrast + mean
    grey = out @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    out = grey[..., None] + (out - grey[..., None]) * saturation
    out = np.clip(out * gain, 0.0, 1.0).astype(np.float32)
    if hue != 0.0:
        hsv = cv2.cvtColor(out, cv2.COLOR_RGB2HSV)
        hsv[..., 0] = np.mod(hsv[..., 0] + hue, 360.0)
        out = np.clip(cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB), 0.0, 1.0)
    return out


def _render_object(
    prior: ObjectPrior,
    side_px: float,
    angle_deg: float,
    hflip: bool,
    vflip: bool,
    feather_sigma: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The prior resized so that sqrt(area) = side_px, flipped and rotated.

    Resampling runs on premultiplied colour (rgb * coverage, coverage), so the
    crop's non-object pixels never bleed into the object's edge colours; a
    feathered fringe takes its colour from the nearby object pixels.

    Returns:
        (rgb, alpha): float32 (h, w, 3) in [0, 1] and (h, w) in [0, 1], cropped
        to the support of alpha; None if the object vanished.
    """
    cover = prior.mask.astype(np.float32)
    layers = np.dstack([prior.rgb.astype(np.float32) / 255.0 * cover[..., None], cover])
    if hflip:
        layers = layers[:, ::-1]
    if vflip:
        layers = layers[::-1]
    scale = side_px / math.sqrt(prior.area)
    h, w = cover.shape
    new_w, new_h = max(1, round(w * scale)), max(1, round(h * scale))
    interp = cv2.INTER_AREA if scale < 1.0 else cv2.INTER_LINEAR
    layers = cv2.resize(np.ascontiguousarray(layers), (new_w, new_h), interpolation=interp)
    pad = int(math.ceil(3.0 * feather_sigma)) + 1
    if angle_deg != 0.0:  # room for any rotation: the canvas covers the diagonal
        pad += int(math.ceil(0.5 * (math.hypot(new_w, new_h) - min(new_w, new_h))))
    layers = cv2.copyMakeBorder(layers, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0.0)
    if angle_deg != 0.0:
        size = (layers.shape[1], layers.shape[0])
        centre = ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
        rot = cv2.getRotationMatrix2D(centre, angle_deg, 1.0)
        layers = cv2.warpAffine(layers, rot, size, flags=cv2.INTER_LINEAR)
    if feather_sigma > 0.0:
        blurred = cv2.GaussianBlur(layers, (0, 0), feather_sigma)
        alpha = blurred[..., 3]
        # colour of the object pixels, extended into the fringe by normalised blur
        colour = np.where(layers[..., 3:] > 1e-3, layers, blurred)
    else:
        alpha = (layers[..., 3] >= CHANGE_ALPHA).astype(np.float32)
        colour = layers
    support = np.argwhere(alpha > 1e-3)
    if support.size == 0 or not (alpha >= CHANGE_ALPHA).any():
        return None
    (y0, x0), (y1, x1) = support.min(axis=0), support.max(axis=0) + 1
    colour = colour[y0:y1, x0:x1]
    rgb = colour[..., :3] / np.maximum(colour[..., 3:], 1e-6)
    return np.clip(rgb, 0.0, 1.0).astype(np.float32), alpha[y0:y1, x0:x1]


def _paste_objects(
    background: np.ndarray,
    priors: Sequence[ObjectPrior],
    rng: np.random.Generator,
    config: SynthConfig,
    count: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Composite ``count`` random objects; returns uint8 live (H, W, 3) and float32 alpha (H, W).

    Only the object regions are computed in float; pixels where alpha is 0
    keep the background's exact values.
    """
    height, width = background.shape[:2]
    live = background.copy()
    alpha_all = np.zeros((height, width), dtype=np.float32)
    log_lo, log_hi = (math.log(s) for s in config.size_range)
    for _ in range(count):
        prior = priors[int(rng.integers(len(priors)))]
        side = max(math.exp(rng.uniform(log_lo, log_hi)) * height, config.min_size_px)
        angle = float(rng.uniform(-config.rotation_deg, config.rotation_deg))
        hflip = bool(rng.random() < config.hflip_prob)
        vflip = bool(rng.random() < config.vflip_prob)
        rendered = _render_object(prior, side, angle, hflip, vflip, config.feather_sigma)
        u_y, u_x = rng.random(2)
        if rendered is None:
            continue
        obj, alpha = rendered
        obj = _jitter_colour(obj, alpha, rng, config) * 255.0
        h, w = alpha.shape
        if h > height or w > width:  # a large object: keep its centre part
            oy, ox = max(0, (h - height) // 2), max(0, (w - width) // 2)
            obj, alpha = (
                obj[oy : oy + height, ox : ox + width],
                alpha[oy : oy + height, ox : ox + width],
            )
            h, w = alpha.shape
        y, x = int(u_y * (height - h + 1)), int(u_x * (width - w + 1))
        region = (slice(y, y + h), slice(x, x + w))
        a = alpha[..., None]
        blended = live[region].astype(np.float32) * (1.0 - a) + obj * a
        live[region] = np.clip(np.rint(blended), 0, 255).astype(np.uint8)
        alpha_all[region] = np.maximum(alpha_all[region], alpha)
    return live, alpha_all


# ----------------------------------------------------------------------------- live jitter


def _jitter_matrix(rng: np.random.Generator, config: SynthConfig, height: int, width: int) -> np.ndarray:
    """A 2x3 affine: rotation and scale about the image centre, then a shift."""
    dx, dy = rng.uniform(-config.shift_px, config.shift_px, size=2)
    angle = rng.uniform(-config.jitter_rotation_deg, config.jitter_rotation_deg)
    scale = 1.0 + rng.uniform(-config.jitter_scale, config.jitter_scale)
    centre = ((width - 1) / 2.0, (height - 1) / 2.0)
    matrix = cv2.getRotationMatrix2D(centre, float(angle), float(scale))
    matrix[:, 2] += (dx, dy)
    return matrix


def _warp_live(
    live: np.ndarray, alpha: np.ndarray, matrix: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    height, width = alpha.shape
    size = (width, height)
    live = cv2.warpAffine(live, matrix, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    if alpha.any():
        alpha = cv2.warpAffine(alpha, matrix, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    ones = np.full((height, width), 255, dtype=np.uint8)
    defined = cv2.warpAffine(
        ones, matrix, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0
    )
    return live, alpha, defined == 255


def _photometric(live: np.ndarray, rng: np.random.Generator, config: SynthConfig) -> np.ndarray:
    """Gamma, then contrast about mid-grey, then gain, as one 256-entry lookup table."""
    gain = 1.0 + rng.uniform(-config.live_brightness, config.live_brightness)
    contrast = 1.0 + rng.uniform(-config.live_contrast, config.live_contrast)
    gamma = 1.0 + rng.uniform(-config.live_gamma, config.live_gamma)
    levels = np.arange(256, dtype=np.float64) / 255.0
    curve = ((np.power(levels, gamma) - 0.5) * contrast + 0.5) * gain
    if config.white_balance > 0:  # one curve per channel: a colour-temperature shift
        wb = 1.0 + rng.uniform(-config.white_balance, config.white_balance, 3)
        table = np.clip(np.rint(curve[None, :, None] * wb[None, None, :] * 255.0), 0, 255).astype(np.uint8)
        return cv2.LUT(live, table)
    table = np.clip(np.rint(curve * 255.0), 0, 255).astype(np.uint8)
    return cv2.LUT(live, table)


def _noise(live: np.ndarray, rng: np.random.Generator, config: SynthConfig) -> np.ndarray:
    """Independent Gaussian read noise on the live image, std drawn from [0, noise_std] levels."""
    std = rng.uniform(0.0, config.noise_std)
    noisy = live.astype(np.float32) + rng.standard_normal(live.shape, dtype=np.float32) * np.float32(std)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------- public API


def synthesize_pair(
    background: np.ndarray,
    priors: Sequence[ObjectPrior],
    rng: np.random.Generator,
    config: SynthConfig = SynthConfig(),  # noqa: B008 (frozen, immutable)
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One synthetic training pair from a reference frame and a bank of priors.

    Args:
        background: (H, W, 3) uint8 reference frame; returned unchanged as ``ref``.
        priors: non-empty sequence of ``ObjectPrior`` to paste (drawn uniformly).
        rng: the only source of randomness; the same state gives the same pair.
        config: synthesis parameters.

    Returns:
        (ref, live, change, valid): (H, W, 3) uint8, (H, W, 3) uint8,
        (H, W) bool (alpha >= 0.5, inside ``valid``), (H, W) bool.

    Raises:
        ValueError: on a background that is not (H, W, 3) uint8 or an empty or
            ill-typed prior list.
    """
    _check_background(background)
    _check_priors(priors)
    live, change, valid = _synthesize(background, priors, rng, config)
    return background.copy(), live, change, valid


def _synthesize(
    background: np.ndarray,
    priors: Sequence[ObjectPrior],
    rng: np.random.Generator,
    config: SynthConfig,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(live, change, valid) of ``synthesize_pair``, without input checks."""
    height, width = background.shape[:2]
    negative = bool(rng.random() < config.negative_prob)
    low, high = config.objects_per_pair
    count = 0 if negative else int(rng.integers(low, high + 1))
    live, alpha = _paste_objects(background, priors, rng, config, count)
    valid = np.ones((height, width), dtype=bool)
    matrix = _jitter_matrix(rng, config, height, width)
    if config.has_geometric_jitter:
        live, alpha, valid = _warp_live(live, alpha, matrix)
    if config.has_photometric_jitter:
        live = _photometric(live, rng, config)
    if config.has_noise:
        live = _noise(live, rng, config)
    change = (alpha >= CHANGE_ALPHA) & valid
    return live, change, valid


def synthesize_batch(
    backgrounds: Backgrounds,
    priors: Sequence[ObjectPrior],
    rng: np.random.Generator,
    n: int,
    config: SynthConfig = SynthConfig(),  # noqa: B008 (frozen, immutable)
) -> PairBatch:
    """``n`` pairs, each on a background drawn uniformly from ``backgrounds``.

    Args:
        backgrounds: (N, H, W, 3) uint8 array or a sequence of (H, W, 3) uint8
            frames of one size.
        priors: non-empty sequence of ``ObjectPrior``.
        rng: the only source of randomness.
        n: number of pairs (>= 1).
        config: synthesis parameters.

    Returns:
        A ``PairBatch`` of ``n`` pairs.

    Raises:
        ValueError: on bad backgrounds or priors, or ``n < 1``.
    """
    return make_sampler(backgrounds, priors, config)(rng, n)


def make_sampler(
    backgrounds: Backgrounds,
    priors: Sequence[ObjectPrior],
    config: SynthConfig = SynthConfig(),  # noqa: B008 (frozen, immutable)
) -> Sampler:
    """A function ``(rng, n) -> PairBatch`` for the detector's training loop.

    The inputs are validated once here. The sampler keeps its own lists of
    frames and priors (adding to or removing from the caller's lists later
    does not change it), but not copies of the pixel arrays.
    """
    frames = _as_background_list(backgrounds)
    _check_priors(priors)
    bank = tuple(priors)

    def sample(rng: np.random.Generator, n: int) -> PairBatch:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        height, width = frames[0].shape[:2]
        ref = np.empty((n, height, width, 3), dtype=np.uint8)
        live = np.empty_like(ref)
        change = np.empty((n, height, width), dtype=bool)
        valid = np.empty_like(change)
        for i in range(n):
            ref[i] = frames[int(rng.integers(len(frames)))]
            live[i], change[i], valid[i] = _synthesize(ref[i], bank, rng, config)
        return PairBatch(ref, live, change, valid)

    return sample
