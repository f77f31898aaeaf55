"""A generation-1 cache miss says why: the cached detector of the same frames and bank, and what differs."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import torch

from lcd.detect.config import detector_config
from lcd.detect.generic import GENERIC_SYNTH, explain_miss, generation1_parts, generic_detector
from lcd.priors.types import ObjectPrior

CFG = dataclasses.replace(detector_config("tiny"), gen1_iterations=2, batch_size=2)


def _refs(seed=0):
    return np.random.default_rng(seed).integers(0, 255, (3, 48, 64, 3), dtype=np.uint8)


PRIORS = [ObjectPrior(np.full((5, 5, 3), 200, np.uint8), np.ones((5, 5), bool), "box", "generic")]


def test_a_miss_names_the_cached_detector_of_the_room_and_what_differs(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("LCD_PROGRESS", raising=False)
    generic_detector(_refs(), PRIORS, CFG, 0, cache_dir=tmp_path, progress=False, threads=1)
    (cached,) = tmp_path.glob("gen1-*.pt")
    side = json.loads(cached.with_suffix(".json").read_text())
    assert side == json.loads(json.dumps(generation1_parts(_refs(), PRIORS, CFG, GENERIC_SYNTH, 0, 1)))
    before = torch.get_num_threads()
    try:
        generic_detector(_refs(), PRIORS, CFG, 0, cache_dir=tmp_path, progress=None, threads=2)
    finally:
        torch.set_num_threads(before)
    err = capsys.readouterr().err
    assert f"(the cache holds this room's generation 1 as {cached.name}, but threads 1 there, 2 here)" in err
    parts = generation1_parts(_refs(), PRIORS, dataclasses.replace(CFG, lr=1e-4), GENERIC_SYNTH, 5, 1)
    why = explain_miss(tmp_path, parts)  # the closest of the two cached files: one part differs from each
    assert why is not None and why.startswith("the cache holds this room's generation 1 as gen1-")
    assert "detector differs" in why and "seed 0 there, 5 here" in why
    assert (
        explain_miss(tmp_path, generation1_parts(_refs(1), PRIORS, CFG, GENERIC_SYNTH, 0, 1)) is None
    )  # other room
