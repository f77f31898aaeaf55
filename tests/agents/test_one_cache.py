"""One cache for one room: README's path (the demo's `lcd compare`, the Gymnasium example, `lcd run`) trains
each room's generation 1 once, whatever torch thread count each of them runs at."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import lcd_env  # noqa: F401  (registers the ids)
from agents.cli import main


def entries(cache: str) -> set[str]:
    return {p.name for p in Path(cache).glob("gen1-*.pt")}


def test_the_readme_example_and_lcd_run_find_the_demos_generation_1(gen1_cache, tmp_path, capsys):
    before = entries(gen1_cache)
    # a comparison as `make demo` runs one, at the tiny preset (its one episode thread; the demo's own protocol,
    # seed and agents aside)
    assert main(["compare", "--preset", "tiny", "--datasets", "LR-1", "--seeds", "0", "--agents", "paper",
                 "--episode-threads", "1", "--cache", gen1_cache, "--out", str(tmp_path / "demo"), "--quiet"]) == 0  # fmt: skip
    after_demo = entries(gen1_cache)
    assert len(after_demo - before) <= 1  # the room's generation 1, unless an earlier test cached it
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # the example runs at another thread count than the demo's episodes
    try:
        env = gym.make("LCD-Tiny-v0", workspace="living_room", test_group=1, rounds=1, cache_dir=gen1_cache)
        env.reset(seed=0)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.ones(env.action_space.n, np.int8))
            done = terminated or truncated
        assert env.unwrapped.gen1_cached
        env.close()
    finally:
        torch.set_num_threads(threads)
    assert entries(gen1_cache) == after_demo
    assert main(["run", "--preset", "tiny", "--workspace", "living_room", "--test-group", "1", "--seed", "0",
                 "--rounds", "1", "--cache", gen1_cache]) == 0  # fmt: skip
    assert entries(gen1_cache) == after_demo
    assert "training generation 1" not in capsys.readouterr().err  # neither trained it again
