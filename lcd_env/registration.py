"""The registered ids, in one place: ``LCD-v0`` (quick preset), ``LCD-Fast-v0`` (quick, a smaller retraining
budget for agents that need many steps) and ``LCD-Tiny-v0`` (tiny preset, for tests): the paper's protocol;
``LCD-v1`` and ``LCD-Tiny-v1``: the lifelong protocol (several drives, rejection that teaches); ``LCD-v2`` and
``LCD-Tiny-v2``: its revision (each retraining at a rate falling to 0)."""

from __future__ import annotations

import gymnasium as gym

from lcd_env.env import MAX_ROUNDS

ENTRY_POINT = "lcd_env.env:LifelongChangeDetectionEnv"
ENV_IDS: dict[str, dict[str, object]] = {
    "LCD-v0": {"preset": "quick"},
    "LCD-Fast-v0": {"preset": "quick", "budget": "fast"},
    "LCD-Tiny-v0": {
        "preset": "tiny",
        "rounds": 2,
        "lifelong": {"threshold": 0.2},
    },  # an untrained tiny detector is unsure
    "LCD-v1": {"preset": "quick", "protocol": "v1", "rounds": 5, "seen_test": True},
    "LCD-Tiny-v1": {
        "preset": "tiny",
        "protocol": "v1",
        "rounds": 2,
        "seen_test": True,
        "lifelong": {"threshold": 0.2},
    },
    "LCD-v2": {"preset": "quick", "protocol": "v2", "rounds": 5, "seen_test": True},
    "LCD-Tiny-v2": {
        "preset": "tiny",
        "protocol": "v2",
        "rounds": 2,
        "seen_test": True,
        "lifelong": {"threshold": 0.2},
    },
}


def register_envs() -> None:
    """Register every id of ``ENV_IDS`` with Gymnasium (idempotent)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=ENTRY_POINT, max_episode_steps=MAX_ROUNDS, kwargs=dict(kwargs))
