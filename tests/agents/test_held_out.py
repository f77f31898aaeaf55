"""The held-out rule on LCD envs: a sidecar names the LCD id and episode seeds it trained on, or it is refused."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import lcd_env  # noqa: F401  (registers the ids)
from agents import reinforce
from agents.cli import main
from agents.evaluation.load import load_agent


@pytest.fixture(scope="module")
def toy_model(tmp_path_factory):
    """A REINFORCE scorer trained on the toy, saved as `lcd train --env toy` saves it (64 slots, as LCD-Tiny-v0)."""
    out = tmp_path_factory.mktemp("toy-model")
    reinforce.train(reinforce.Args(env="toy", max_candidates=64, timesteps=8, out=str(out),
                                               progress_bar=False, tensorboard=False))  # fmt: skip
    return out


def test_the_toy_sidecar_names_neither_an_lcd_id_nor_training_seeds(toy_model):
    meta = json.loads((toy_model / "model.json").read_text())
    assert meta["env_id"] == "toy" and meta["train_seeds"] is None
    assert meta["gen1_sha256"] is None  # no detector, no generation 1


@pytest.mark.parametrize("seed", [None, 0, 9])
def test_a_toy_trained_model_is_refused_on_lcd_tiny_saying_why(toy_model, seed):
    env = gym.make("LCD-Tiny-v0")  # made, never reset: no simulator, no training
    try:
        with pytest.raises(ValueError) as info:
            load_agent(str(toy_model), env, seed=seed)
    finally:
        env.close()
    msg = str(info.value)
    assert "trained on the toy env" in msg and "cannot be evaluated on LCD-Tiny-v0" in msg
    assert str(toy_model) in msg and "lcd train --env lcd" in msg


def test_a_sidecar_without_training_seeds_is_refused_on_every_lcd_seed(toy_model, tmp_path):
    import shutil

    model = tmp_path / "m"
    shutil.copytree(toy_model, model)
    side = model / "model.json"
    side.write_text(json.dumps({**json.loads(side.read_text()), "env_id": "LCD-Tiny-v0"}))  # seeds still None
    env = gym.make("LCD-Tiny-v0")
    try:
        for seed in (0, 1, 100, 12345):
            with pytest.raises(ValueError, match="names no training episode seeds"):
                load_agent(str(model), env, seed=seed)
    finally:
        env.close()


def test_lcd_run_refuses_a_toy_model_with_one_line_and_exit_1(toy_model, tmp_path, capsys):
    rc = main(["run", "--agent", str(toy_model), "--preset", "tiny", "--cache", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "trained on the toy env" in err and "Traceback" not in err
    assert not any(tmp_path.iterdir())  # refused before any drive or generation-1 training
