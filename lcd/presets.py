"""The presets, in one table: what each of ``tiny``, ``quick`` and ``paper`` sets in every component.

Each component's config function reads its row (``sim_config``,
``detector_config``, ``lifelong_config``, ``filter_config``, the edge images'
size, the env's candidate slots): a value here is a field that differs from
the component dataclass's default; a component absent from a preset keeps
every default. Imports nothing of ``lcd``, so every component may import it.

- ``tiny``: tests and CI (64 x 48, a very narrow detector, tens of iterations);
- ``quick``: the demo and CPU experiments (128 x 96, a narrow ResNet, about a
  thousand generation-1 and 300 retraining iterations);
- ``paper``: the paper's setting for a GPU (640 x 480, ResNet-18 width, 40,000 /
  10,000 iterations, batch 32).
"""

from __future__ import annotations

from typing import Any

__all__ = ["PRESET_NAMES", "PRESETS", "check_preset", "preset_fields"]

PRESET_NAMES = ("tiny", "quick", "paper")

PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "tiny": {
        "sim": {"width": 64, "height": 48, "frame_spacing": 0.6, "max_frames": 12, "objects_per_round": 12,
                "object_max_distance": 1.8},
        # the tests' detector keeps the "convs" fine level: at 100 steps it is what finds candidates
        "detector": {},
        "lifelong": {"preset": "tiny", "bank_per_category": 4, "bank_size": 32, "synthetic_pairs": 32},
        "filter": {"preset": "tiny", "edge_size": 32, "widths": (8, 16, 32, 64), "blocks": (1, 1, 1, 1),
                   "epochs": 4, "batch_size": 32, "lr": 1e-2},
        "edges": {"size": 32},
        "env": {"max_candidates": 64},
    },
    "quick": {
        "sim": {"width": 128, "height": 96, "frame_spacing": 0.3, "objects_per_round": 10,
                "object_max_distance": 1.8},
        "detector": {
            "preset": "quick",
            "height": 96,
            "width": 128,
            "encoder_width": 32,
            "encoder_blocks": (2, 2, 2, 2),
            "corr_coarse_max_disp": 4,
            "corr_coarse_stride": 1,
            "corr_fine_max_disp": 4,
            "corr_fine_stride": 2,
            "decoder_widths": (32, 16, 8, 8, 4),  # the last unused: the 1/2 level is a read-out
            "decoder_depth": 1,
            # a 4-wide ReLU level at 1/2 died on some rooms, and cost half of each retraining step
            "decoder_fine": "corr_readout",
            "lr": 1e-3,
            "batch_size": 16,
            # 800 steps at this rate scored 1.7 points lower (generic) and 2.8 lower (paper policy)
            # over 8 datasets x 3 seeds; a cosine schedule at 500 steps and twice the rate lost 10-14
            # points on validation drives (docs/detector.md): the pairs seen matter
            "gen1_iterations": 1000,
            "retrain_iterations": 300,
            "cache_dtype": "float32",  # 1.5 MiB per pair; float16 costs a conversion per step (3.8x vs 4.5-5x)
        },
        "lifelong": {"preset": "quick"},
        "filter": {"preset": "quick", "edge_size": 64, "widths": (16, 32, 64, 128), "blocks": (2, 2, 2, 2),
                   "epochs": 6, "batch_size": 32, "lr": 3e-3},
        "edges": {"size": 64},
        "env": {"max_candidates": 256},
    },
    "paper": {
        "sim": {},
        "detector": {
            "preset": "paper",
            "height": 480,
            "width": 640,
            "encoder_width": 64,
            "encoder_blocks": (2, 2, 2, 2),
            "corr_coarse_max_disp": 20,
            "corr_coarse_stride": 2,
            "corr_fine_max_disp": 20,
            "corr_fine_stride": 2,
            "decoder_widths": (512, 256, 128, 64, 64),
            "decoder_depth": 2,
            "lr": 1e-4,
            "batch_size": 32,
            "gen1_iterations": 40_000,
            "retrain_iterations": 10_000,
        },
        "lifelong": {"preset": "paper", "bank_per_category": 40, "bank_size": 128, "synthetic_pairs": 512},
        "filter": {},
        "edges": {"size": 224},
        "env": {"max_candidates": 512},
    },
}  # fmt: skip
"""preset -> component -> the fields it sets (the rest are the component's defaults)."""


def check_preset(preset: str, what: str = "preset") -> str:
    """``preset`` itself, or a ``ValueError`` naming the valid presets (``what`` names the caller's kind)."""
    if preset not in PRESETS:
        raise ValueError(f"unknown {what} {preset!r}; valid presets: {', '.join(PRESET_NAMES)}")
    return preset


def preset_fields(preset: str, component: str) -> dict[str, Any]:
    """The fields ``preset`` sets in ``component`` (a copy)."""
    check_preset(preset)
    return dict(PRESETS[preset][component])
