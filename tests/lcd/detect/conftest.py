"""Shared fixtures: one thread per test (the machine is shared), a trained tiny detector."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch

from lcd.data.pairs import PairBatch
from lcd.detect.config import DetectorConfig, detector_config
from lcd.detect.cscd import CSCDNet
from lcd.detect.toy import toy_pairs, toy_sampler
from lcd.detect.train import train_generation1
from lcd.seeding import child_rng


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def tiny_cfg() -> DetectorConfig:
    return detector_config("tiny")


@pytest.fixture(scope="session")
def trained_tiny(tiny_cfg: DetectorConfig) -> CSCDNet:
    """The tiny preset trained (generation 1) on toy rectangles, seed 0."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return train_generation1(tiny_cfg, toy_sampler(tiny_cfg.height, tiny_cfg.width), 0, False)
    finally:
        torch.set_num_threads(before)


@pytest.fixture(scope="session")
def toy_test_pairs(tiny_cfg: DetectorConfig) -> PairBatch:
    return toy_pairs(child_rng(1, "test"), 32, tiny_cfg.height, tiny_cfg.width)
