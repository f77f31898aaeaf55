"""Training: reproducibility, learning, frozen-encoder retraining, cache vs naive."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import lcd.detect.train as train_mod
from lcd.data.pairs import PairBatch
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.toy import toy_pairs, toy_sampler
from lcd.detect.train import BatchPrefetcher, predict, retrain_decoder, train_generation1
from lcd.metrics import pooled_scores
from lcd.seeding import child_rng


def _f(model: CSCDNet, pairs: PairBatch) -> float:
    prob = predict(model, pairs.ref, pairs.live, batch_size=16)
    return pooled_scores(prob > 0.5, pairs.change, pairs.valid).f_score


def _states_equal(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


def test_generation1_is_bit_reproducible(tiny_cfg: DetectorConfig) -> None:
    cfg = dataclasses.replace(tiny_cfg, gen1_iterations=4)
    sampler = toy_sampler(cfg.height, cfg.width)
    a = train_generation1(cfg, sampler, seed=5, progress=False)
    b = train_generation1(cfg, sampler, seed=5, progress=False)
    c = train_generation1(cfg, sampler, seed=6, progress=False)
    assert _states_equal(a, b)
    assert not _states_equal(a, c)


def test_tiny_preset_learns_toy_rectangles(trained_tiny: CSCDNet, toy_test_pairs) -> None:
    valid = toy_test_pairs.valid
    chance = pooled_scores(valid, toy_test_pairs.change, valid).f_score  # flag every pixel
    f = _f(trained_tiny, toy_test_pairs)
    assert f > max(0.25, 2.5 * chance), (f, chance)


def test_retrain_freezes_encoder_and_changes_decoder(trained_tiny: CSCDNet, tiny_cfg: DetectorConfig) -> None:
    pairs = toy_pairs(child_rng(2, "retrain"), 16, tiny_cfg.height, tiny_cfg.width)
    cfg = dataclasses.replace(tiny_cfg, retrain_iterations=5)
    before = {k: v.clone() for k, v in trained_tiny.state_dict().items()}
    new = retrain_decoder(trained_tiny, cfg, pairs, seed=0, progress=False)
    assert all(torch.equal(before[k], v) for k, v in trained_tiny.state_dict().items())  # input kept
    for enc_old, enc_new in zip(trained_tiny.encoders(), new.encoders(), strict=True):
        assert _states_equal(enc_old, enc_new)  # weights and BN running stats
    old_dec, new_dec = trained_tiny.decoder.state_dict(), new.decoder.state_dict()
    assert any(not torch.equal(old_dec[k], new_dec[k]) for k in old_dec)
    assert new.encoder_frozen


def test_retrain_follows_the_rate_it_is_given(trained_tiny: CSCDNet, tiny_cfg: DetectorConfig) -> None:
    pairs = toy_pairs(child_rng(2, "retrain"), 16, tiny_cfg.height, tiny_cfg.width)
    cfg = dataclasses.replace(tiny_cfg, retrain_iterations=5)
    still = retrain_decoder(trained_tiny, cfg, pairs, seed=0, progress=False, rate=lambda it: 0.0)
    params = dict(trained_tiny.decoder.named_parameters())
    assert all(
        torch.equal(params[k], v) for k, v in still.decoder.named_parameters()
    )  # rate 0: no step moves
    moved = retrain_decoder(trained_tiny, cfg, pairs, seed=0, progress=False, rate=lambda it: cfg.lr)
    same = retrain_decoder(trained_tiny, cfg, pairs, seed=0, progress=False)
    assert _states_equal(moved, same)  # a constant rate at config.lr is the default


def test_cached_and_naive_retraining_agree(
    trained_tiny: CSCDNet, tiny_cfg: DetectorConfig, toy_test_pairs: PairBatch
) -> None:
    pairs = toy_pairs(child_rng(3, "retrain"), 24, tiny_cfg.height, tiny_cfg.width)
    cached = retrain_decoder(trained_tiny, tiny_cfg, pairs, seed=1, use_cache=True, progress=False)
    naive = retrain_decoder(trained_tiny, tiny_cfg, pairs, seed=1, use_cache=False, progress=False)
    f_cached, f_naive = _f(cached, toy_test_pairs), _f(naive, toy_test_pairs)
    assert abs(f_cached - f_naive) < 0.02, (f_cached, f_naive)
    exact = dataclasses.replace(tiny_cfg, cache_dtype="float32", retrain_iterations=5)
    a = retrain_decoder(trained_tiny, exact, pairs, seed=1, use_cache=True, progress=False)
    b = retrain_decoder(trained_tiny, exact, pairs, seed=1, use_cache=False, progress=False)
    for (k, va), vb in zip(a.decoder.state_dict().items(), b.decoder.state_dict().values(), strict=True):
        torch.testing.assert_close(va, vb, rtol=1e-4, atol=1e-5, msg=k)


def test_retrain_rejects_other_architecture_and_huge_cache(
    trained_tiny: CSCDNet, tiny_cfg: DetectorConfig
) -> None:
    pairs = toy_pairs(child_rng(4, "x"), 4, tiny_cfg.height, tiny_cfg.width)
    with pytest.raises(ValueError, match="decoder_depth"):
        retrain_decoder(trained_tiny, dataclasses.replace(tiny_cfg, decoder_depth=2), pairs, 0)
    with pytest.raises(ValueError, match="decoder_fine"):
        retrain_decoder(trained_tiny, dataclasses.replace(tiny_cfg, decoder_fine="corr_readout"), pairs, 0)
    with pytest.raises(ValueError, match="max_cache_bytes"):
        retrain_decoder(
            trained_tiny, tiny_cfg, pairs, 0, use_cache=True, progress=False, max_cache_bytes=1000
        )


def test_default_retraining_falls_back_to_naive_when_the_cache_would_not_fit(
    trained_tiny: CSCDNet, tiny_cfg: DetectorConfig
) -> None:
    """The paper preset's cache is ~96 MiB a pair: the default path trains without it, and says so."""
    cfg = dataclasses.replace(tiny_cfg, retrain_iterations=3)
    pairs = toy_pairs(child_rng(4, "x"), 4, cfg.height, cfg.width)
    with pytest.warns(RuntimeWarning, match=r"without the feature cache: 4 pairs .* max_cache_bytes"):
        fallback = retrain_decoder(trained_tiny, cfg, pairs, 0, progress=False, max_cache_bytes=1000)
    naive = retrain_decoder(trained_tiny, cfg, pairs, 0, use_cache=False, progress=False)
    for (k, va), vb in zip(fallback.state_dict().items(), naive.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k


def test_non_finite_loss_stops_with_iteration(tiny_cfg: DetectorConfig, monkeypatch) -> None:
    calls = {"n": 0}
    real = train_mod.change_loss

    def flaky(*args, **kwargs):
        calls["n"] += 1
        loss = real(*args, **kwargs)
        return loss * float("nan") if calls["n"] == 3 else loss

    monkeypatch.setattr(train_mod, "change_loss", flaky)
    cfg = dataclasses.replace(tiny_cfg, gen1_iterations=5)
    with pytest.raises(FloatingPointError, match="iteration 2"):
        train_generation1(cfg, toy_sampler(cfg.height, cfg.width), 0, progress=False)


def test_sampler_batch_is_checked(tiny_cfg: DetectorConfig) -> None:
    def wrong_size(rng: np.random.Generator, n: int) -> PairBatch:
        return toy_pairs(rng, n, 32, 32)

    with pytest.raises(ValueError, match="config expects 64x48"):
        train_generation1(tiny_cfg, wrong_size, 0, progress=False)


def test_predict_probabilities(trained_tiny: CSCDNet, toy_test_pairs: PairBatch) -> None:
    trained_tiny.train()
    prob = predict(trained_tiny, toy_test_pairs.ref[:5], toy_test_pairs.live[:5], batch_size=2)
    assert trained_tiny.training  # mode restored
    trained_tiny.eval()
    assert prob.shape == (5, 48, 64) and prob.dtype == np.float32
    assert (prob >= 0).all() and (prob <= 1).all()
    with pytest.raises(ValueError, match="uint8"):
        predict(trained_tiny, toy_test_pairs.ref[:1].astype(float), toy_test_pairs.live[:1])


def test_prefetcher_yields_the_callers_stream_in_order(tiny_cfg: DetectorConfig) -> None:
    sampler = toy_sampler(tiny_cfg.height, tiny_cfg.width)
    inline_rng, thread_rng = np.random.default_rng(5), np.random.default_rng(5)
    expected = [sampler(inline_rng, 3) for _ in range(6)]
    batches = BatchPrefetcher(lambda: sampler(thread_rng, 3), 6)
    got = list(batches)
    batches.close()
    assert len(got) == 6
    for a, b in zip(expected, got, strict=True):
        assert np.array_equal(a.ref, b.ref) and np.array_equal(a.live, b.live)
        assert np.array_equal(a.change, b.change) and np.array_equal(a.valid, b.valid)


def test_prefetcher_raises_the_samplers_error_at_its_batch() -> None:
    calls = {"n": 0}

    def make() -> int:
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("bad frame 3")
        return calls["n"]

    batches = BatchPrefetcher(make, 5)
    assert [next(batches), next(batches)] == [1, 2]
    with pytest.raises(RuntimeError, match="bad frame 3"):
        next(batches)
    with pytest.raises(StopIteration):
        next(batches)
    batches.close()
    assert calls["n"] == 3  # nothing made after the error


def test_prefetcher_close_stops_the_thread_early() -> None:
    made = []
    batches = BatchPrefetcher(lambda: made.append(1) or len(made), 1000, depth=2)
    assert next(batches) == 1
    batches.close()
    assert not batches._thread.is_alive()
    assert len(made) <= 4  # one taken, at most depth queued, one in hand


def test_cosine_generation1_differs_from_constant_and_is_reproducible(tiny_cfg: DetectorConfig) -> None:
    cfg = dataclasses.replace(
        tiny_cfg, gen1_iterations=6, gen1_lr=6e-3, gen1_schedule="cosine", gen1_warmup=0.3
    )
    sampler = toy_sampler(cfg.height, cfg.width)
    a = train_generation1(cfg, sampler, 0, progress=False).state_dict()
    b = train_generation1(cfg, sampler, 0, progress=False).state_dict()
    c = train_generation1(
        dataclasses.replace(tiny_cfg, gen1_iterations=6), sampler, 0, progress=False
    ).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a if a[k].is_floating_point())
