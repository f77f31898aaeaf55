"""Detector checkpoints that load without unpickling arbitrary objects.

A checkpoint is one ``torch.save`` file holding only tensors and strings::

    {"format": "lcd.detect/2", "config_json": str, "config_hash": str,
     "extra_json": str, "state": {name: tensor}, "state_sha256": str}

``state_sha256`` is a SHA-256 of every tensor's name, dtype, shape and bytes:
torch's zip reader checks no CRC, so without it a flipped byte in a weight
loads silently (measured: 375 of 401 single-byte flips spread over a tiny
checkpoint did). Format ``lcd.detect/1`` files (no digest) still load.

and is read with ``torch.load(weights_only=True)``, which refuses any other
pickled object (a malicious file raises instead of running code). Reading
checks every field's type, the config hash, the weights' names, shapes,
dtypes and finiteness, and names what is wrong. Writes are atomic: a
temporary file ``.NAME.PID.tmp`` in the same folder, fsync, ``os.replace``,
fsync of the folder; a later save of the same path removes the temporary
files that dead processes left.
"""

from __future__ import annotations

import hashlib
import json
import os
from typing import Any

import torch

from lcd.atomic import fsync_folder
from lcd.detect.config import DetectorConfig, config_hash, differing_fields
from lcd.detect.cscd import CSCDNet
from lcd.device import get_device
from lcd.faults import fault_point

__all__ = ["FORMAT", "load_checkpoint", "save_checkpoint", "state_digest"]

FORMAT = "lcd.detect/2"
_FORMATS = ("lcd.detect/1", FORMAT)  # readable formats; /1 has no state_sha256


def state_digest(state: dict[str, torch.Tensor]) -> str:
    """SHA-256 over every tensor's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()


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
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    payload = {
        "format": FORMAT,
        "config_json": json.dumps(config.to_dict(), sort_keys=True),
        "config_hash": config_hash(config),
        "extra_json": extra_json,
        "state": state,
        "state_sha256": state_digest(state),
    }
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    _remove_stale_temps(folder, os.path.basename(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        fault_point("checkpoint.temp_written")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    fault_point("checkpoint.replaced")
    fsync_folder(folder)


def _remove_stale_temps(folder: str, name: str) -> None:
    """Delete ``.NAME.PID.tmp`` files of ``name`` whose process is gone (a save killed midway)."""
    prefix = f".{name}."
    try:
        listing = os.listdir(folder)
    except OSError:
        return
    for entry in listing:
        pid = entry[len(prefix) : -len(".tmp")]
        if not (entry.startswith(prefix) and entry.endswith(".tmp") and pid.isdigit()):
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:  # its writer is dead: nobody will finish it
            try:
                os.unlink(os.path.join(folder, entry))
            except OSError:
                pass
        except OSError:  # alive under another user, or unknowable: leave it
            pass


def _read(path: str) -> dict[str, Any]:
    if not os.path.exists(path):
        raise FileNotFoundError(f"no checkpoint at {path!r}")
    if not os.path.isfile(path):
        raise ValueError(f"checkpoint {path!r} is not a regular file")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises RuntimeError, UnpicklingError, EOFError, ...
        raise ValueError(f"checkpoint {path!r} is truncated, corrupt or unsafe: {err}") from err
    keys = ("format", "config_json", "config_hash", "extra_json", "state")
    if not isinstance(payload, dict):
        raise ValueError(f"{path!r} is not an lcd detector checkpoint (holds a {type(payload).__name__})")
    missing = [k for k in keys if k not in payload]
    if missing:
        raise ValueError(f"{path!r} is not an lcd detector checkpoint (missing keys {missing})")
    if payload["format"] not in _FORMATS:
        raise ValueError(f"{path!r} has checkpoint format {payload['format']!r}, this lcd reads {_FORMATS}")
    for key in ("config_json", "config_hash", "extra_json"):
        if not isinstance(payload[key], str):
            raise ValueError(f"checkpoint {path!r}: {key} must be a str, got {type(payload[key]).__name__}")
    state = payload["state"]
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
        raise ValueError(f"checkpoint {path!r}: state must map parameter names to tensors")
    if payload["format"] != "lcd.detect/1":
        stored = payload.get("state_sha256")
        if not isinstance(stored, str):
            raise ValueError(f"checkpoint {path!r}: state_sha256 is missing")
        if stored != state_digest(state):
            raise ValueError(f"checkpoint {path!r} is corrupted: its weights do not match their state_sha256")
    return payload


def _json_field(payload: dict[str, Any], key: str, path: str) -> dict[str, Any]:
    try:
        value = json.loads(payload[key])
    except ValueError as err:
        raise ValueError(f"checkpoint {path!r}: {key} is not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise ValueError(f"checkpoint {path!r}: {key} must hold a JSON object, got {type(value).__name__}")
    return value


def _check_state(state: dict[str, torch.Tensor], model: CSCDNet, path: str) -> None:
    """The stored weights must be exactly the model's: names, shapes, dtypes, finite values."""
    own = model.state_dict()
    missing, unexpected = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    if missing or unexpected:
        raise ValueError(
            f"checkpoint {path!r}: weights do not fit its config (missing {missing[:5]}, "
            f"unexpected {unexpected[:5]})"
        )
    for name, want in own.items():
        got = state[name]
        if got.shape != want.shape or got.dtype != want.dtype:
            raise ValueError(
                f"checkpoint {path!r}: {name} is {got.dtype} {tuple(got.shape)}, its config "
                f"needs {want.dtype} {tuple(want.shape)}"
            )
        if got.is_floating_point() and not bool(torch.isfinite(got).all()):
            raise ValueError(f"checkpoint {path!r}: {name} holds non-finite values (NaN or infinity)")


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
        ValueError: truncated/corrupt/unsafe file, a field of the wrong type, an
            invalid config, hash mismatch, config different from ``expected_config``
            (names the fields), or weights that do not fit the stored config or
            are not finite (names the tensor).
    """
    path = os.fspath(path)
    payload = _read(path)
    try:
        cfg = DetectorConfig.from_dict(_json_field(payload, "config_json", path))
    except (TypeError, ValueError) as err:
        raise ValueError(f"checkpoint {path!r}: invalid detector config ({err})") from None
    if config_hash(cfg) != payload["config_hash"]:
        raise ValueError(f"checkpoint {path!r}: stored config hash does not match its config")
    if expected_config is not None:
        diff = differing_fields(cfg, expected_config)
        if diff:
            detail = ", ".join(
                f"{n}: file {getattr(cfg, n)!r} vs expected {getattr(expected_config, n)!r}" for n in diff
            )
            raise ValueError(f"checkpoint {path!r} was saved with a different config ({detail})")
    extra = _json_field(payload, "extra_json", path)
    dev = device if isinstance(device, torch.device) else get_device(device or "auto")
    # building the network draws initial weights from torch's global generator, which the loaded ones replace:
    # forked, so that loading a checkpoint leaves the caller's stream where it was (a PPO agent's action draws
    # then do not depend on whether a room's generation 1 came from the cache or was trained)
    with torch.random.fork_rng(devices=[]):
        model = CSCDNet(cfg)
    _check_state(payload["state"], model, path)
    model.load_state_dict(payload["state"])
    return model.to(dev).eval(), cfg, extra
