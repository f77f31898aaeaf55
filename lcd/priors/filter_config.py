"""Configuration of the object prior filter, one frozen dataclass, three presets."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from lcd.presets import PRESET_NAMES, preset_fields

__all__ = ["FILTER_PRESETS", "FilterConfig", "filter_config"]


@dataclass(frozen=True)
class FilterConfig:
    """Everything that decides the object prior filter's network and training.

    The paper preset is the paper's: ResNet-18 on 224x224 Sobel edge images, SGD
    with learning rate 1e-3, batch 32, 10 epochs. Momentum 0.9 is this project's
    choice (the paper names plain SGD); set ``momentum=0`` for plain SGD.
    """

    preset: str = "paper"
    """Name of the preset these values came from (informational)."""
    edge_size: int = 224
    """Side of the square edge image fed to the network (pixels)."""
    widths: tuple[int, ...] = (64, 128, 256, 512)
    """ResNet stage widths (channels); the stem has ``widths[0]``."""
    blocks: tuple[int, ...] = (2, 2, 2, 2)
    """Basic blocks per ResNet stage ((2, 2, 2, 2) is ResNet-18)."""
    epochs: int = 10
    """Passes over the training set."""
    batch_size: int = 32
    """Edge images per SGD step."""
    lr: float = 1e-3
    """SGD learning rate."""
    momentum: float = 0.9
    """SGD momentum (0: plain SGD)."""
    weight_decay: float = 0.0
    """SGD L2 weight decay."""
    negative_ratio: float = 1.0
    """Random background crops sampled per positive when ``backgrounds`` are given."""
    box_scale: tuple[float, float] = (0.5, 2.0)
    """Range of a random negative box's side relative to a random positive's (log-uniform)."""
    min_box: int = 8
    """Smallest side of a random negative box (pixels)."""
    flip: bool = True
    """Flip training edge images left-right at random (drawn from the rng)."""
    masked: bool = False
    """Flatten the background inside a prior's box before edge detection (paper: False)."""

    def __post_init__(self) -> None:
        ints = {"edge_size": 8, "epochs": 1, "batch_size": 2, "min_box": 2}
        for name, low in ints.items():
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ValueError(f"FilterConfig.{name} must be an int >= {low}, got {value!r}")
        if len(self.widths) != len(self.blocks) or not self.widths:
            raise ValueError(f"FilterConfig widths {self.widths} and blocks {self.blocks} must "
                             f"be non-empty and of equal length")  # fmt: skip
        if not (self.lr > 0 and 0 <= self.momentum < 1 and self.weight_decay >= 0):
            raise ValueError(f"FilterConfig needs lr > 0, 0 <= momentum < 1, weight_decay >= 0, "
                             f"got {self.lr}, {self.momentum}, {self.weight_decay}")  # fmt: skip
        if self.negative_ratio < 0 or not 0 < self.box_scale[0] <= self.box_scale[1]:
            raise ValueError(f"FilterConfig needs negative_ratio >= 0 and 0 < box_scale[0] <= "
                             f"box_scale[1], got {self.negative_ratio}, {self.box_scale}")  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dictionary (tuples become lists)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FilterConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ValueError(f"unknown FilterConfig keys {unknown}; valid ones: {sorted(fields)}")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**kwargs)


FILTER_PRESETS: dict[str, FilterConfig] = {
    p: FilterConfig(**preset_fields(p, "filter")) for p in PRESET_NAMES
}
"""tiny: tests and CI; quick: demos and RL on CPU; paper: the paper's ResNet-18 setting."""


def filter_config(preset: str, **overrides: Any) -> FilterConfig:
    """The preset's config, with fields replaced by ``overrides``.

    Raises:
        ValueError: for an unknown preset (the valid ones are listed) or field.
    """
    if preset not in FILTER_PRESETS:
        raise ValueError(f"unknown filter preset {preset!r}; valid ones: {list(FILTER_PRESETS)}")
    fields = {f.name for f in dataclasses.fields(FilterConfig)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"unknown FilterConfig fields {unknown}; valid ones: {sorted(fields)}")
    return dataclasses.replace(FILTER_PRESETS[preset], **overrides)
