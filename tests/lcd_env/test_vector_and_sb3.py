"""LCD-Tiny-v0 under Gymnasium's vector envs and stable-baselines3's SubprocVecEnv, PPO and MaskablePPO."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_episodes(tiny_kwargs, mode):
    # async: Gymnasium's default context (fork on Linux), after this process ran torch
    envs = gym.make_vec("lcd_env:LCD-Tiny-v0", num_envs=2, vectorization_mode=mode, **tiny_kwargs)
    obs, infos = envs.reset(seed=[0, 1])
    assert obs["candidates"].shape[0] == 2 and list(infos["seed"]) == [0, 1]
    ended = np.zeros(2, int)
    rng = np.random.default_rng(0)
    for _ in range(4):  # 2 drives per episode: both envs finish at least once
        obs, rewards, terminated, truncated, infos = envs.step(rng.integers(0, 2, (2, 65)).astype(np.int8))
        assert np.all(np.isfinite(rewards))
        ended += terminated | truncated
    assert np.all(ended >= 1)
    envs.close()


def test_sb3_subproc_vec_env_runs_episodes(tiny_kwargs):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    make = functools.partial(gym.make, "lcd_env:LCD-Tiny-v0", **tiny_kwargs)
    venv = SubprocVecEnv([make, make])
    venv.seed(0)  # seeds 0 and 1: rooms of the seed pool, cached once
    venv.reset()
    dones = 0
    for _ in range(4):
        _, rewards, done, infos = venv.step(np.ones((2, 65), np.int8))
        assert np.all(np.isfinite(rewards))
        dones += int(done.sum())
        for d, info in zip(done, infos):
            if d:
                assert "terminal_observation" in info and "test_f_score" in info
    assert dones >= 2
    venv.close()


@pytest.mark.parametrize("algo", ["ppo", "maskable-ppo"])
@pytest.mark.parametrize("steps", [4, pytest.param(300, marks=pytest.mark.slow)])
def test_ppo_and_maskable_ppo_learn_on_the_tiny_env(tiny_kwargs, algo, steps):
    if algo == "ppo":
        from stable_baselines3 import PPO as Algo
    else:
        from sb3_contrib import MaskablePPO as Algo

    env = gym.make("LCD-Tiny-v0", **{**tiny_kwargs, "max_candidates": 16})
    # 4 steps: one rollout of 2 two-drive episodes (an episode's end inside it), then one update of 2 epochs
    n_steps, batch_size = (4, 4) if steps == 4 else (32, 16)
    model = Algo(
        "MultiInputPolicy", env, n_steps=n_steps, batch_size=batch_size, n_epochs=2, seed=0, device="cpu"
    )
    model.learn(total_timesteps=steps)
    assert model.num_timesteps >= steps
    obs, _ = env.reset(seed=9)
    if algo == "ppo":
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (17,)
    else:
        action, _ = model.predict(obs, action_masks=env.unwrapped.action_masks(), deterministic=True)
        padded = obs["valid"] == 0
        assert not np.any(action[:-1][padded])  # the mask keeps padded slots at 0
    env.close()
