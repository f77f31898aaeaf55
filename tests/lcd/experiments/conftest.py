"""Shared fixtures: one torch thread (the machine is shared), a fast detector budget, hand-made rows."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import pytest
import torch

import lcd.experiments.paper as paper
import lcd.lifelong.run as lifelong_run
from lcd.detect.config import DetectorConfig, detector_config


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def fast_budget(monkeypatch: pytest.MonkeyPatch) -> DetectorConfig:
    """The tiny detector with a few training steps, in the experiment and in the lifelong loop."""
    fast = replace(detector_config("tiny"), gen1_iterations=4, retrain_iterations=2)
    monkeypatch.setattr(paper, "detector_config", lambda preset: fast)
    monkeypatch.setattr(lifelong_run, "detector_config", lambda preset: fast)
    return fast


def make_row(dataset: str, seed: int, method: str, f: float, generation: int | None = None) -> dict[str, Any]:
    """A result row with only what the tables and figures read."""
    gen = generation if generation is not None else {"generic": 1, "supervised": None}.get(method, 2)
    return {"dataset": dataset, "seed": seed, "method": method, "generation": gen, "f_score": f,
            "precision": f, "recall": f}  # fmt: skip
