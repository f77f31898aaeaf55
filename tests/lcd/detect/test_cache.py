"""Feature cache and mini-batch indices."""

from __future__ import annotations

import numpy as np
import torch

from lcd.detect.batching import batch_indices, images_to_tensor
from lcd.detect.cache import FeatureCache, cache_bytes_per_pair
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.toy import toy_pairs
from lcd.seeding import child_rng


def test_cache_matches_encoder_and_its_size(trained_tiny: CSCDNet, tiny_cfg: DetectorConfig):
    pairs = toy_pairs(child_rng(0, "cache"), 5, tiny_cfg.height, tiny_cfg.width)
    cache = FeatureCache.build(trained_tiny, pairs, batch_size=2, dtype="float32")
    assert len(cache) == 5 and cache.nbytes == 2 * 5 * cache_bytes_per_pair(tiny_cfg)  # fp32
    idx = np.array([3, 0, 3])
    dev = torch.device("cpu")
    with torch.no_grad():
        want = trained_tiny.encode(
            images_to_tensor(pairs.ref[idx], dev), images_to_tensor(pairs.live[idx], dev)
        )
    for got, exp in zip(cache.gather(idx), want, strict=True):
        torch.testing.assert_close(got, exp, rtol=1e-5, atol=1e-5)


def test_batch_indices_are_epochs_and_seeded() -> None:
    a = batch_indices(child_rng(0, "b"), 5, 3, 4)
    assert a.shape == (4, 3)
    assert sorted(a.ravel()[:5]) == [0, 1, 2, 3, 4]  # first epoch is a permutation
    assert np.array_equal(a, batch_indices(child_rng(0, "b"), 5, 3, 4))
    assert batch_indices(child_rng(0, "b"), 2, 4, 1).shape == (1, 4)  # fewer pairs than batch
