"""Resuming a PPO / MaskablePPO run (stable-baselines3) where it stopped, to the weights of a run that never stopped.

With ``--checkpoint-freq N`` and ``--resume``, :class:`SaveLoop` saves the loop at the first rollout
boundary that is also an episode boundary after every N steps, and at the end of training:
``OUT/checkpoints/resume.zip`` (SB3's own save: the policy, its optimiser, the counters, the last
observation, the episode-info buffer) and ``OUT/checkpoints/resume.pt`` (atomically; what SB3 does not
save: torch's, numpy's and Python's generators, the training env's episode draw as it was before the
episode under way, the Monitor's returns, the evaluation and checkpoint callbacks' counters and records,
the logger's pending values, the generation-1 digests, the wall and CPU seconds spent). :func:`load`
rebuilds the model from both and replays the reset of the episode under way, which must give the saved
observation (else the env does not replay and the run is refused). The same arguments are required, save
``timesteps`` and the display flags (:mod:`agents.common.resume`'s rule).
"""

from __future__ import annotations

import copy
import random
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from agents.common import sidecar
from agents.common.envs import GEN1
from agents.common.resume import _fixed_args, read_state
from lcd.atomic import save_torch_atomic

ZIP, STATE = "resume.zip", "resume.pt"


class RecordDraw(gym.Wrapper[Any, Any, Any, Any]):
    """Keeps the state of the env's generator before each reset, so that the episode under way can be drawn again."""

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        super().__init__(env)
        self.draw_before: dict[str, Any] | None = None
        self.first_seed: int | None = None  # the seed of a seeded reset (SB3's first)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is None:  # a seeded reset reseeds the draw itself (SB3's first reset)
            self.draw_before = _state(self.env.unwrapped.np_random)
        out = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self.draw_before = None  # the seed, not a state, decides this episode
            self.first_seed = seed
        return out


def _state(rng: np.random.Generator) -> dict[str, Any]:
    return copy.deepcopy(dict(rng.bit_generator.state))


def paths(out: str | Path) -> tuple[Path, Path]:
    """Where a run folder's PPO loop is kept (SB3's zip, the rest)."""
    base = Path(out) / "checkpoints"
    return base / ZIP, base / STATE


def _monitor(model: Any) -> Any:
    return model.get_env().envs[0]


def _draw(model: Any) -> RecordDraw:
    env = _monitor(model)
    while not isinstance(env, RecordDraw):
        env = env.env
    return env


class SaveLoop(BaseCallback):
    """Saves the loop (module docstring) every ``freq`` steps at a rollout and episode boundary, and at the end."""

    def __init__(self, args: Any, freq: int, others: Sequence[BaseCallback]) -> None:
        super().__init__()
        self.args, self.freq, self.others = args, freq, others
        self.next_save = freq

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:  # after the previous rollout's update: nothing pending
        if self.num_timesteps >= self.next_save and self.num_timesteps > 0:
            self.save()

    def _on_training_end(self) -> None:
        self.save()

    def save(self) -> None:
        model = self.model
        if not bool(np.all(model._last_episode_starts)):
            return  # mid-episode: the env cannot be drawn again here; the next boundary saves
        zip_path, state_path = paths(self.args.out)
        zip_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = zip_path.with_name("resume.tmp.zip")
        model.save(tmp)
        monitor, draw = _monitor(model), _draw(model)
        logger = model.logger
        state = {
            "args": _fixed_args(self.args),
            "next_save": self.num_timesteps + self.freq,
            "torch_rng": torch.get_rng_state(),
            "numpy_rng": _numpy_state(),
            "python_rng": random.getstate(),
            "draw_before": draw.draw_before,
            "first_seed": draw.first_seed,
            "monitor": {"returns": list(map(float, monitor.episode_returns)),
                        "lengths": list(map(int, monitor.episode_lengths)),
                        "times": list(map(float, monitor.episode_times)), "total_steps": int(monitor.total_steps)},
            "callbacks": [_callback_state(cb) for cb in self.others],
            "logger": {"values": dict(logger.name_to_value), "counts": dict(logger.name_to_count),
                       "excluded": {k: list(v) for k, v in logger.name_to_excluded.items()}},
            GEN1: dict(getattr(draw.env, GEN1, {})),
            "elapsed": sidecar._elapsed(),
        }  # fmt: skip
        save_torch_atomic(state_path, _plain(state))
        tmp.replace(zip_path)


