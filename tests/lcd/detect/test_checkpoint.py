"""Checkpoints: round trip, config mismatch, corrupt files, no arbitrary unpickling."""

from __future__ import annotations

import dataclasses
import os
import pickle

import numpy as np
import pytest
import torch

from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import predict


def test_round_trip(tmp_path, trained_tiny: CSCDNet, tiny_cfg: DetectorConfig, toy_test_pairs):
    path = tmp_path / "det.pt"
    save_checkpoint(path, trained_tiny, tiny_cfg, {"generation": 1, "f": 0.5})
    model, cfg, extra = load_checkpoint(path, expected_config=tiny_cfg, device="cpu")
    assert cfg == tiny_cfg and extra == {"generation": 1, "f": 0.5}
    ref, live = toy_test_pairs.ref[:4], toy_test_pairs.live[:4]
    np.testing.assert_array_equal(predict(model, ref, live), predict(trained_tiny, ref, live))
    assert [p.name for p in tmp_path.iterdir()] == ["det.pt"]  # no temp file left


def test_loading_leaves_torch_s_global_generator_where_it_was(tmp_path, trained_tiny, tiny_cfg):
    """Building the network to load into draws initial weights; a load must not move the caller's stream, or a
    consumer of it (a PPO agent's action draws) would depend on whether a detector was trained or loaded."""
    path = tmp_path / "det.pt"
    save_checkpoint(path, trained_tiny, tiny_cfg)
    torch.manual_seed(7)
    want = torch.rand(4)
    torch.manual_seed(7)
    load_checkpoint(path, expected_config=tiny_cfg, device="cpu")
    assert torch.equal(torch.rand(4), want)


def test_config_mismatch_names_fields(tmp_path, trained_tiny, tiny_cfg):
    path = tmp_path / "det.pt"
    save_checkpoint(path, trained_tiny, tiny_cfg)
    other = dataclasses.replace(tiny_cfg, lr=0.5, retrain_iterations=7)
    with pytest.raises(ValueError, match="lr: file .* retrain_iterations"):
        load_checkpoint(path, expected_config=other)
    with pytest.raises(ValueError, match="JSON"):
        save_checkpoint(path, trained_tiny, tiny_cfg, {"bad": object()})


def test_truncated_file(tmp_path, trained_tiny, tiny_cfg):
    path = tmp_path / "det.pt"
    save_checkpoint(path, trained_tiny, tiny_cfg)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="truncated, corrupt"):
        load_checkpoint(path)
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "absent.pt")


_MARKER = {"path": ""}


def _pwn(path: str) -> None:
    with open(path, "w") as f:
        f.write("pwned")


class _Evil:
    def __reduce__(self):
        return (_pwn, (_MARKER["path"],))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_malicious_pickle_is_not_executed(tmp_path):
    marker = tmp_path / "marker"
    _MARKER["path"] = str(marker)
    path = tmp_path / "evil.pt"
    torch.save({"format": "lcd.detect/1", "state": _Evil()}, path, pickle_protocol=2)
    with pytest.raises(ValueError, match="unsafe"):
        load_checkpoint(path)
    assert not marker.exists()
    with open(tmp_path / "plain.pkl", "wb") as f:  # a raw (non-zip) pickle too
        pickle.dump(_Evil(), f)
    with pytest.raises(ValueError):
        load_checkpoint(tmp_path / "plain.pkl")
    assert not os.path.exists(marker)


def test_convs_decoder_round_trip_and_refusal_into_the_readout(tmp_path) -> None:
    import dataclasses

    import torch

    from lcd.detect.config import detector_config
    from lcd.detect.cscd import CSCDNet

    tiny = dataclasses.replace(detector_config("tiny"), decoder_fine="corr_readout")
    old = detector_config("tiny")  # "convs": saved as configs were before the field
    path = tmp_path / "convs.pt"
    torch.manual_seed(0)
    save_checkpoint(path, CSCDNet(old), old)
    model, cfg, _ = load_checkpoint(path, device="cpu")
    assert cfg == old and model.decoder.fine_readout is None
    with pytest.raises(ValueError, match="decoder_fine: file 'convs' vs expected 'corr_readout'"):
        load_checkpoint(path, expected_config=tiny)
