"""`--resume` (agents.common.resume): a scorer trainer stopped at a saved loop state and resumed writes the
model bytes of a run that never stopped; other arguments, or a damaged state, are refused by name."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from agents import dvrl, reinforce

TRAINERS = {
    "reinforce": (reinforce.main, ["--episodes-per-update", "1"]),
    "dvrl": (dvrl.main, ["--drives-per-update", "2"]),  # toy episodes are 2 drives: every one a boundary
}


def _train(agent: str, out: Path, steps: int, *extra: str, freq: int = 8) -> int:
    main, own = TRAINERS[agent]
    argv = ["--env", "toy", "--max-candidates", "16", "--checkpoint-freq", str(freq), "--eval-freq", "0",
            "--no-progress-bar", "--timesteps", str(steps), "--out", str(out), *own, *extra]  # fmt: skip
    return main(argv)


@pytest.mark.parametrize("agent", sorted(TRAINERS))
def test_a_resumed_run_is_the_run_that_never_stopped(agent, tmp_path, capsys):
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    assert _train(agent, whole, 48) == 0
    assert _train(agent, parts, 24) == 0  # stops at a saved state (step 24)
    first, at_24 = (parts / "model.pt").read_bytes(), (parts / "checkpoints" / "state.pt").read_bytes()
    assert first != (whole / "model.pt").read_bytes()  # half the training is another model
    assert _train(agent, parts, 48, "--resume") == 0
    assert f"{agent}: resuming at step 24 of 48" in capsys.readouterr().err
    assert (parts / "model.pt").read_bytes() == (whole / "model.pt").read_bytes()
    meta = json.loads((parts / "model.json").read_text())
    assert meta["episodes"] == json.loads((whole / "model.json").read_text())["episodes"] == 24
    assert _train(agent, tmp_path / "unsaved", 48, freq=0) == 0  # saving states changes no bit of the model
    assert (tmp_path / "unsaved" / "model.pt").read_bytes() == (whole / "model.pt").read_bytes()
    logs = parts / "tb" / f"{agent}_1"
    assert (logs / "progress.24.csv").is_file() and (logs / "progress.csv").is_file()
    assert len(list(logs.glob("events.out.tfevents.*"))) == 2  # agents.curves merges them
    first_rows, second_rows = (logs / "progress.24.csv").read_text(), (logs / "progress.csv").read_text()
    (parts / "checkpoints" / "state.pt").write_bytes(at_24)  # as if killed again after the state at step 24
    assert _train(agent, parts, 48, "--resume") == 0
    assert (logs / "progress.24.csv").read_text() == first_rows  # both earlier parts' rows kept
    assert (logs / "progress.24.1.csv").read_text() == second_rows
    assert (parts / "model.pt").read_bytes() == (whole / "model.pt").read_bytes()


def test_resume_without_a_state_starts_afresh_and_other_arguments_are_refused(tmp_path, capsys):
    fresh, plain = tmp_path / "fresh", tmp_path / "plain"
    assert _train("reinforce", fresh, 16, "--resume") == 0
    assert "training from the start" in capsys.readouterr().err
    assert _train("reinforce", plain, 16) == 0
    assert (fresh / "model.pt").read_bytes() == (plain / "model.pt").read_bytes()
    assert _train("reinforce", fresh, 32, "--resume", "--seed", "3") == 1
    err = capsys.readouterr().err
    assert "state.pt was saved by a run with other arguments (seed: 3 here, 0 there)" in err
    assert _train("reinforce", fresh, 8, "--resume") == 1
    assert "state.pt is at step 16, past --timesteps 8" in capsys.readouterr().err
    (fresh / "checkpoints" / "state.pt").write_bytes(b"not a torch file")
    assert _train("reinforce", fresh, 32, "--resume") == 1
    assert "state.pt: not a readable loop state" in capsys.readouterr().err


@pytest.mark.slow  # 8 tiny episodes, 1-3 min
def test_a_resumed_lcd_run_keeps_its_draws_evaluations_and_generation_1_digests(gen1_cache, tmp_path):
    """On LCD-Tiny-v0 (PoolSeeds' draw, SeedCycle's evaluation, the rooms' digests): the same bytes."""
    from tests.agents.test_learned_lcd import lcd_args

    def args(out: Path, steps: int, **kw):
        return lcd_args(reinforce, gen1_cache, str(out), timesteps=steps, eval_freq=2, checkpoint_freq=2,
                        episodes_per_update=1, **kw)  # fmt: skip

    whole = reinforce.train(args(tmp_path / "whole", 4))
    reinforce.train(args(tmp_path / "parts", 2))
    parts = reinforce.train(args(tmp_path / "parts", 4, resume=True))
    assert parts.model.read_bytes() == whole.model.read_bytes()
    assert parts.episode_returns == whole.episode_returns
    a, b = (json.loads(r.sidecar.read_text()) for r in (whole, parts))
    assert a["gen1_sha256"] == b["gen1_sha256"] and len(a["gen1_sha256"]) >= 1
    best = [(r.model.parent / "eval" / "best_model.pt").read_bytes() for r in (whole, parts)]
    assert best[0] == best[1]
