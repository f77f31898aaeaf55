"""LCD-v2 / LCD-Tiny-v2 (the lifelong protocol revised): its settings, the checker, determinism, v1 unchanged."""

from __future__ import annotations

import json

import gymnasium as gym
from gymnasium.utils.env_checker import check_env as gym_check_env

from lcd.lifelong.config import PROTOCOL_OVERRIDES
from lcd_env.env import LIFELONG_V1, LIFELONG_V2
from lcd_env.registration import ENV_IDS


def test_v2_is_v1_with_a_falling_rate():
    changed = {k for k in {*LIFELONG_V1, *LIFELONG_V2} if LIFELONG_V2.get(k) != LIFELONG_V1.get(k)}
    assert changed == {"retrain_schedule"} and LIFELONG_V2["retrain_schedule"] == "cosine"
    assert "retrain_schedule" not in LIFELONG_V1 and LIFELONG_V1["kb_share"] == 0.5  # v1 as it was measured
    env = gym.make("LCD-v2", workspace="living_room")
    u = env.unwrapped
    assert (u.rounds, u.seen_test, u.cfg.retrain_schedule, u.cfg.kb_share) == (5, True, "cosine", 0.5)
    assert gym.make("LCD-v1", workspace="living_room").unwrapped.cfg.retrain_schedule == "constant"
    assert json.loads(env.spec.to_json())["kwargs"]["protocol"] == "v2"
    env.close()
    for version in ("v1", "v2"):  # the two ids of a version differ only in preset, drives and threshold
        quick, tiny = ENV_IDS[f"LCD-{version}"], ENV_IDS[f"LCD-Tiny-{version}"]
        assert quick["protocol"] == tiny["protocol"] == version


def test_the_cli_offers_every_protocol():
    from agents.cli import PROTOCOL_CHOICES

    assert PROTOCOL_CHOICES == tuple(PROTOCOL_OVERRIDES)


def test_v2_passes_the_gymnasium_checker(v1_kwargs):
    env = gym.make("LCD-Tiny-v2", **{**v1_kwargs, "rounds": 1})
    gym_check_env(env.unwrapped)
    env.close()


def test_v2_episodes_are_identical_across_processes_and_differ_from_v1(v1_kwargs):
    from test_env_v1 import _final_info, final_info_in_another_process

    here = _final_info(v1_kwargs, env_id="LCD-Tiny-v2")
    assert final_info_in_another_process(v1_kwargs, "LCD-Tiny-v2") == json.loads(json.dumps(here))
    v1 = _final_info(v1_kwargs)
    assert v1["test_average_precision"] != here["test_average_precision"]
