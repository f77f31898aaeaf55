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


def test_gather_into_reused_buffers_gives_the_same_features(trained_tiny: CSCDNet, tiny_cfg: DetectorConfig):
    pairs = toy_pairs(child_rng(0, "cache"), 6, tiny_cfg.height, tiny_cfg.width)
    for dtype in ("float32", "float16"):
        cache = FeatureCache.build(trained_tiny, pairs, batch_size=4, dtype=dtype)
        for idx in (np.array([5, 1, 1]), np.array([0, 2, 4]), np.array([3, 3])):  # a new size: new buffers
            fresh, reused = cache.gather(idx), cache.gather(idx, reuse=True)
            for a, b in zip(fresh, reused, strict=True):
                assert b.dtype == torch.float32 and a.stride() == b.stride() and torch.equal(a, b)


def test_foreach_adam_gives_the_weights_of_the_per_parameter_loop(tiny_cfg: DetectorConfig):
    """Retraining's multi-tensor Adam changes speed, not values (bit for bit on CPU)."""
    from lcd.detect.train import _optimise

    weights = []
    for foreach in (False, True):
        torch.manual_seed(0)
        net = CSCDNet(tiny_cfg).decoder
        feats = [torch.randn(2, c, 3, 4) for c in CSCDNet(tiny_cfg).feature_channels]

        def loss(it: int, net=net, feats=feats) -> torch.Tensor:
            return net([f * (1 + it) for f in feats]).square().mean()

        _optimise(list(net.parameters()), tiny_cfg, 5, loss, "retrain", False, foreach=foreach)
        weights.append([p.detach().clone() for p in net.parameters()])
    assert all(torch.equal(a, b) for a, b in zip(*weights, strict=True))
