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
