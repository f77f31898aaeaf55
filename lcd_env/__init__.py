"""The Gymnasium framing of lifelong change detection: one step is one drive.

``import lcd_env`` registers ``LCD-v0`` (quick preset), ``LCD-Fast-v0``
(quick, a sixth of the decoder retraining) and ``LCD-Tiny-v0`` (tiny preset,
for tests)::

    import gymnasium as gym
    import lcd_env  # noqa: F401  (registers the ids)

    env = gym.make("LCD-v0", workspace="living_room")

Vector envs may fork their workers (Gymnasium's ``AsyncVectorEnv`` default on
Linux, SB3's ``SubprocVecEnv(start_method="fork")``) after this process ran
torch: ``lcd_env.forking`` makes that safe.
"""

from lcd_env import forking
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

forking.install()  # forked vector-env workers must not inherit torch's OpenMP pool (lcd_env.forking)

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
