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


def test_gen1_schedule_rates() -> None:
    quick = detector_config("quick")
    const = dataclasses.replace(quick, gen1_schedule="constant", gen1_warmup=0.0, gen1_lr=None)
    assert all(const.gen1_rate(i) == const.lr for i in (0, 10, const.gen1_iterations - 1))
    cos = dataclasses.replace(
        quick, gen1_iterations=100, gen1_lr=4e-3, gen1_schedule="cosine", gen1_warmup=0.1
    )
    rates = [cos.gen1_rate(i) for i in range(100)]
    assert rates[0] == pytest.approx(4e-4) and rates[9] == pytest.approx(4e-3)  # linear warm-up, 10 steps
    assert max(rates) == pytest.approx(4e-3)
    assert all(a >= b for a, b in zip(rates[9:], rates[10:]))  # then decreasing
    assert rates[-1] < 1e-5


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"gen1_schedule": "linear"}, "unknown gen1_schedule 'linear'; valid: constant, cosine"),
        ({"gen1_lr": 0.0}, "gen1_lr must be > 0"),
        ({"gen1_lr": -1e-3}, "gen1_lr must be > 0"),
        ({"gen1_schedule": "cosine", "gen1_warmup": 1.0}, r"gen1_warmup must be in \[0, 1\)"),
        ({"gen1_schedule": "constant", "gen1_warmup": 0.1}, "needs gen1_schedule 'cosine'"),
    ],
)
def test_bad_gen1_schedule_raises(changes: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(detector_config("tiny"), **changes)


def test_gen1_schedule_fields_keep_older_configs_identity() -> None:
    tiny = detector_config("tiny")
    assert {"gen1_lr", "gen1_schedule", "gen1_warmup"}.isdisjoint(tiny.to_dict())
    cos = dataclasses.replace(
        detector_config("quick"), gen1_schedule="cosine", gen1_warmup=0.05, gen1_lr=2e-3
    )
    data = cos.to_dict()
    assert (data["gen1_schedule"], data["gen1_warmup"], data["gen1_lr"]) == ("cosine", 0.05, 2e-3)
    assert DetectorConfig.from_dict(data) == cos
    assert config_hash(cos) != config_hash(detector_config("quick"))
