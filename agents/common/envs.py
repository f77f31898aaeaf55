"""The envs a trainer trains and evaluates on: training episodes from ``train_seeds`` only, evaluation on ``eval_seeds``.

:func:`make_env` builds the env a sidecar names (a registered LCD id, or the
toy); :func:`train_env` wraps it in :class:`PoolSeeds` (every episode drawn
from the env's ``seed_pool``), :func:`eval_env` in :class:`SeedCycle` (the
held-out seeds, round robin).
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np

from agents.common.sidecar import TOY_ID


class PoolSeeds(gym.Wrapper[Any, Any, Any, Any]):
    """Episode seeds always come from the env's ``seed_pool``: a seeded reset only seeds the draw.

    stable-baselines3 resets its envs with the model's seed; without this
    wrapper the first episode would run on that seed, a room outside the
    recorded training seeds.
    """

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """A drawn episode; ``options={"repeat": True}`` replays the last one (same seed, workspace, group).

        A replay leaves the draw's generator where it was, so the episodes drawn
        afterwards are those a run without replays would draw.
        """
        options = dict(options or {})
        if options.pop("repeat", False):
            inner = self.env.unwrapped
            if inner.episode_seed is None:  # type: ignore[attr-defined]
                raise RuntimeError("PoolSeeds: nothing to repeat before the first reset")
            state = copy.deepcopy(inner.np_random)
            try:
                return self.env.reset(seed=inner.episode_seed, options={**inner.episode_options, **options})  # type: ignore[attr-defined]
            finally:
                inner.np_random = state
        if seed is not None:
            self.env.unwrapped.np_random = np.random.default_rng(seed)
        return self.env.reset(seed=None, options=options or None)


class SeedCycle(gym.Wrapper[Any, Any, Any, Any]):
    """Every seedless reset takes the next of ``seeds``, round robin: evaluation on fixed held-out seeds."""

    def __init__(self, env: gym.Env[Any, Any], seeds: list[int]) -> None:
        super().__init__(env)
        self.seeds, self._i = list(seeds), 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        seed, self._i = self.seeds[self._i % len(self.seeds)], self._i + 1
        return self.env.reset(seed=seed, options=options)


def make_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    """The env of a sidecar: a registered LCD id, or :data:`TOY_ID` for the toy."""
    if env_id == TOY_ID:
        from agents.common.toy import ToyAdmissionEnv

        return ToyAdmissionEnv(**env_kwargs)
    import lcd_env  # noqa: F401  (registers the ids)

    return gym.make(env_id, **env_kwargs)


def train_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env[Any, Any]:
    """A training env: episode seeds from ``seed_pool`` only (see :class:`PoolSeeds`)."""
    env = make_env(env_id, env_kwargs)
    return env if env_id == TOY_ID else PoolSeeds(env)


def eval_env(env_id: str, env_kwargs: dict[str, Any], seeds: list[int]) -> gym.Env[Any, Any]:
    """An evaluation env cycling through ``seeds`` (held out from training)."""
    kwargs = {k: v for k, v in env_kwargs.items() if k != "seed_pool"}
    return SeedCycle(make_env(env_id, kwargs), seeds)
