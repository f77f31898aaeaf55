"""The reference-branch cache: the same predictions as without it, reused across models of one encoder."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.ref_cache import RefFeatureCache
from lcd.detect.toy import toy_pairs
from lcd.detect.train import predict
from lcd.seeding import child_rng


def test_cached_predictions_equal_uncached_and_follow_the_weights(
    trained_tiny: CSCDNet, tiny_cfg: DetectorConfig
):
    pairs = toy_pairs(child_rng(0, "ref-cache"), 7, tiny_cfg.height, tiny_cfg.width)
    want = predict(trained_tiny, pairs.ref, pairs.live, batch_size=3)
    cache = RefFeatureCache()
    first = predict(trained_tiny, pairs.ref, pairs.live, batch_size=3, ref_cache=cache)
    assert (cache.misses, cache.hits, len(cache)) == (3, 0, 3)  # batches of 3, 3 and 1
    other_live = toy_pairs(child_rng(1, "ref-cache"), 7, tiny_cfg.height, tiny_cfg.width).live
    copy_model = copy.deepcopy(trained_tiny)  # another object with the same encoder: hits
    second = predict(copy_model, pairs.ref, other_live, batch_size=3, ref_cache=cache)
    assert cache.hits == 3 and np.array_equal(first, want)
    assert np.array_equal(second, predict(trained_tiny, pairs.ref, other_live, batch_size=3))
    with torch.no_grad():  # a changed reference branch is another key
        next(copy_model.encoder_ref.parameters()).add_(0.5)
    changed = predict(copy_model, pairs.ref, pairs.live, batch_size=3, ref_cache=cache)
    assert cache.misses == 6 and np.array_equal(
        changed, predict(copy_model, pairs.ref, pairs.live, batch_size=3)
    )


def test_the_cache_keeps_at_most_its_bytes(trained_tiny: CSCDNet, tiny_cfg: DetectorConfig):
    pairs = toy_pairs(child_rng(2, "ref-cache"), 8, tiny_cfg.height, tiny_cfg.width)
    whole = RefFeatureCache()
    predict(trained_tiny, pairs.ref, pairs.live, batch_size=2, ref_cache=whole)
    per_batch = whole.nbytes // 4
    small = RefFeatureCache(max_bytes=2 * per_batch)
    want = predict(trained_tiny, pairs.ref, pairs.live, batch_size=2)
    assert np.array_equal(predict(trained_tiny, pairs.ref, pairs.live, batch_size=2, ref_cache=small), want)
    assert len(small) == 2 and small.nbytes <= small.max_bytes  # the two most recent batches
    assert np.array_equal(predict(trained_tiny, pairs.ref, pairs.live, batch_size=2, ref_cache=small), want)
    off = RefFeatureCache(max_bytes=0)
    predict(trained_tiny, pairs.ref, pairs.live, batch_size=2, ref_cache=off)
    assert len(off) == 0 and off.misses == 4
    with pytest.raises(ValueError, match="max_bytes must be >= 0"):
        RefFeatureCache(-1)
