"""The episode rows' admission counts against ground truth (evaluation only), on LCD-Tiny-v1."""

import gymnasium as gym
import numpy as np

import lcd_env  # noqa: F401  (registers the ids)
from agents.baselines import make_baseline
from agents.evaluation.episode import admission_truth, run_episode

FAST = {"retrain_iterations": 4, "filter_epochs": 1, "synthetic_pairs": 8}


def test_rows_count_real_and_admitted_candidates_and_oracle_touch_admits_exactly_the_real(gen1_cache):
    env = gym.make("LCD-Tiny-v1", workspace="living_room", cache_dir=gen1_cache, seed_pool=[0], rounds=1,
                   lifelong={"threshold": 0.2, **FAST})  # fmt: skip
    try:
        touch = run_episode(env, make_baseline("oracle-touch", env), 0)
        paper = run_episode(env, make_baseline("paper", env), 0)
        assert touch.steps[0]["candidates"] == paper.steps[0]["candidates"] > 0  # the same first drive
        for row in touch.steps:
            assert row["admitted_touching"] == row["admitted_slots"] == row["real_candidates"]
        first = paper.steps[0]
        assert (
            first["admitted_slots"] == first["candidates"] - first["truncated"]
        )  # the paper admits every slot
        assert first["admitted_touching"] == touch.steps[0]["real_candidates"] < first["admitted_slots"]
        obs, _ = env.reset(seed=0)
        none = admission_truth(env, obs, np.zeros(env.action_space.shape, np.int8))
        assert none["admitted_slots"] == none["admitted_touching"] == 0
    finally:
        env.close()
