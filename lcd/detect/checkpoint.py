"""Detector checkpoints that load without unpickling arbitrary objects.

A checkpoint is one ``torch.save`` file holding only tensors and strings::

    {"format": "lcd.detect/1", "config_json": str, "config_hash": str,
     "extra_json": str, "state": {name: tensor}}

and is read with ``torch.load(weights_only=True)``, which refuses any other
pickled object (a malicious file raises instead of running code). Writes are
atomic: a temp file in the same folder, fsync, ``os.replace``.
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import Any

import torch

from lcd.detect.config import DetectorConfig, config_hash, differing_fields
from lcd.detect.cscd import CSCDNet
from lcd.device import get_device

__all__ = ["FORMAT", "load_checkpoint", "save_checkpoint"]

FORMAT = "lcd.detect/1"


def save_checkpoint(
    path: str | os.PathLike[str],
    model: CSCDNet,
    config: DetectorConfig,
    extra: dict[str, Any] | None = None,
) -> None:
    """Write ``model``'s weights, ``config`` and JSON-able ``extra`` to ``path`` atomically.

    Raises:
        ValueError: ``extra`` is not JSON-serialisable, or ``config`` does not
            describe ``model``'s architecture.
    """
    diff = differing_fields(model.cfg, config)
    if diff:
        raise ValueError(f"config differs from the model's own config in {diff}")
    try:
        extra_json = json.dumps(extra if extra is not None else {}, sort_keys=True)
    except (TypeError, ValueError) as err:
        raise ValueError(f"checkpoint extra must be JSON-serialisable: {err}") from err
    payload = {
        "format": FORMAT,
        "config_json": json.dumps(config.to_dict(), sort_keys=True),
        "config_hash": config_hash(config),
        "extra_json": extra_json,
        "state": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
    }
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".ckpt-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(folder)


def _fsync_dir(folder: str) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _read(path: str) -> dict[str, Any]:
    if not os.path.exists(path):
        raise FileNotFoundError(f"no checkpoint at {path!r}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises RuntimeError, UnpicklingError, EOFError, ...
        raise ValueError(f"checkpoint {path!r} is truncated, corrupt or unsafe: {err}") from err
    keys = {"format", "config_json", "config_hash", "extra_json", "state"}
    if not isinstance(payload, dict) or not keys <= set(payload):
        raise ValueError(f"{path!r} is not an lcd detector checkpoint (missing keys)")
    if payload["format"] != FORMAT:
        raise ValueError(f"{path!r} has checkpoint format {payload['format']!r}, want {FORMAT!r}")
    return payload


def load_checkpoint(
    path: str | os.PathLike[str],
    expected_config: DetectorConfig | None = None,
    device: str | torch.device | None = None,
) -> tuple[CSCDNet, DetectorConfig, dict[str, Any]]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: checkpoint file.
        expected_config: if given, the stored config must equal it.
        device: where to put the model (default: :func:`lcd.device.get_device`).

    Returns:
        ``(model, config, extra)`` with the model in eval mode.

    Raises:
        FileNotFoundError: no file at ``path``.
        ValueError: truncated/corrupt/unsafe file, hash mismatch, config
            different from ``expected_config`` (names the fields), or weights
            that do not fit the stored config.
    """
    path = os.fspath(path)
    payload = _read(path)
    cfg_json = payload["config_json"]
    cfg = DetectorConfig.from_dict(json.loads(cfg_json))
    if config_hash(cfg) != payload["config_hash"]:
        raise ValueError(f"checkpoint {path!r}: stored config hash does not match its config")
    if expected_config is not None:
        diff = differing_fields(cfg, expected_config)
        if diff:
            detail = ", ".join(
                f"{n}: file {getattr(cfg, n)!r} vs expected {getattr(expected_config, n)!r}" for n in diff
            )
            raise ValueError(f"checkpoint {path!r} was saved with a different config ({detail})")
    dev = device if isinstance(device, torch.device) else get_device(device or "auto")
    model = CSCDNet(cfg)
    try:
        model.load_state_dict(payload["state"])
    except RuntimeError as err:
        raise ValueError(f"checkpoint {path!r}: weights do not fit its config: {err}") from err
    return model.to(dev).eval(), cfg, json.loads(payload["extra_json"])
