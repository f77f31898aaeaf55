"""LCD-v0 / LCD-Tiny-v0 against Gymnasium's and stable-baselines3's conventions."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from lcd_env import ENV_IDS, STATE_NAMES, LifelongChangeDetectionEnv
from lcd_env.encoding import N_FEATURES


def test_registered_ids_and_json_spec():
    for env_id in ENV_IDS:
        assert env_id in gym.registry
    env = gym.make("LCD-v0", workspace="living_room")  # constructing does not drive or train
    assert env.unwrapped.preset == "quick" and env.unwrapped.workspace == "living_room"
    k = env.unwrapped.max_candidates
    assert env.action_space == gym.spaces.MultiBinary(k + 1)
    assert env.observation_space["candidates"].shape == (k, N_FEATURES)
    assert env.observation_space["state"].shape == (len(STATE_NAMES),)
    assert all(s.dtype == np.float32 for s in env.observation_space.values())
    spec = json.loads(env.spec.to_json())
    assert spec["id"] == "LCD-v0" and spec["kwargs"]["workspace"] == "living_room"
    assert gym.spec("LCD-v0").max_episode_steps >= env.unwrapped.rounds
    env.close()
    fast = gym.make("LCD-Fast-v0", workspace="living_room", lifelong={"threshold": 0.4})
    cfg = fast.unwrapped.cfg  # the fast budget, with the caller's overrides on top
    assert (cfg.retrain_iterations, cfg.filter_epochs, cfg.synthetic_pairs, cfg.threshold) == (50, 2, 64, 0.4)
    assert fast.action_space == env.action_space and fast.observation_space == env.observation_space
    assert json.loads(fast.spec.to_json())["kwargs"]["budget"] == "fast"
    assert env.unwrapped.cfg.retrain_iterations is None  # LCD-v0: the preset's own
    fast.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"workspace": "kitchen"}, "valid: random, convenience_store"),
        ({"preset": "huge"}, "valid presets: tiny, quick, paper"),
        ({"test_group": 3}, "test_group must be 1, 2 or 'random'"),
        ({"rounds": 0}, "rounds must be an int"),
        ({"reward_mode": "sparse"}, "valid: delta, final"),
        ({"max_candidates": 0}, "max_candidates must be an int >= 1"),
        ({"render_mode": "human"}, "valid: rgb_array"),
        ({"lifelong": {"threshold": 2.0}}, "threshold must be in (0, 1)"),
        ({"lifelong": {"retrain_steps": 5}}, "unknown lifelong setting(s) 'retrain_steps'; valid: align,"),
        ({"lifelong": {"preset": "quick"}}, "without 'preset' (pass preset=...)"),
        ({"budget": "tiny"}, "unknown budget 'tiny'; valid: preset, fast"),
    ],
)
def test_bad_constructor_arguments_name_the_valid_ones(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        LifelongChangeDetectionEnv(**{"preset": "tiny", **kwargs})


def test_gymnasium_check_env(tiny_kwargs):
    # one drive per episode: the checker resets 13 times, and a reset simulates every drive of the
    # episode (two-drive episodes: test_same_seed_same_actions_same_episode, test_sb3_check_env)
    env = gym.make("LCD-Tiny-v0", render_mode="rgb_array", rounds=1, **tiny_kwargs)
    gym_check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_sb3_check_env(tiny_kwargs):
    env = gym.make("LCD-Tiny-v0", **tiny_kwargs)
    sb3_check_env(env, warn=True)
    env.close()


def _episode(kwargs, seed, actions_seed):
    env = gym.make("LCD-Tiny-v0", **kwargs)
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(actions_seed)
    trace = [(obs, info)]
    done = False
    while not done:
        action = rng.integers(0, 2, env.action_space.n).astype(np.int8)
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((obs, reward, terminated, truncated, info))
        done = terminated or truncated
    env.close()
    return trace


def _assert_equal(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_equal(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_equal(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_same_seed_same_actions_same_episode(tiny_kwargs):
    # seed 1: a room of the seed pool, whose generation 1 the session has cached (a freshly trained one
    # equals the cached one: lcd/test_generic.py, and the kill-and-resume runs of tests/reliability)
    first = _episode(tiny_kwargs, seed=1, actions_seed=1)
    second = _episode(tiny_kwargs, seed=1, actions_seed=1)
    _assert_equal(first, second)
    assert first[-1][2] is True  # terminated after the last drive
    assert "test_f_score" in first[-1][4] and "test_f_score" not in first[1][4]


def test_episode_return_is_final_minus_initial_validation_f(tiny_kwargs):
    trace = _episode(tiny_kwargs, seed=0, actions_seed=2)
    initial = trace[0][1]["f_score"]
    final = trace[-1][4]["f_score"]
    assert sum(step[1] for step in trace[1:]) == pytest.approx(final - initial, abs=1e-9)
    assert trace[-1][4]["generation"] == 1 + len(trace) - 1


def test_final_reward_mode(tiny_kwargs):
    trace = _episode({**tiny_kwargs, "reward_mode": "final"}, seed=0, actions_seed=2)
    assert all(step[1] == 0.0 for step in trace[1:-1])
    assert trace[-1][1] == pytest.approx(trace[-1][4]["f_score"])


def test_observation_padding_masks_and_truth(tiny_kwargs):
    env = gym.make("LCD-Tiny-v0", **{**tiny_kwargs, "max_candidates": 8})
    obs, info = env.reset(seed=0)
    n = int(obs["valid"].sum())
    assert n == min(8, info["candidates"]) and info["truncated"] == info["candidates"] - n
    assert np.all(obs["candidates"][n:] == 0) and np.all(obs["valid"][n:] == 0)
    masks = env.unwrapped.action_masks().reshape(-1, 2)
    assert masks.shape == (9, 2) and masks[:, 0].all()
    assert masks[:n, 1].all() and not masks[n:-1, 1].any() and masks[-1, 1]
    truth = env.unwrapped.candidate_truth()
    assert truth.shape == (8,) and not truth[n:].any()
    # admit bits on padded slots are ignored: the same as leaving them at 0
    ones = np.ones(9, np.int8)
    _, _, _, _, info_ones = env.step(ones)
    assert info_ones["admitted"] == n
    env.close()


def test_render_is_a_four_panel_picture(tiny_kwargs):
    env = gym.make("LCD-Tiny-v0", render_mode="rgb_array", **tiny_kwargs)
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.shape[1] >= 4 * 240  # four panels, upscaled to at least 240 px each
    env.close()


BAD_ACTIONS = [
    (np.ones(5, np.int8), r"shape \(65,\)"),
    (np.ones((65, 1), np.int8), r"shape \(65,\)"),
    (np.full(65, 0.5, np.float32), "entries must be 0 or 1"),
    (np.full(65, np.nan, np.float32), "entries must be 0 or 1"),
    (np.full(65, 2, np.int64), "entries must be 0 or 1"),
    (np.array(["1"] * 65), "dtype"),
    ([[1, 0], [1]], "0/1 array"),
]


def test_bad_actions_raise_value_error_with_the_space(tiny_kwargs):
    """Every bad action in turn on one live episode: each raises, naming the space, and leaves the observation
    (the drive's step and generation in it) as it was; then a valid action is the episode's first step."""
    env = gym.make("LCD-Tiny-v0", **tiny_kwargs)
    env.reset(seed=0)
    raw = env.unwrapped
    before = raw._observation()
    for action, message in BAD_ACTIONS:
        with pytest.raises(ValueError, match=message) as err:
            raw.step(action)
        assert "MultiBinary(65)" in str(err.value)
        after = raw._observation()
        for key in before:
            np.testing.assert_array_equal(after[key], before[key], err_msg=f"{key} after {action!r}")
        assert raw.run.generation == 1
    obs, reward, terminated, _, info = raw.step(np.zeros(65, np.int8))  # the episode is intact
    assert np.isfinite(reward) and not terminated and info["generation"] == 2
    env.close()


def test_step_before_reset_and_after_the_end_raise(tiny_kwargs):
    env = gym.make("LCD-Tiny-v0", **{**tiny_kwargs, "rounds": 1}).unwrapped
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(65, np.int8))
    env.reset(seed=0)
    *_, terminated, _, _ = env.step(np.zeros(65, np.int8))
    assert terminated
    with pytest.raises(RuntimeError, match="episode ended"):
        env.step(np.zeros(65, np.int8))
    with pytest.raises(RuntimeError, match="no drive is observed"):
        env.candidate_truth()
    env.close()


def test_reset_options(tiny_kwargs):
    env = gym.make("LCD-Tiny-v0", **tiny_kwargs)
    # the convenience store: a room whose generation 1 tests/agents cached (test_learned_lcd's seed draws)
    _, info = env.reset(seed=0, options={"workspace": "convenience_store", "test_group": 1})
    assert info["dataset"] == "CS-1"
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(seed=0, options={"room": "x"})
    with pytest.raises(ValueError, match="unknown workspace"):
        env.reset(seed=0, options={"workspace": "garage"})
    env.close()


def test_a_workspace_pool_draws_one_of_its_kinds_and_bad_pools_are_refused(tiny_kwargs):
    from lcd_env.settings import check_workspace, workspace_pool

    assert check_workspace("CS,LR") == "convenience_store,living_room"
    assert workspace_pool("convenience_store,living_room") == ("convenience_store", "living_room")
    assert len(workspace_pool("random")) == 4 and check_workspace("LR") == "living_room"
    with pytest.raises(ValueError, match="names a kind twice"):
        check_workspace("LR,living_room")
    with pytest.raises(ValueError, match="unknown workspace 'LR,garage'"):
        check_workspace("LR,garage")
    env = gym.make("LCD-Tiny-v0", **{**tiny_kwargs, "workspace": "living_room,convenience_store"})
    _, info = env.reset(seed=0)
    assert info["workspace"] in ("living_room", "convenience_store")
    env.close()
