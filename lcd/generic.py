"""The generic detector (generation 1): trained on synthetic pairs from the reference
frames and a generic object bank, cached on disk by the hash of everything that decides it."""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import (
    RETRAIN_ONLY_FIELDS,
    DetectorConfig,
    config_hash,
    differing_fields,
    generation1_view,
)
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import train_generation1
from lcd.priors.types import ObjectPrior
from lcd.synth import SynthConfig, make_sampler

log = logging.getLogger(__name__)

# Synthesis for the generic detector, from what is known of the robot, not of any test round:
# - objects are small: sqrt(area) / image height 0.01-0.06 (bench/object_sizes.py, p10-p90);
# - two drives differ by the localization error (a few cm, 1-2 degrees: 1-3 px of parallax at
#   128 x 96 after alignment), by lighting (colour temperature 2700-6500 K: per-channel gains
#   of +-15 %) and by independent sensor noise (1-4 levels).
GENERIC_SYNTH = SynthConfig(
    size_range=(0.012, 0.07),
    min_size_px=2.0,
    shift_px=2.0,
    jitter_rotation_deg=1.0,
    jitter_scale=0.01,
    live_brightness=0.15,
    white_balance=0.15,
    noise_std=4.0,
)


def generation1_key(
    references: np.ndarray,
    priors: Sequence[ObjectPrior],
    detector: DetectorConfig,
    synth: SynthConfig,
    seed: int,
) -> str:
    """sha256 of everything that determines a generation-1 detector."""
    h = hashlib.sha256()
    # CPU training is bit-identical only for the same thread count: it is part of the key.
    ident = {
        "detector": config_hash(generation1_view(detector)),
        "synth": asdict(synth),
        "seed": seed,
        "threads": torch.get_num_threads(),
    }
    h.update(json.dumps(ident, sort_keys=True).encode())
    h.update(np.ascontiguousarray(references).tobytes())
    h.update(str(references.shape).encode())
    for p in priors:
        h.update(p.rgb.tobytes())
        h.update(np.packbits(p.mask).tobytes())
        h.update(str(p.rgb.shape).encode())
    return h.hexdigest()


def generic_detector(
    references: np.ndarray,
    priors: Sequence[ObjectPrior],
    detector: DetectorConfig,
    seed: int,
    synth: SynthConfig = GENERIC_SYNTH,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> tuple[CSCDNet, bool]:
    """(generation-1 detector, whether it came from the cache).

    Args:
        references: (N, H, W, 3) uint8 reference frames (the backgrounds of synthesis).
        priors: the object bank pasted onto them.
        detector: the detector config (input size must match the frames).
        seed: training seed.
        synth: synthesis parameters.
        cache_dir: where trained detectors are kept, named by ``generation1_key``;
            None trains every time.
        progress: show a progress bar while training.
    """
    if references.ndim != 4 or references.shape[1:3] != (detector.height, detector.width):
        raise ValueError(
            f"reference frames {references.shape} do not match the detector input {detector.height}x{detector.width}"
        )
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"gen1-{generation1_key(references, priors, detector, synth, seed)[:32]}.pt"
        if path.exists():
            model, stored, _ = load_checkpoint(path)
            diff = [f for f in differing_fields(stored, detector) if f not in RETRAIN_ONLY_FIELDS]
            if diff:  # a hash collision or a hand-copied file: never use it silently
                raise ValueError(f"{path}: cached detector differs from the requested config in {diff}")
            model.cfg = detector  # the retrain-only fields follow the caller's config
            log.info("generation-1 detector from cache %s", path)
            return model, True
    model = train_generation1(detector, make_sampler(references, priors, synth), seed, progress=progress)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(
            path, model, detector, {"seed": seed, "synth": asdict(synth), "n_refs": int(len(references))}
        )
    return model, False
