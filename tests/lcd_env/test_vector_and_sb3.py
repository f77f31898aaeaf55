"""LCD-Tiny-v0 under Gymnasium's vector envs and stable-baselines3's SubprocVecEnv, PPO and MaskablePPO."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_episodes(tiny_kwargs, mode):
    # async workers must not be forked from a process that ran torch (its OpenMP pool hangs after fork)
    vector_kwargs = {"context": "forkserver"} if mode == "async" else {}
    envs = gym.make_vec(
        "lcd_env:LCD-Tiny-v0", num_envs=2, vectorization_mode=mode, vector_kwargs=vector_kwargs, **tiny_kwargs
    )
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
@pytest.mark.parametrize("steps", [32, pytest.param(300, marks=pytest.mark.slow)])
def test_ppo_and_maskable_ppo_learn_on_the_tiny_env(tiny_kwargs, algo, steps):
    if algo == "ppo":
        from stable_baselines3 import PPO as Algo
    else:
        from sb3_contrib import MaskablePPO as Algo

    env = gym.make("LCD-Tiny-v0", **{**tiny_kwargs, "max_candidates": 16})
    model = Algo("MultiInputPolicy", env, n_steps=32, batch_size=16, n_epochs=2, seed=0, device="cpu")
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


def test_fork_warning_waits_for_an_env_in_the_child():
    """A fork of a process that ran the detector is marked; only an LCD env reset in the child warns."""
    import os
    import warnings

    import lcd_env.env as env_mod

    saved = env_mod.torch_ran_here
    env_mod.torch_ran_here = True
    try:
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: no torch, only the flag and the warning
            os.close(read)
            marked = env_mod.forked_after_torch
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                env_mod.warn_if_forked_after_torch()
                env_mod.warn_if_forked_after_torch()  # once
            os.write(write, f"{marked} {len(caught)} {'forkserver' in str(caught[0].message)}".encode())
            os._exit(0)
        os.close(write)
        os.waitpid(pid, 0)
        assert os.read(read, 200).decode() == "True 1 True"
        os.close(read)
    finally:
        env_mod.torch_ran_here = saved
    assert not env_mod.forked_after_torch  # the parent is not marked
