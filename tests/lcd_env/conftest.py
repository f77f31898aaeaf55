"""Shared fixtures: one generation-1 cache for every env test (the tiny detector is trained once)."""

from __future__ import annotations

import pytest

import lcd_env  # noqa: F401  (registers the ids)

FAST = {"retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}  # cheap steps for smoke tests


@pytest.fixture(scope="session")
def env_cache(gen1_cache: str) -> str:
    return gen1_cache


@pytest.fixture()
def tiny_kwargs(env_cache: str) -> dict:
    """Kwargs of a fast LCD-Tiny-v0: one room, cheap retraining."""
    return {
        "workspace": "living_room",
        "cache_dir": env_cache,
        "seed_pool": [0, 1],  # seedless resets reuse two cached rooms
        "lifelong": {"threshold": 0.2, **FAST},
    }


@pytest.fixture(scope="session")
def v1_kwargs(env_cache: str) -> dict:
    """Kwargs of a fast lifelong-protocol env (LCD-Tiny-v1 and v2): one room, cheap retraining."""
    return {"workspace": "living_room", "cache_dir": env_cache, "seed_pool": [0],
            "lifelong": {"threshold": 0.2, **FAST}}  # fmt: skip
