"""The Gymnasium framing of lifelong change detection: one step is one drive.

``import lcd_env`` registers ``LCD-v0`` (quick preset), ``LCD-Fast-v0``
(quick, a sixth of the decoder retraining) and ``LCD-Tiny-v0`` (tiny preset,
for tests)::

    import gymnasium as gym
    import lcd_env  # noqa: F401  (registers the ids)

    env = gym.make("LCD-v0", workspace="living_room")
"""

import os

from lcd_env.encoding import STATE_NAMES, decode_action, encode_features
from lcd_env.env import (
    BUDGETS,
    FAST_BUDGET,
    MAX_ROUNDS,
    REWARD_MODES,
    LifelongChangeDetectionEnv,
    default_cache_dir,
)
from lcd_env.registration import ENV_IDS, register_envs

register_envs()


def _mark_forked_child() -> None:
    """After a fork: remember it if the parent had run the detector; the env warns on its first reset.

    Warning at the fork itself would be a false alarm for the many children that
    exec another program at once (Ray's and subprocess's helpers among them).
    """
    from lcd_env import env as _env

    if _env.torch_ran_here:
        _env.forked_after_torch = True


os.register_at_fork(after_in_child=_mark_forked_child)

__all__ = [
    "BUDGETS",
    "ENV_IDS",
    "FAST_BUDGET",
    "MAX_ROUNDS",
    "REWARD_MODES",
    "STATE_NAMES",
    "LifelongChangeDetectionEnv",
    "decode_action",
    "default_cache_dir",
    "encode_features",
    "register_envs",
]
