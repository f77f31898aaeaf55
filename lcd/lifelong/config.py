"""Configuration of a lifelong run: one frozen dataclass, per-preset defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from lcd.presets import preset_fields
from lcd.sim.config import PRESETS


@dataclass(frozen=True)
class LifelongConfig:
    """What a lifelong run does between drives (the detector and filter have their own configs)."""

    preset: str = "quick"  # detector and filter preset ("tiny", "quick", "paper")
    align: str = "homography"  # lcd.align method for live-to-reference registration
    threshold: float = 0.5  # change probability above which a pixel is change
    min_area: int = 1  # pixels: smallest candidate kept (the paper keeps every component)
    max_candidates_per_frame: int = 16  # the most confident components kept per frame
    bank_per_category: int = 12  # generic priors rendered per category (9 categories)
    bank_size: int = 64  # pixels: rendered size of a generic prior
    pseudo_pairs: bool = True  # train on the admitted detections in their own frames
    synthetic_pairs: int = 192  # synthetic retraining pairs per generation (references + priors)
    detected_share: float = 0.5  # share of pasted objects drawn from detected priors when both exist
    filter_threshold: float = 0.5  # generic priors scoring below this are filtered out
    filter_min_positives: int = 4  # fewer admitted detections than this: the filter is not trained
    retrain_iterations: int | None = None  # decoder steps per retraining (None: the detector preset's)
    filter_epochs: int | None = None  # epochs of each filter fit (None: the filter preset's)
    recent_generations: int | None = None  # detections of the last N generations feed retraining (None: all)
    rejected: str = "ignore"  # what a rejected candidate teaches: "ignore" (paper) or "negative" (not-change)
    sampling: str = "epochs"  # retraining batches: "epochs" (shuffled epochs of one set) or "balanced"
    kb_share: float = 0.5  # "balanced": share of batch slots from the knowledge base's own frames
    bank_defects: float = 0.0  # share of generic priors given COCO-like cut-out defects (lcd.priors.defects)
    retrain_seed: int = 0  # salt of every retraining stream (0: the run seed's own; else a noise-floor rerun)
    retrain_schedule: str = "constant"  # decoder rate over a retraining: "constant" or "cosine" (to 0)

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; valid presets: {', '.join(PRESETS)}")
        if not 0.0 < self.threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {self.threshold}")
        if self.min_area < 1 or self.max_candidates_per_frame < 1:
            raise ValueError("min_area and max_candidates_per_frame must be >= 1")
        if self.synthetic_pairs < 0 or self.bank_per_category < 1:
            raise ValueError("synthetic_pairs must be >= 0 and bank_per_category >= 1")
        if not 0.0 <= self.detected_share <= 1.0 or not 0.0 <= self.filter_threshold <= 1.0:
            raise ValueError("detected_share and filter_threshold must be in [0, 1]")
        if self.rejected not in REJECTED_MODES:
            raise ValueError(f"unknown rejected mode {self.rejected!r}; valid: {', '.join(REJECTED_MODES)}")
        if self.sampling not in SAMPLING_MODES:
            raise ValueError(f"unknown sampling {self.sampling!r}; valid: {', '.join(SAMPLING_MODES)}")
        if isinstance(self.kb_share, bool) or not 0.0 <= self.kb_share <= 1.0:
            raise ValueError(f"kb_share must be in [0, 1], got {self.kb_share!r}")
        if isinstance(self.bank_defects, bool) or not 0.0 <= self.bank_defects <= 1.0:
            raise ValueError(f"bank_defects must be a share in [0, 1], got {self.bank_defects!r}")
        if (
            not isinstance(self.retrain_seed, int)
            or isinstance(self.retrain_seed, bool)
            or self.retrain_seed < 0
        ):
            raise ValueError(f"retrain_seed must be an int >= 0, got {self.retrain_seed!r}")
        if self.retrain_schedule not in RETRAIN_SCHEDULES:
            raise ValueError(
                f"unknown retrain_schedule {self.retrain_schedule!r}; valid: {', '.join(RETRAIN_SCHEDULES)}"
            )
        for name in _OPTIONAL_OVERRIDES:
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or isinstance(value, bool) or value < 1):
                raise ValueError(f"{name} must be None or an int >= 1, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields; the preset overrides while None and the later fields at their defaults
        are left out (run identities made before they existed stay stable)."""
        d = asdict(self)
        for name in _OPTIONAL_OVERRIDES:
            if d[name] is None:
                del d[name]
        for name, default in _LATER_DEFAULTS.items():
            if d[name] == default:
                del d[name]
        return d


_OPTIONAL_OVERRIDES = ("retrain_iterations", "filter_epochs", "recent_generations")
REJECTED_MODES = ("ignore", "negative")
SAMPLING_MODES = ("epochs", "balanced")
RETRAIN_SCHEDULES = ("constant", "cosine")
_LATER_DEFAULTS: dict[str, Any] = {
    "rejected": "ignore",
    "sampling": "epochs",
    "kb_share": 0.5,
    "retrain_seed": 0,
    "bank_defects": 0.0,
    "retrain_schedule": "constant",
}


_PRESETS = {p: LifelongConfig(**preset_fields(p, "lifelong")) for p in PRESETS}  # lcd/presets.py


_V1: dict[str, Any] = {  # the lifelong benchmark's first retraining (LCD-v1; docs/benchmark.md)
    "rejected": "negative",
    "sampling": "balanced",
    "kb_share": 0.5,  # chosen by the development measurement (docs/benchmark.md)
    "bank_defects": 0.5,
}
PROTOCOL_OVERRIDES: dict[str, dict[str, Any]] = {
    "v0": {},  # the paper's one-generation retraining
    "v1": _V1,
    # LCD-v2 (docs/benchmark.md, "LCD-v2"): v1's, the decoder's rate falling to 0 over each retraining (chosen by
    # development measurement: half the noise of one retraining, more headroom over five drives)
    "v2": {**_V1, "retrain_schedule": "cosine"},
}
"""The retraining of each protocol, as ``LifelongConfig`` overrides over the preset's."""


def lifelong_config(preset: str = "quick", **overrides: Any) -> LifelongConfig:
    """The lifelong config of ``preset`` with field overrides."""
    if preset not in _PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    unknown = sorted(set(overrides) - {f.name for f in fields(LifelongConfig)})
    if unknown:
        valid = ", ".join(f.name for f in fields(LifelongConfig) if f.name != "preset")
        raise ValueError(f"unknown lifelong setting(s) {', '.join(map(repr, unknown))}; valid: {valid}")
    return replace(_PRESETS[preset], **overrides) if overrides else _PRESETS[preset]
