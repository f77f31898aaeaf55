"""Detector config: presets, validation, stable hash, dict round trip."""

from __future__ import annotations

import dataclasses

import pytest

from lcd.detect.config import PRESETS, DetectorConfig, config_hash, detector_config, differing_fields


def test_presets_exist_and_follow_the_paper() -> None:
    assert set(PRESETS) == {"tiny", "quick", "paper"}
    paper = detector_config("paper")
    assert (paper.width, paper.height, paper.encoder_width) == (640, 480, 64)
    assert (paper.lr, paper.batch_size) == (1e-4, 32)
    assert (paper.gen1_iterations, paper.retrain_iterations) == (40_000, 10_000)
    assert (paper.corr_coarse_max_disp, paper.corr_coarse_stride) == (20, 2)
    tiny, quick = detector_config("tiny"), detector_config("quick")
    assert (tiny.width, tiny.height, quick.width, quick.height) == (64, 48, 128, 96)


def test_unknown_preset_lists_valid() -> None:
    with pytest.raises(ValueError, match="tiny, quick, paper"):
        detector_config("huge")


def test_hash_is_stable_and_sensitive() -> None:
    a = detector_config("quick")
    assert config_hash(a) == config_hash(DetectorConfig.from_dict(a.to_dict()))
    b = dataclasses.replace(a, lr=a.lr * 2)
    assert config_hash(a) != config_hash(b)
    assert differing_fields(a, b) == ["lr"]
    assert len(config_hash(a)) == 64


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("height", 16, "at least 32"),
        ("loss", "l2", "unknown loss"),
        ("decoder_widths", (4, 4), "decoder_widths"),
        ("batch_size", 0, "batch_size"),
        ("focal_alpha", 2.0, "focal_alpha"),
        ("cache_dtype", "int8", "cache_dtype"),
    ],
)
def test_bad_values_raise(field: str, value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(detector_config("tiny"), **{field: value})


def test_from_dict_rejects_unknown_fields() -> None:
    with pytest.raises(ValueError, match="unknown DetectorConfig fields"):
        DetectorConfig.from_dict({"colour": 3})


def test_decoder_fine_keeps_older_configs_identity() -> None:
    # a config from before the field (no "decoder_fine" key) is the "convs" decoder, same hash
    quick = detector_config("quick")
    assert quick.decoder_fine == "corr_readout"
    old = dataclasses.replace(quick, decoder_fine="convs")
    data = old.to_dict()
    assert "decoder_fine" not in data
    assert DetectorConfig.from_dict(data) == old
    assert config_hash(old) != config_hash(quick)
    assert differing_fields(old, quick) == ["decoder_fine"]
    with pytest.raises(ValueError, match="unknown decoder_fine 'wide'; valid: convs, corr_readout"):
        dataclasses.replace(quick, decoder_fine="wide")
