"""Detector configuration: one frozen dataclass, three presets, a stable hash.

Correlation displacements are in feature-map pixels of their level. The paper
preset keeps CSCD-Net's values (max displacement 20, stride 2, at 1/8 and 1/2
resolution). Smaller presets keep the same reach as a fraction of the image
width (coarse: 20 * 8 / 640 = 25 %; fine: 20 * 2 / 640 = 6.25 %), rounded to
whole feature pixels; the coarse level then uses stride 1 (its grid would be
too sparse otherwise), the fine level keeps stride 2 where the reach allows,
because the fine cost volume is the largest tensor of the network.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from typing import Any

from lcd.presets import PRESET_NAMES, preset_fields

__all__ = [
    "ARCHITECTURE_FIELDS",
    "PRESETS",
    "DetectorConfig",
    "config_hash",
    "detector_config",
    "differing_fields",
]

_LOSSES = ("bce_dice", "focal")
_DECODER_FINE = ("convs", "corr_readout")
_CACHE_DTYPES = ("float16", "float32")
_GEN1_SCHEDULES = ("constant", "cosine")
# fields added after checkpoints existed: left out of to_dict (and so of the hash) at these values
_LEGACY_DEFAULTS: dict[str, Any] = {
    "decoder_fine": "convs",
    "gen1_lr": None,
    "gen1_schedule": "constant",
    "gen1_warmup": 0.0,
}


@dataclass(frozen=True)
class DetectorConfig:
    """Everything that determines a change detector and its training."""

    preset: str = "tiny"  # name of the preset this config came from (informative)
    height: int = 48  # pixels, input image height
    width: int = 64  # pixels, input image width
    encoder_width: int = 8  # channels of ResNet stage 1 (stages: w, 2w, 4w, 8w)
    encoder_blocks: tuple[int, ...] = (1, 1, 1, 1)  # basic blocks per ResNet stage
    corr_coarse_max_disp: int = 2  # feature pixels at 1/8 resolution
    corr_coarse_stride: int = 1  # feature pixels at 1/8 resolution
    corr_fine_max_disp: int = 2  # feature pixels at 1/2 resolution
    corr_fine_stride: int = 2  # feature pixels at 1/2 resolution
    decoder_widths: tuple[int, ...] = (16, 8, 8, 8, 8)  # channels at 1/32, 1/16, 1/8, 1/4, 1/2
    decoder_depth: int = 1  # 3x3 conv + BN + ReLU layers per decoder level
    # the 1/2 level: "convs" as every other level (both branches and the fine correlation,
    # decoder_depth 3x3 convs at decoder_widths[-1]); "corr_readout": a linear 1x1 read-out
    # of the fine correlation alone, added to the upsampled 1/4 logit (see lcd/detect/cscd.py)
    decoder_fine: str = "convs"
    loss: str = "bce_dice"  # "bce_dice" or "focal"
    bce_pos_weight: float = 5.0  # weight of change pixels in the BCE term (bce_dice)
    dice_weight: float = 1.0  # weight of the soft-Dice term relative to BCE (bce_dice)
    focal_gamma: float = 2.0  # focusing exponent (focal)
    focal_alpha: float = 0.75  # weight of the change class in [0, 1] (focal)
    lr: float = 3e-3  # Adam learning rate
    weight_decay: float = 0.0  # Adam (L2) weight decay
    batch_size: int = 8  # pairs per optimisation step
    gen1_iterations: int = 100  # optimisation steps of generation 1 (whole network)
    gen1_lr: float | None = None  # generation 1's (peak) Adam rate; None: lr
    # generation 1's rate over its steps: "constant", or "cosine" (linear warm-up over the first
    # gen1_warmup of the steps from 0 to gen1_lr, then half a cosine down to 0)
    gen1_schedule: str = "constant"
    gen1_warmup: float = 0.0  # fraction of generation 1's steps spent warming up ("cosine")
    retrain_iterations: int = 30  # optimisation steps of each decoder retraining
    cache_dtype: str = "float16"  # storage dtype of the retraining feature cache

    def __post_init__(self) -> None:
        if self.height < 32 or self.width < 32:
            raise ValueError(f"input must be at least 32x32 pixels, got {self.width}x{self.height}")
        if len(self.encoder_blocks) != 4 or min(self.encoder_blocks) < 1:
            raise ValueError(f"encoder_blocks must be 4 counts >= 1, got {self.encoder_blocks}")
        if len(self.decoder_widths) != 5 or min(self.decoder_widths) < 1:
            raise ValueError(f"decoder_widths must be 5 widths >= 1, got {self.decoder_widths}")
        positive = (
            "encoder_width",
            "corr_coarse_stride",
            "corr_fine_stride",
            "decoder_depth",
            "batch_size",
            "lr",
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in (
            "corr_coarse_max_disp",
            "corr_fine_max_disp",
            "gen1_iterations",
            "retrain_iterations",
            "weight_decay",
            "bce_pos_weight",
            "dice_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.loss not in _LOSSES:
            raise ValueError(f"unknown loss {self.loss!r}; valid: {', '.join(_LOSSES)}")
        if not 0.0 <= self.focal_alpha <= 1.0:
            raise ValueError(f"focal_alpha must be in [0, 1], got {self.focal_alpha}")
        if self.decoder_fine not in _DECODER_FINE:
            raise ValueError(f"unknown decoder_fine {self.decoder_fine!r}; valid: {', '.join(_DECODER_FINE)}")
        if self.gen1_lr is not None and not self.gen1_lr > 0:
            raise ValueError(f"gen1_lr must be > 0 or None, got {self.gen1_lr}")
        if self.gen1_schedule not in _GEN1_SCHEDULES:
            raise ValueError(
                f"unknown gen1_schedule {self.gen1_schedule!r}; valid: {', '.join(_GEN1_SCHEDULES)}"
            )
        if not 0.0 <= self.gen1_warmup < 1.0:
            raise ValueError(f"gen1_warmup must be in [0, 1), got {self.gen1_warmup}")
        if self.gen1_schedule == "constant" and self.gen1_warmup != 0.0:
            raise ValueError(f"gen1_warmup {self.gen1_warmup} needs gen1_schedule 'cosine'")
        if self.cache_dtype not in _CACHE_DTYPES:
            raise ValueError(f"unknown cache_dtype {self.cache_dtype!r}; valid: {_CACHE_DTYPES}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (tuples become lists).

        Fields added later (``decoder_fine``, the ``gen1_*`` schedule) are left
        out while they hold the value that means the old behaviour, so configs
        (and the hashes and checkpoints made of them) from before them keep
        their identity.
        """
        items = dataclasses.asdict(self).items()
        out = {k: list(v) if isinstance(v, tuple) else v for k, v in items}
        for name, legacy in _LEGACY_DEFAULTS.items():
            if out[name] == legacy:
                del out[name]
        return out

    def gen1_rate(self, iteration: int) -> float:
        """Generation 1's Adam rate at step ``iteration`` (0-based) of ``gen1_iterations``."""
        peak = self.lr if self.gen1_lr is None else self.gen1_lr
        if self.gen1_schedule == "constant":
            return peak
        warm = int(round(self.gen1_warmup * self.gen1_iterations))
        if iteration < warm:
            return peak * (iteration + 1) / warm
        rest = max(1, self.gen1_iterations - warm)
        return peak * 0.5 * (1.0 + math.cos(math.pi * (iteration - warm) / rest))

    @staticmethod
    def from_dict(data: dict[str, Any]) -> DetectorConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        fields = {f.name for f in dataclasses.fields(DetectorConfig)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ValueError(f"unknown DetectorConfig fields {unknown}")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return DetectorConfig(**kwargs)


PRESETS: dict[str, DetectorConfig] = {p: DetectorConfig(**preset_fields(p, "detector")) for p in PRESET_NAMES}
"""The presets' detectors (their fields: lcd/presets.py)."""


ARCHITECTURE_FIELDS: tuple[str, ...] = (
    "height",
    "width",
    "encoder_width",
    "encoder_blocks",
    "corr_coarse_max_disp",
    "corr_coarse_stride",
    "corr_fine_max_disp",
    "corr_fine_stride",
    "decoder_widths",
    "decoder_depth",
    "decoder_fine",
)
"""Fields that shape the network and its input; the others only steer training."""


RETRAIN_ONLY_FIELDS = ("retrain_iterations", "cache_dtype")
"""Fields that do not touch generation 1: a generation-1 detector is shared across them."""


def generation1_view(cfg: DetectorConfig) -> DetectorConfig:
    """``cfg`` with the retrain-only fields at their defaults: what decides a generation-1 detector."""
    defaults = DetectorConfig()
    return dataclasses.replace(cfg, **{n: getattr(defaults, n) for n in RETRAIN_ONLY_FIELDS})


def differing_fields(
    a: DetectorConfig, b: DetectorConfig, fields: tuple[str, ...] | None = None
) -> list[str]:
    """Names of the fields (all, or those in ``fields``) where ``a`` and ``b`` differ."""
    names = fields if fields is not None else tuple(f.name for f in dataclasses.fields(a))
    return [n for n in names if getattr(a, n) != getattr(b, n)]


def detector_config(preset: str) -> DetectorConfig:
    """The config of a named preset: ``"tiny"``, ``"quick"`` or ``"paper"``.

    Use ``dataclasses.replace(detector_config("quick"), lr=...)`` to vary a field.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown detector preset {preset!r}; valid: {', '.join(PRESETS)}")
    return PRESETS[preset]


def config_hash(cfg: DetectorConfig) -> str:
    """sha256 hex digest of the config's canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(cfg.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
