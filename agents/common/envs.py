"""The envs a trainer trains and evaluates on: training episodes from ``train_seeds`` only, evaluation on ``eval_seeds``.

:func:`make_env` builds the env a sidecar names (a registered LCD id, or the
toy); :func:`train_env` wraps it in :class:`PoolSeeds` (every episode drawn
from the env's ``seed_pool``; it also collects the identity of every room's
generation-1 detector, the sidecar's ``gen1_sha256``: :func:`gen1_digests`),
:func:`eval_env` in :class:`SeedCycle` (the held-out seeds, round robin).
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from typing import Any

import gymnasium as gym
import numpy as np

from agents.common.sidecar import TOY_ID

GEN1 = "gen1_sha256"  # the reset info's key, PoolSeeds' attribute and the sidecar's field


def room_key(env: gym.Env[Any, Any]) -> str:
    """The room of ``env``'s current episode, ``"<episode seed>/<workspace kind>"`` (the seed and the kind
    decide the room, and with them its generation-1 detector; the test group does not)."""
    inner = env.unwrapped
    return f"{inner.episode_seed}/{inner.episode_options['workspace']}"  # type: ignore[attr-defined]


def add_gen1(digests: dict[str, str], key: str, digest: str) -> None:
    """Record room ``key``'s generation-1 digest in ``digests``; ``ValueError`` when it holds another one."""
    if digests.setdefault(key, digest) != digest:
        raise ValueError(
            f"room {key}: two generation-1 detectors, {digests[key]} and then {digest}; the generation-1 "
            "cache is inconsistent (one room must always get the same detector)"
        )


def merge_gen1(parts: Iterable[dict[str, str]]) -> dict[str, str]:
    """One digest per room from several collections (the sub-envs of a VecEnv), by key; ``ValueError`` on a
    room with two."""
    merged: dict[str, str] = {}
    for part in parts:
        for key, digest in part.items():
            add_gen1(merged, key, digest)
    return dict(sorted(merged.items()))


def gen1_digests(env: Any) -> dict[str, str]:
    """The generation-1 digests, by room, of the episodes a training env reset: its :class:`PoolSeeds` layer's,
    found under any wrapper (Monitor ...); of every sub-env for a VecEnv (``get_attr``), merged."""
    if hasattr(env, "get_attr") and hasattr(env, "num_envs"):  # a stable-baselines3 VecEnv
        return merge_gen1(env.get_attr(GEN1))
    return merge_gen1([env.get_wrapper_attr(GEN1)])


class PoolSeeds(gym.Wrapper[Any, Any, Any, Any]):
    """Episode seeds always come from the env's ``seed_pool``: a seeded reset only seeds the draw.

    stable-baselines3 resets its envs with the model's seed; without this
    wrapper the first episode would run on that seed, a room outside the
    recorded training seeds. ``gen1_sha256`` collects, by room
    (:func:`room_key`), the generation-1 digest of every episode reset (the
    reset info's ``gen1_sha256``); a room seen with two raises ``ValueError``.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.gen1_sha256: dict[str, str] = {}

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
                out = self.env.reset(seed=inner.episode_seed, options={**inner.episode_options, **options})  # type: ignore[attr-defined]
            finally:
                inner.np_random = state
        else:
            if seed is not None:
                self.env.unwrapped.np_random = np.random.default_rng(seed)
            out = self.env.reset(seed=None, options=options or None)
        if GEN1 in out[1]:
            add_gen1(self.gen1_sha256, room_key(self.env), out[1][GEN1])
        return out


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
