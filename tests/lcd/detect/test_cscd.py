"""The Siamese change detector: shapes, encode/decode split, freezing."""

from __future__ import annotations

import pytest
import torch

from lcd.detect.cache import feature_shapes
from lcd.detect.config import detector_config
from lcd.detect.cscd import CSCDNet


def _model() -> CSCDNet:
    torch.manual_seed(0)
    return CSCDNet(detector_config("tiny"))


def test_logits_at_input_resolution() -> None:
    cfg = detector_config("tiny")
    model = _model().eval()
    x = torch.rand(2, 3, cfg.height, cfg.width) * 255
    out = model(x, x.flip(-1))
    assert out.shape == (2, 1, cfg.height, cfg.width)
    assert torch.isfinite(out).all()


def test_encode_decode_equals_forward_and_feature_shapes() -> None:
    cfg = detector_config("tiny")
    model = _model().eval()
    ref, live = torch.rand(2, 2, 3, cfg.height, cfg.width) * 255
    feats = model.encode(ref, live)
    assert [tuple(f.shape[1:]) for f in feats] == feature_shapes(cfg)
    assert tuple(f.shape[1] for f in feats) == model.feature_channels
    torch.testing.assert_close(model.decode(feats, (cfg.height, cfg.width)), model(ref, live))


def test_separate_branch_weights() -> None:
    model = _model()
    w_ref = model.encoder_ref.stem.conv.weight
    w_live = model.encoder_live.stem.conv.weight
    assert w_ref.data_ptr() != w_live.data_ptr()
    assert not torch.equal(w_ref, w_live)


def test_freeze_keeps_encoder_in_eval_mode() -> None:
    model = _model().freeze_encoder().train()
    assert model.encoder_frozen and model.decoder.training
    assert not model.encoder_ref.training and not model.encoder_live.training
    assert not any(p.requires_grad for enc in model.encoders() for p in enc.parameters())


def test_bad_input() -> None:
    model = _model()
    with pytest.raises(ValueError, match="must both be"):
        model(torch.zeros(1, 3, 48, 64), torch.zeros(1, 3, 48, 32))
    with pytest.raises(ValueError, match="float"):
        model(torch.zeros(1, 3, 48, 64, dtype=torch.uint8), torch.zeros(1, 3, 48, 64))


def _feats(model: CSCDNet, cfg, seed: int) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    ref, live = torch.rand(2, 2, 3, cfg.height, cfg.width, generator=g) * 255
    with torch.no_grad():
        return model.encode(ref, live)


def _readout_model() -> tuple[CSCDNet, object]:
    import dataclasses

    cfg = dataclasses.replace(detector_config("tiny"), decoder_fine="corr_readout")
    torch.manual_seed(0)
    return CSCDNet(cfg), cfg


def test_corr_readout_keeps_only_the_fine_correlation_and_is_linear_in_it() -> None:
    assert detector_config("quick").decoder_fine == "corr_readout"
    model, cfg = _readout_model()
    model.eval()
    assert model.feature_channels[0] == model.corr_fine.out_channels
    a, b = _feats(model, cfg, 1), _feats(model, cfg, 2)
    zero = [torch.zeros_like(a[0])] + a[1:]
    mixed = [a[0] + 2.0 * b[0]] + a[1:]
    with torch.no_grad():
        out = model.decode(mixed)
        # no nonlinearity between the 1/2 skip and the logit: the logit is affine in it
        expect = model.decode(a) + 2.0 * (model.decode([b[0]] + a[1:]) - model.decode(zero))
    torch.testing.assert_close(out, expect, rtol=1e-4, atol=1e-4)
    assert model.decode(a).shape == (2, 1, cfg.height, cfg.width)


def test_convs_fine_level_is_the_older_decoder() -> None:
    cfg = detector_config("tiny")
    assert cfg.decoder_fine == "convs"
    model = CSCDNet(cfg)
    c = model.encoder_ref.out_channels[0]
    assert model.feature_channels[0] == 2 * c + model.corr_fine.out_channels
    assert model.decoder.fine_readout is None and len(model.decoder.levels) == 5
    x = torch.rand(1, 3, cfg.height, cfg.width) * 255
    assert model(x, x).shape == (1, 1, cfg.height, cfg.width)


def test_corr_readout_trains_the_readout() -> None:
    model, cfg = _readout_model()
    model.train()
    x = torch.rand(2, 3, cfg.height, cfg.width) * 255
    model(x, x.flip(-1)).sum().backward()
    grad = model.decoder.fine_readout.weight.grad
    assert grad is not None and grad.abs().sum() > 0
