"""Malformed detector checkpoints: a ValueError naming the file and the problem, no code run, no silent load.

Adds what tests/lcd/detect/test_checkpoint.py does not cover: truncation and
byte-flip sweeps (before state_sha256, most flips loaded silently changed
weights), a folder in place of the file, every payload field of the wrong
type, future formats, invalid configs, a forged config, non-finite, mistyped
and misshapen weights, a protocol-0 pickle calling os.system, and the
temporary files a killed save leaves.
"""

from __future__ import annotations

import json
import os

import pytest
import torch

from lcd.detect.checkpoint import load_checkpoint, save_checkpoint, state_digest
from lcd.detect.config import detector_config
from lcd.detect.train import build_detector

CFG = detector_config("tiny")


@pytest.fixture(scope="module")
def model():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return build_detector(CFG, 0, "cpu")
    finally:
        torch.set_num_threads(before)


@pytest.fixture()
def saved(model, tmp_path):
    path = tmp_path / "det.pt"
    save_checkpoint(path, model, CFG, {"generation": 1})
    return path


def _payload(path):
    return torch.load(path, weights_only=True)


def _same_weights(path, model) -> bool:
    got = load_checkpoint(path, device="cpu")[0].state_dict()
    return all(torch.equal(got[k], v) for k, v in model.state_dict().items())


def test_no_truncation_loads(saved):
    data = saved.read_bytes()
    for n in [0, 1, 100, *range(1000, len(data), len(data) // 25), len(data) - 1]:
        saved.write_bytes(data[:n])
        with pytest.raises(
            ValueError, match=r"det\.pt'.*(truncated, corrupt or unsafe|corrupted|do not fit)"
        ):
            load_checkpoint(saved, device="cpu")


# figures of `python bench/reliability_sweep.py checkpoint` (docs/reliability.md), 401 flips each:
# format 2 refused 96 % of them and loaded the exact weights for the rest (zip metadata), never other
# weights; format 1 (no state_sha256) loaded other weights for 92 %
SWEEP_REFUSED_V2, SWEEP_OTHER_V1 = 0.96, 0.92


@pytest.mark.parametrize("fmt, flips", [(2, 100), (1, 20)])
def test_no_byte_flip_loads_different_weights(tmp_path, model, fmt, flips):
    from bench.reliability_sweep import checkpoint_flip_outcome, flip_positions, write_checkpoint

    path = tmp_path / "det.pt"
    data = write_checkpoint(path, model, fmt)
    outcomes = {"refused": 0, "exact": 0, "other": 0, "crashed": 0}
    for i in flip_positions(len(data), flips):
        outcomes[checkpoint_flip_outcome(path, data, i, model)] += 1
    n = sum(outcomes.values())
    assert outcomes["crashed"] == 0, outcomes
    if fmt == 2:  # every flip refused or harmless, as in the sweep
        assert outcomes["other"] == 0 and outcomes["refused"] >= (SWEEP_REFUSED_V2 - 0.1) * n, outcomes
    else:  # without the digest most flips load other weights: the test above can fail
        assert outcomes["other"] >= (SWEEP_OTHER_V1 - 0.2) * n, outcomes


def test_a_folder_in_place_of_the_file(tmp_path):
    (tmp_path / "det.pt").mkdir()
    with pytest.raises(ValueError, match="det.pt' is not a regular file"):
        load_checkpoint(tmp_path / "det.pt")


def _tampered(path, **fields):
    payload = _payload(path)
    payload.update(fields)
    payload = {k: v for k, v in payload.items() if v is not _DROP}
    torch.save(payload, path)


_DROP = object()


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"format": "lcd.detect/3"}, "has checkpoint format 'lcd.detect/3', this lcd reads"),
        ({"config_json": 5}, "config_json must be a str, got int"),
        ({"extra_json": "{not json"}, "extra_json is not valid JSON"),
        ({"extra_json": "[1, 2]"}, "extra_json must hold a JSON object, got list"),
        ({"state": [1, 2]}, "state must map parameter names to tensors"),
        ({"state_sha256": _DROP}, "state_sha256 is missing"),
        ({"config_hash": _DROP}, r"missing keys \['config_hash'\]"),
    ],
)
def test_payload_fields_of_the_wrong_kind(saved, fields, match):
    _tampered(saved, **fields)
    with pytest.raises(ValueError, match=match):
        load_checkpoint(saved, device="cpu")


def _with_config(path, **changes):
    cfg = {**json.loads(_payload(path)["config_json"]), **changes}
    _tampered(path, config_json=json.dumps(cfg, sort_keys=True))


def test_invalid_or_forged_configs(saved):
    _with_config(saved, colour="red")
    with pytest.raises(
        ValueError, match=r"invalid detector config \(unknown DetectorConfig fields \['colour'\]"
    ):
        load_checkpoint(saved)
    _tampered(saved, config_json=json.dumps({**CFG.to_dict(), "height": 8}))
    with pytest.raises(ValueError, match=r"invalid detector config \(input must be at least 32x32"):
        load_checkpoint(saved)
    _tampered(saved, config_json=json.dumps({**CFG.to_dict(), "height": "48"}))
    with pytest.raises(ValueError, match="invalid detector config"):
        load_checkpoint(saved)
    _tampered(saved, config_json=json.dumps({**CFG.to_dict(), "lr": 0.5}))  # hash left as it was
    with pytest.raises(ValueError, match="stored config hash does not match its config"):
        load_checkpoint(saved)


def _with_state(path, edit):
    payload = _payload(path)
    edit(payload["state"])
    payload["state_sha256"] = state_digest(
        payload["state"]
    )  # consistent digest: the checks below must catch it
    torch.save(payload, path)


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: s[next(iter(s))].view(-1).__setitem__(0, float("nan")), "holds non-finite values"),
        (lambda s: s[next(iter(s))].view(-1).__setitem__(0, float("inf")), "holds non-finite values"),
        (
            lambda s: s.__setitem__(next(iter(s)), s[next(iter(s))].double()),
            "is torch.float64 .* needs torch.float32",
        ),
        (lambda s: s.__setitem__(next(iter(s)), s[next(iter(s))][:1]), r"needs torch.float32 \("),
        (lambda s: s.pop(next(iter(s))), "weights do not fit its config"),
    ],
)
def test_weights_that_do_not_fit(saved, edit, match):
    _with_state(saved, edit)
    with pytest.raises(ValueError, match=match):
        load_checkpoint(saved, device="cpu")


def test_a_protocol_0_pickle_calling_os_system_is_not_run(tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    evil.write_bytes(f"cposix\nsystem\n(Vtouch {marker}\ntR.".encode())
    with pytest.raises(ValueError, match="truncated, corrupt or unsafe"):
        load_checkpoint(evil)
    assert not marker.exists()


def test_a_save_removes_what_a_killed_save_left(saved, model):
    dead = saved.parent / f".{saved.name}.999999999.tmp"  # no such process
    alive = saved.parent / f".{saved.name}.{os.getppid()}.tmp"  # a live process's: left alone
    other = saved.parent / ".other.pt.999999999.tmp"  # another checkpoint's
    for p in (dead, alive, other):
        p.write_bytes(b"partial")
    save_checkpoint(saved, model, CFG, {"generation": 2})
    assert not dead.exists() and alive.exists() and other.exists()
    assert load_checkpoint(saved, device="cpu")[2] == {"generation": 2}
