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
