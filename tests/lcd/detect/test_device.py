"""Device selection."""

from __future__ import annotations

import pytest
import torch

from lcd.device import get_device


def test_cpu_and_auto() -> None:
    assert get_device("cpu") == torch.device("cpu")
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert get_device().type == expected


def test_bad_preference() -> None:
    with pytest.raises(ValueError, match="unknown device"):
        get_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            get_device("cuda")


def test_lcd_device_decides_auto(monkeypatch) -> None:
    monkeypatch.setenv("LCD_DEVICE", "cpu")
    assert get_device() == torch.device("cpu")
    assert get_device("cpu") == torch.device("cpu")
    monkeypatch.setenv("LCD_DEVICE", "gpu0")
    with pytest.raises(ValueError, match="LCD_DEVICE='gpu0' is not a device; valid: cpu, cuda, cuda:N"):
        get_device()
    if not torch.cuda.is_available():
        monkeypatch.setenv("LCD_DEVICE", "cuda")
        with pytest.raises(ValueError, match="CUDA is not available"):
            get_device()
