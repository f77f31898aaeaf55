"""LCD-v1 / LCD-Tiny-v1 (the lifelong protocol): settings, checkers, scores, determinism across processes."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from lcd.detect.checkpoint import load_checkpoint, state_digest
from lcd_env import LifelongChangeDetectionEnv
from lcd_env.env import LIFELONG_V1


def test_v1_ids_carry_the_lifelong_protocol():
    env = gym.make("LCD-v1", workspace="living_room")  # constructing does not drive or train
    u = env.unwrapped
    assert (u.rounds, u.seen_test, u.schedule, u.reward_score) == (5, True, "retrain", "f")
    assert (u.cfg.rejected, u.cfg.sampling) == ("negative", "balanced") and u.cfg.bank_defects > 0
    assert env.action_space == gym.make("LCD-v0", workspace="living_room").action_space
    assert json.loads(env.spec.to_json())["kwargs"]["protocol"] == "v1"
    mine = gym.make("LCD-v1", lifelong={"threshold": 0.3}).unwrapped.cfg  # overrides keep the protocol
    assert (mine.threshold, mine.rejected, mine.kb_share) == (0.3, "negative", LIFELONG_V1["kb_share"])
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"protocol": "v9"}, "unknown protocol 'v9'; valid: v0, v1, v2"),
        ({"validation_drives": 0}, "validation_drives must be an int >= 1"),
        ({"validation_drives": 2, "dataset": "recordings"}, "a folder dataset has one validation drive"),
        ({"reward_score": "iou"}, "unknown reward_score 'iou'; valid: f, ap"),
        ({"schedule": "other"}, "unknown schedule 'other'; valid: retrain, 1, 2, mixed, alternate"),
        ({"seen_test": 1}, "seen_test must be a bool"),
        ({"lifelong": {"kb_share": -0.5}}, "kb_share must be in [0, 1]"),
        ({"lifelong": {"rejected": "forget"}}, "unknown rejected mode 'forget'; valid: ignore, negative"),
        ({"lifelong": {"sampling": "uniform"}}, "unknown sampling 'uniform'; valid: epochs, balanced"),
        ({"lifelong": {"bank_defects": 1.5}}, "bank_defects must be a share in [0, 1]"),
    ],
)
def test_bad_v1_arguments_name_the_valid_ones(kwargs, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("[", r"\[")):
        LifelongChangeDetectionEnv(**{"preset": "tiny", **kwargs})


def test_v1_passes_the_gymnasium_checker(v1_kwargs):
    env = gym.make("LCD-Tiny-v1", **{**v1_kwargs, "rounds": 1})  # one drive: the checker resets often
    gym_check_env(env.unwrapped)
    env.close()


def test_reset_info_names_the_generation_1_detector_by_its_digest(v1_kwargs):
    """``gen1_sha256`` is the protocol records' digest of the episode's generation 1 (state_digest of checkpoint
    1); the room's next reset (the other group, its generation 1 from the cache) names the same one."""
    env = gym.make("LCD-Tiny-v1", **{**v1_kwargs, "rounds": 1})
    try:
        _, info = env.reset(seed=0, options={"test_group": 1})
        gen1, _, _ = load_checkpoint(env.unwrapped.run.checkpoint_path(1))
        assert info["gen1_sha256"] == state_digest(gen1.state_dict())
        _, again = env.reset(seed=0, options={"test_group": 2})
        assert env.unwrapped.gen1_cached and again["gen1_sha256"] == info["gen1_sha256"]
        assert again["dataset"] != info["dataset"]  # another episode of the room (LR-2, not LR-1)
    finally:
        env.close()


# sb3's checker: the same class, spaces and calls as LCD-Tiny-v0's, which test_env.py::test_sb3_check_env
# checks in the default run; v1's reset and step conventions: the Gymnasium checker above. About 25 s here.
@pytest.mark.slow
def test_v1_passes_the_sb3_checker(v1_kwargs):
    env = gym.make("LCD-Tiny-v1", **v1_kwargs)  # the id's two drives: its 10 steps end 5 episodes, not 10
    sb3_check_env(env, warn=True)
    env.close()


def _final_info(kwargs: dict, seed: int = 0, env_id: str = "LCD-Tiny-v1") -> dict:
    env = gym.make(env_id, **kwargs)
    _, info = env.reset(seed=seed)
    rng, done, total = np.random.default_rng(1), False, 0.0
    while not done:
        _, reward, terminated, truncated, info = env.step(
            rng.integers(0, 2, env.action_space.n).astype(np.int8)
        )
        total += reward
        done = terminated or truncated
    env.close()
    return {**info, "return": total}


@pytest.fixture(scope="module")
def v1_final(v1_kwargs: dict) -> dict:
    """The last info of one episode in this process: what the two tests below check it against."""
    return _final_info(v1_kwargs)


def test_v1_episode_ends_with_both_tests_and_average_precision(v1_kwargs, v1_final):
    info = v1_final
    for key in ("test_f_score", "test_average_precision", "test_seen_f_score", "test_seen_average_precision"):
        assert 0.0 <= info[key] <= 100.0, key
    assert "kb_rejected" in info and info["kb_rejected"] + info["kb_detected"] > 0
    ap = _final_info({**v1_kwargs, "reward_score": "ap"})
    assert ap["test_f_score"] == info["test_f_score"]  # the reward's score does not change the episode
    assert ap["return"] != info["return"]


def final_info_in_another_process(kwargs: dict, env_id: str = "LCD-Tiny-v1") -> dict:
    """:func:`_final_info` of the same episode run by a fresh Python process."""
    code = (
        "import json, sys; sys.path.insert(0, 'tests/lcd_env'); import lcd_env; "
        "from test_env_v1 import _final_info; "
        f"print(json.dumps(_final_info(json.loads({json.dumps(json.dumps(kwargs))}), env_id={env_id!r})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_v1_episodes_are_identical_across_processes(v1_kwargs, v1_final):
    assert final_info_in_another_process(v1_kwargs) == json.loads(json.dumps(v1_final))


def test_the_env_runs_the_protocol_the_measurement_tool_names():
    from lcd.experiments.protocol import _parse_variant

    assert _parse_variant("v1=protocol=v1")[1] == LIFELONG_V1
