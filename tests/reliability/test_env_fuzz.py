"""Property-based tests of LCD-Tiny-v0: whatever an agent sends, the env works or raises its documented error.

Invalid actions (wrong shape, dtype, NaN, values outside {0, 1}) must raise
``ValueError`` before anything is committed; stepping a finished episode or
before reset raises ``RuntimeError``; valid actions (admit bits on padded
slots included) work; a reset in the middle of an episode starts a clean
one. After every sequence the episode's knowledge base verifies clean and
holds exactly one generation per completed step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import lcd_env  # noqa: F401  (registers the ids)
from lcd.kb import verify

K = 16  # candidate slots: a small action space keeps examples readable
FAST = {"threshold": 0.2, "retrain_iterations": 2, "filter_epochs": 1, "synthetic_pairs": 4}

FUZZ_COUNTS = {"sequences": 0, "operations": 0}

valid_action = st.lists(st.integers(0, 1), min_size=K + 1, max_size=K + 1).map(lambda v: np.array(v, np.int8))
float_action = valid_action.map(lambda a: a.astype(np.float32))  # what stable-baselines3 sends
bool_action = valid_action.map(lambda a: a.astype(bool))
bad_shape = st.integers(0, 3 * K).filter(lambda n: n != K + 1).map(lambda n: np.ones(n, np.int8))
bad_rank = st.just(np.ones((K + 1, 1), np.int8))
bad_values = st.sampled_from([np.nan, np.inf, -1.0, 0.5, 2.0, 1e9]).map(
    lambda v: np.concatenate([np.zeros(K, np.float32), [v]]).astype(np.float32)
)
bad_dtype = st.sampled_from([np.array(["1"] * (K + 1)), np.array([None] * (K + 1), object),
                             np.full(K + 1, 1 + 0j)])  # fmt: skip
not_array = st.sampled_from([None, "admit all", {"admit": 1}, [[1, 0], [1]], 3.5])

operation = st.one_of(
    st.tuples(st.just("step"), valid_action),
    st.tuples(st.just("step"), float_action),
    st.tuples(st.just("step"), bool_action),
    st.tuples(st.just("bad"), st.one_of(bad_shape, bad_rank, bad_values, bad_dtype, not_array)),
    st.tuples(st.just("reset"), st.sampled_from([0, 1])),
)


@pytest.fixture(scope="module")
def env(shared_gen1_cache):
    # the session's cache, not tests/reliability's: the env tests cached these two rooms before
    e = gym.make("LCD-Tiny-v0", workspace="living_room", test_group=1, max_candidates=K,
                 cache_dir=shared_gen1_cache, seed_pool=[0, 1], lifelong=FAST)  # fmt: skip
    yield e
    e.close()
    print(f"\nenv fuzz: {FUZZ_COUNTS['sequences']} sequences, {FUZZ_COUNTS['operations']} operations")


def _check_run(env, steps_done: int) -> None:
    run = env.unwrapped.run
    report = verify(run.root / "kb")
    assert report.ok, str(report)
    assert run.generation == 1 + steps_done  # one generation per completed step, none half there


ONES, ZEROS = np.ones(K + 1, np.int8), np.zeros(K + 1, np.int8)
NAN = np.concatenate([np.zeros(K, np.float32), [np.nan]]).astype(np.float32)


# Two explicit sequences hold every transition, whatever the 15 drawn ones hold (25 drawn ones missed a bad
# action after the end in 19% of runs, a whole episode after a mid-episode reset in 59%; 15 in 25% and 61%):
# a bad action mid-episode, the end, a bad and a valid action after it, a reset after the end to the other
# room; a reset mid-episode, then a whole episode of the sb3 (float) and bool kinds.
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@example(ops=[("step", ONES), ("bad", NAN), ("step", ZEROS.astype(np.float32)), ("bad", np.ones(3, np.int8)),
              ("step", ONES.astype(bool)), ("reset", 1)])  # fmt: skip
@example(ops=[("step", ZEROS.astype(bool)), ("reset", 0), ("step", ONES.astype(np.float32)), ("step", ONES)])
@given(ops=st.lists(operation, min_size=1, max_size=6))
def test_any_action_sequence_works_or_raises_the_documented_error(env, ops):
    FUZZ_COUNTS["sequences"] += 1
    raw = env.unwrapped
    raw.reset(seed=0)
    steps, done = 0, False
    for kind, arg in ops:
        FUZZ_COUNTS["operations"] += 1
        if kind == "reset":
            raw.reset(seed=arg)
            steps, done = 0, False
        elif kind == "bad":
            expected = RuntimeError if done else ValueError
            with pytest.raises(expected) as err:
                raw.step(arg)
            if expected is ValueError:
                assert f"MultiBinary({K + 1})" in str(err.value)
        elif done:
            with pytest.raises(RuntimeError, match="episode ended"):
                raw.step(arg)
        else:
            obs, reward, terminated, truncated, info = raw.step(arg)
            assert np.isfinite(reward) and not truncated
            assert raw.observation_space.contains(obs)
            steps += 1
            done = terminated
        _check_run(raw, steps)


def test_step_before_any_reset_raises(gen1_cache):
    env = gym.make("LCD-Tiny-v0", max_candidates=K, cache_dir=gen1_cache).unwrapped
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(K + 1, np.int8))
    env.close()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(action=st.one_of(bad_shape, bad_rank, bad_values, bad_dtype, not_array))
def test_invalid_actions_never_touch_the_episode(env, action):
    FUZZ_COUNTS["sequences"] += 1
    FUZZ_COUNTS["operations"] += 1
    raw = env.unwrapped
    if raw.run is None or raw.run.generation != 1:
        raw.reset(seed=0)
    before = raw._observation()
    with pytest.raises(ValueError, match=rf"MultiBinary\({K + 1}\)"):
        raw.step(action)
    after = raw._observation()
    for key in before:
        np.testing.assert_array_equal(before[key], after[key])
    assert raw.run.generation == 1 and raw.run.kb.latest == 1
