"""agents/common/envs.py's generation-1 bookkeeping: PoolSeeds collects one digest per room and refuses a second.

A fake env stands in for the LCD env here (it only has to expose what PoolSeeds
reads: ``episode_seed``, ``episode_options`` and the reset info's
``gen1_sha256``); the real env's digests are checked in
tests/lcd_env/test_env_v1.py and tests/agents/test_learned_lcd.py.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.common.envs import PoolSeeds, gen1_digests


class Rooms(gym.Env[np.ndarray, int]):
    """Each seedless reset is the next of ``episodes`` ((seed, kind, digest)); its info names the digest."""

    observation_space = gym.spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, episodes: list[tuple[int, str, str | None]]) -> None:
        self.episodes, self._i = list(episodes), 0
        self.episode_seed: int | None = None
        self.episode_options: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        super().reset(seed=seed)
        if seed is None:
            self.episode_seed, kind, self._digest = self.episodes[self._i]
            self.episode_options, self._i = {"workspace": kind, "test_group": 1}, self._i + 1
        info = {} if self._digest is None else {"gen1_sha256": self._digest}
        return np.zeros(1, np.float32), info

    def step(self, action: int) -> Any:
        return np.zeros(1, np.float32), 0.0, True, False, {}


A, B, C = "a" * 64, "b" * 64, "c" * 64


def test_pool_seeds_collects_one_digest_per_room_over_groups_and_replays():
    env = PoolSeeds(
        Rooms([(0, "living_room", A), (3, "living_room", B), (0, "living_room", A), (0, "cs", C)])
    )
    for _ in range(3):
        env.reset()
    env.reset(options={"repeat": True})  # the replay of seed 0 in the living room: the same room
    env.reset()
    assert env.gen1_sha256 == {"0/living_room": A, "3/living_room": B, "0/cs": C}
    assert gen1_digests(Monitor(env)) == {"0/cs": C, "0/living_room": A, "3/living_room": B}  # under Monitor


def test_pool_seeds_refuses_a_room_with_a_second_digest_naming_the_room_and_both():
    env = PoolSeeds(Rooms([(2, "living_room", A), (2, "living_room", B)]))
    env.reset()
    with pytest.raises(ValueError, match=f"room 2/living_room: two generation-1 detectors, {A} and then {B}"):
        env.reset()


def test_an_env_without_a_detector_leaves_the_collection_empty():
    env = PoolSeeds(Rooms([(0, "toy", None)]))
    env.reset()
    assert env.gen1_sha256 == {}


def test_a_vec_env_merges_its_sub_envs_and_refuses_a_room_they_disagree_on():
    venv = DummyVecEnv([lambda: Monitor(PoolSeeds(Rooms([(0, "lr", A)]))),
                        lambda: Monitor(PoolSeeds(Rooms([(1, "lr", B)])))])  # fmt: skip
    venv.reset()
    assert gen1_digests(venv) == {"0/lr": A, "1/lr": B}
    venv = DummyVecEnv([lambda: PoolSeeds(Rooms([(0, "lr", A)])), lambda: PoolSeeds(Rooms([(0, "lr", C)]))])
    venv.reset()
    with pytest.raises(ValueError, match=f"room 0/lr: two generation-1 detectors, {A} and then {C}"):
        gen1_digests(venv)
