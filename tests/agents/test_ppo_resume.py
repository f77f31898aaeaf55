"""`--resume` for PPO and MaskablePPO (agents.common.sb3_resume): a run stopped at a saved loop and resumed ends
with the weights and returns of a run that never stopped; other arguments, or a damaged state, are refused."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from agents import ppo


def _train(agent: str, out: Path, steps: int, *extra: str, freq: int = 8) -> int:
    argv = ["--agent", agent, "--env", "toy", "--max-candidates", "16", "--n-steps", "8", "--batch-size", "4",
            "--n-epochs", "2", "--checkpoint-freq", str(freq), "--eval-freq", "0", "--no-progress-bar",
            "--timesteps", str(steps), "--out", str(out), *extra]  # fmt: skip
    return ppo.main(argv)


def _weights(folder: Path) -> dict[str, bytes]:
    """The policy's and its optimiser's saved tensors (SB3's zip also holds a start time, which differs)."""
    with zipfile.ZipFile(folder / "model.zip") as z:
        return {name: z.read(name) for name in ("policy.pth", "policy.optimizer.pth")}


@pytest.mark.parametrize("agent", ["ppo-set", "maskable-ppo-set"])
def test_a_resumed_ppo_run_is_the_run_that_never_stopped(agent, tmp_path, capsys):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    assert _train(agent, whole, 32) == 0
    assert _train(agent, parts, 16) == 0  # ends with its loop saved (step 16)
    assert _weights(parts) != _weights(whole)  # half the training is another model
    assert _train(agent, parts, 32, "--resume") == 0
    assert f"{agent}: resuming at step 16 of 32" in capsys.readouterr().err
    assert _weights(parts) == _weights(whole)
    meta, want = (
        json.loads((parts / "model.json").read_text()),
        json.loads((whole / "model.json").read_text()),
    )
    assert meta["episodes"] == want["episodes"] == 16
    assert _train(agent, tmp_path / "unsaved", 32, freq=0) == 0  # saving the loop changes no bit of the model
    assert _weights(tmp_path / "unsaved") == _weights(whole)
    logs = parts / "tb" / f"{agent}_1"
    assert len(list(logs.glob("events.out.tfevents.*"))) == 2  # both parts' logs, beside each other


def test_ppo_resume_refuses_other_arguments_and_damaged_states(tmp_path, capsys):
    out = tmp_path / "run"
    assert _train("ppo-set", out, 8, "--resume") == 0
    assert "training from the start" in capsys.readouterr().err
    assert _train("ppo-set", out, 16, "--resume", "--seed", "3") == 1
    assert (
        "resume.pt was saved by a run with other arguments (seed: 3 here, 0 there)" in capsys.readouterr().err
    )
    assert _train("ppo-set", out, 4, "--resume") == 1
    assert "is at step 8, past --timesteps 4" in capsys.readouterr().err
    (out / "checkpoints" / "resume.pt").write_bytes(b"not a state")
    assert _train("ppo-set", out, 16, "--resume") == 1
    assert "resume.pt: not a readable loop state" in capsys.readouterr().err


def test_a_ppo_run_interrupted_between_saves_resumes_from_the_last_one(tmp_path, monkeypatch, capsys):
    """Killed at step 20 (its loop saved at step 16, a rollout and episode boundary): the resumed run redoes
    steps 16-20 and ends with the weights of the run that never stopped."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Interrupt(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 20:
                raise RuntimeError("killed at step 20")
            return True

    assert _train("maskable-ppo-set", tmp_path / "whole", 32) == 0
    plain = ppo.callbacks
    monkeypatch.setattr(ppo, "callbacks", lambda args: [*plain(args), Interrupt()])
    assert _train("maskable-ppo-set", tmp_path / "parts", 32) != 0
    assert "killed at step 20" in capsys.readouterr().err
    assert not (tmp_path / "parts" / "model.zip").exists()
    monkeypatch.setattr(ppo, "callbacks", plain)
    assert _train("maskable-ppo-set", tmp_path / "parts", 32, "--resume") == 0
    assert "maskable-ppo-set: resuming at step 16 of 32" in capsys.readouterr().err
    assert _weights(tmp_path / "parts") == _weights(tmp_path / "whole")


@pytest.mark.slow  # 6 tiny episodes of 2 drives and 2 evaluations, 1-3 min
def test_a_resumed_maskable_ppo_run_on_lcd_tiny_draws_its_episode_again(gen1_cache, tmp_path):
    """On LCD-Tiny-v0 (PoolSeeds' draw, the episode under way drawn again, SeedCycle's evaluation, the rooms'
    digests): the weights, returns, evaluations and generation-1 digests of the run that never stopped."""
    import numpy as np

    from tests.agents.test_learned_lcd import lcd_args

    def args(out: Path, steps: int, **kw):
        return lcd_args(ppo, gen1_cache, str(out), agent="maskable-ppo-set", timesteps=steps, eval_freq=4,
                        checkpoint_freq=2, n_steps=2, batch_size=2, n_epochs=1, **kw)  # fmt: skip

    whole = ppo.train(args(tmp_path / "whole", 6))
    ppo.train(args(tmp_path / "parts", 2))
    parts = ppo.train(args(tmp_path / "parts", 6, resume=True))
    assert _weights(tmp_path / "parts") == _weights(tmp_path / "whole")
    assert parts.episode_returns == whole.episode_returns and len(whole.episode_returns) == 3
    a, b = (json.loads(r.sidecar.read_text()) for r in (whole, parts))
    assert a["gen1_sha256"] == b["gen1_sha256"] and len(a["gen1_sha256"]) >= 1
    evals = [np.load(r.model.parent / "eval" / "evaluations.npz") for r in (whole, parts)]
    assert np.array_equal(evals[0]["timesteps"], evals[1]["timesteps"]) and len(evals[0]["timesteps"]) == 1
    assert np.array_equal(evals[0]["results"], evals[1]["results"])
