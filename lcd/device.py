"""The one place that decides which torch device the project computes on."""

from __future__ import annotations

import os

import torch

__all__ = ["DEVICE_ENV", "get_device"]

_VALID = ("auto", "cpu", "cuda")
DEVICE_ENV = "LCD_DEVICE"
"""What ``"auto"`` means when set (``lcd --device`` sets it): ``cpu``, ``cuda`` or ``cuda:N``."""


def get_device(preference: str = "auto") -> torch.device:
    """The torch device to compute on.

    Args:
        preference: ``"auto"`` (``$LCD_DEVICE`` when set, else CUDA when available,
            else CPU), ``"cpu"``, or ``"cuda"`` / ``"cuda:N"`` (a CUDA device, which
            must be available).

    Raises:
        ValueError: unknown preference, or CUDA asked for but not available.
    """
    pref = preference.strip().lower()
    if pref == "auto" and os.environ.get(DEVICE_ENV, "").strip().lower() not in ("", "auto"):
        preference = os.environ[DEVICE_ENV]
        pref = preference.strip().lower()
        if pref != "cpu" and pref != "cuda" and not pref.startswith("cuda:"):
            raise ValueError(f"{DEVICE_ENV}={preference!r} is not a device; valid: cpu, cuda, cuda:N")
    if pref == "auto":
        return torch.device("cuda") if torch.cuda.is_available() else torch.device("cpu")
    if pref == "cpu":
        return torch.device("cpu")
    if pref == "cuda" or pref.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise ValueError(f"device {preference!r} asked for, but CUDA is not available here")
        return torch.device(pref)
    valid = ", ".join(_VALID)
    raise ValueError(f"unknown device preference {preference!r}; valid: {valid}, cuda:N")
