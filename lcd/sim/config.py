"""Simulator configuration: one frozen dataclass, three presets."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from lcd.presets import PRESET_NAMES, preset_fields

PRESETS = PRESET_NAMES
WORKSPACE_KINDS = ("convenience_store", "conference_room", "living_room", "corridor")
WORKSPACE_CODES = {
    "convenience_store": "CS",
    "conference_room": "CR",
    "living_room": "LR",
    "corridor": "COR",
}


@dataclass(frozen=True)
class SimConfig:
    """Everything that decides how a workspace is driven and rendered."""

    width: int = 640  # pixels
    height: int = 480  # pixels
    vertical_fov_deg: float = 65.0  # RealSense D455 colour camera: 90 x 65 deg (H x V)
    """Vertical field of view; the horizontal one follows from the aspect with square pixels."""
    camera_height: float = 0.45  # metres above the floor (top of the 450 mm base)
    camera_pitch_deg: float = 10.0  # degrees, positive = looking down
    camera_forward: float = 0.17  # metres from the base centre to the lens (front edge)
    near: float = 0.05  # metres, clipping plane
    far: float = 25.0  # metres, clipping plane
    frame_spacing: float = 0.15  # metres of path between two frames
    max_frames: int | None = None
    """Cap on frames per drive (evenly thinned along the route); None keeps all."""
    pos_noise: float = 0.03  # metres, std of the per-frame localization error (x and y)
    yaw_noise_deg: float = 1.5  # degrees, std of the per-frame heading error
    tilt_noise_deg: float = 0.3  # degrees, std of pitch/roll wobble (floor unevenness)
    drive_bias_scale: float = 0.5
    """Std of the per-drive constant pose bias, as a fraction of the per-frame noise."""
    objects_per_round: int = 10  # small objects placed in a live round
    object_min_distance: float = 0.5  # metres from the nearest route frame
    object_max_distance: float = 2.5  # metres from the nearest route frame
    floor_object_fraction: float = 0.6  # share of objects placed on the floor
    shadows: bool = False  # pybullet TinyRenderer shadow map (about 2.4x the render cost)
    noise_std_range: tuple[float, float] = (1.0, 4.0)  # sensor noise std, 8-bit levels
    gain_range: tuple[float, float] = (0.92, 1.08)  # per-round exposure gain
    colour_temperature_range: tuple[float, float] = (2700.0, 6500.0)  # kelvin

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 12:
            raise ValueError(f"image size {self.width}x{self.height} is below the 16x12 minimum")
        if not 10.0 <= self.vertical_fov_deg <= 120.0:
            raise ValueError(f"vertical_fov_deg must be in [10, 120], got {self.vertical_fov_deg}")
        if self.frame_spacing <= 0:
            raise ValueError(f"frame_spacing must be positive, got {self.frame_spacing}")
        if self.max_frames is not None and self.max_frames < 1:
            raise ValueError(f"max_frames must be >= 1 or None, got {self.max_frames}")
        if min(self.pos_noise, self.yaw_noise_deg, self.tilt_noise_deg) < 0:
            raise ValueError("pose noise standard deviations must be >= 0")
        if self.objects_per_round < 1:
            raise ValueError(f"objects_per_round must be >= 1, got {self.objects_per_round}")
        if not 0 < self.object_min_distance < self.object_max_distance:
            raise ValueError("need 0 < object_min_distance < object_max_distance")
        if not 0.0 <= self.floor_object_fraction <= 1.0:
            raise ValueError("floor_object_fraction must be in [0, 1]")

    @property
    def aspect(self) -> float:
        return self.width / self.height


_PRESETS: dict[str, SimConfig] = {p: SimConfig(**preset_fields(p, "sim")) for p in PRESETS}  # lcd/presets.py


def sim_config(preset: str = "quick", **overrides: Any) -> SimConfig:
    """The simulator config of ``preset`` ("tiny", "quick", "paper"), with field overrides."""
    if preset not in _PRESETS:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {', '.join(PRESETS)}")
    cfg = _PRESETS[preset]
    return replace(cfg, **overrides) if overrides else cfg


def check_workspace_kind(kind: str) -> str:
    """``kind`` itself, or a ValueError naming the valid kinds (codes like "LR" are accepted)."""
    by_code = {code.lower(): name for name, code in WORKSPACE_CODES.items()}
    name = by_code.get(kind.lower(), kind)
    if name not in WORKSPACE_KINDS:
        valid = ", ".join(f"{k} ({WORKSPACE_CODES[k]})" for k in WORKSPACE_KINDS)
        raise ValueError(f"unknown workspace kind {kind!r}; valid kinds: {valid}")
    return name