def _plain(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers, so that it loads with ``weights_only``."""
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(_plain(v) for v in x)
    return x


def _numpy_state() -> dict[str, Any]:
    name, keys, pos, has_gauss, gauss = np.random.get_state()  # noqa: NPY002 (SB3 draws its minibatches from it)
    return {"name": name, "keys": torch.from_numpy(np.asarray(keys, np.int64)), "pos": int(pos),
            "has_gauss": int(has_gauss), "gauss": float(gauss)}  # fmt: skip


def _callback_state(cb: BaseCallback) -> dict[str, Any]:
    out: dict[str, Any] = {"n_calls": cb.n_calls}
    if isinstance(cb, EvalCallback):
        out.update(best=float(cb.best_mean_reward), last=float(cb.last_mean_reward),
                   timesteps=list(map(int, cb.evaluations_timesteps)),
                   results=[list(map(float, r)) for r in cb.evaluations_results],
                   lengths=[list(map(int, r)) for r in cb.evaluations_length])  # fmt: skip
    return out


def load(
    args: Any, algo: Any, env: Any, others: Sequence[BaseCallback], **kwargs: Any
) -> tuple[Any, int] | None:
    """The model to go on with and the next save's step, or None without ``args.resume`` or where nothing was
    saved (said on stderr). ``ValueError`` naming the file or the arguments that differ, or when the env does
    not replay the episode under way."""
    zip_path, state_path = paths(args.out)
    if not args.resume:
        return None
    if not (zip_path.is_file() and state_path.is_file()):
        print(f"--resume: no {state_path} yet (saved every --checkpoint-freq steps): training from the start",
              file=sys.stderr)  # fmt: skip
        return None
    state = read_state(state_path, args, "torch_rng", "a PPO loop state (no args or generators)")
    model = algo.load(zip_path, env=env, device="cpu", force_reset=False, **kwargs)
    if model.num_timesteps > args.timesteps:
        raise ValueError(
            f"{state_path} is at step {model.num_timesteps}, past --timesteps {args.timesteps}: resume with at "
            "least that many"
        )
    _replay(model, state, state_path)
    for cb, saved in zip(others, state["callbacks"], strict=True):
        cb.n_calls = saved["n_calls"]
        if isinstance(cb, EvalCallback):
            cb.best_mean_reward, cb.last_mean_reward = saved["best"], saved["last"]
            cb.evaluations_timesteps, cb.evaluations_results = saved["timesteps"], saved["results"]
            cb.evaluations_length = saved["lengths"]
    spent = state.get("elapsed") or {}
    sidecar.credit_clock(spent.get("wall_seconds", 0.0), spent.get("cpu_seconds", 0.0))
    torch.set_rng_state(state["torch_rng"])
    n = state["numpy_rng"]
    keys = n["keys"].numpy().astype(np.uint32)
    np.random.set_state((n["name"], keys, n["pos"], n["has_gauss"], n["gauss"]))  # noqa: NPY002
    py = state["python_rng"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    model._resume_logger = state["logger"]
    return model, int(state["next_save"])


def _replay(model: Any, state: dict[str, Any], path: Path) -> None:
    """Draw the episode under way again (the env's generator as before its reset) and check its observation."""
    monitor, draw = _monitor(model), _draw(model)
    inner = draw.env.unwrapped
    if state["draw_before"] is None:
        obs, _ = monitor.reset(seed=state["first_seed"])
    else:
        rng = np.random.default_rng()
        rng.bit_generator.state = state["draw_before"]
        inner.np_random = rng
        obs, _ = monitor.reset()
    saved = model._last_obs
    same = all(np.array_equal(np.asarray(saved[k])[0], np.asarray(v)) for k, v in obs.items()) \
        if isinstance(obs, dict) else np.array_equal(np.asarray(saved)[0], np.asarray(obs))  # fmt: skip
    if not same:
        raise ValueError(
            f"{path}: the env does not draw the saved run's episode again (another cache or code?)"
        )
    m = state["monitor"]
    monitor.episode_returns, monitor.episode_lengths = list(m["returns"]), list(m["lengths"])
    monitor.episode_times, monitor.total_steps = list(m["times"]), m["total_steps"]
    if GEN1 in state and hasattr(draw.env, GEN1):
        getattr(draw.env, GEN1).update(state[GEN1])


def restore_logger(model: Any) -> None:
    """Put the saved logger's pending values back (after ``learn`` configured its logger); call from a callback."""
    saved = getattr(model, "_resume_logger", None)
    if not saved:
        return
    logger = model.logger
    logger.name_to_value.update(saved["values"])
    logger.name_to_count.update(saved["counts"])
    logger.name_to_excluded.update({k: tuple(v) for k, v in saved["excluded"].items()})
    model._resume_logger = None


class RestoreLogger(BaseCallback):
    """Restores the saved logger's pending values at the start of a resumed ``learn``."""

    def _on_training_start(self) -> None:
        restore_logger(self.model)

    def _on_step(self) -> bool:
        return True


__all__ = ["RecordDraw", "RestoreLogger", "SaveLoop", "load", "paths", "restore_logger"]
