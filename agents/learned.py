"""Saved learned agents: the JSON sidecar written next to every model, and the loader.

A training run writes ``OUT/model.zip`` (stable-baselines3) or ``OUT/model.pt``
(a REINFORCE scorer's ``state_dict``) and ``OUT/model.json``, the sidecar:
the agent name, the exact command, the env id and kwargs, the episode seeds it
trained on (``train_seeds``: the env's ``seed_pool``) and evaluated on,
timesteps and library versions. :func:`load_agent` turns a path (the folder,
the model file or the sidecar) into an :class:`~agents.baselines.Agent`;
:func:`check_held_out` is how a comparison refuses a model's training seeds.
"""

from __future__ import annotations

import json
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.baselines import Agent, make_baseline

SIDECAR_FORMAT = "lcd.agent/1"
TOY_ID = "toy"  # agents.toy.ToyAdmissionEnv, not a registered id
LEARNED = {  # agent name -> (algorithm, policy)
    "ppo-set": ("PPO", "set"),
    "ppo-attn": ("PPO", "attention"),
    "ppo-mlp": ("PPO", "mlp"),
    "maskable-ppo-set": ("MaskablePPO", "set"),
    "maskable-ppo-mlp": ("MaskablePPO", "mlp"),
    "reinforce": ("REINFORCE", "scorer"),
    "imitation": ("BC", "scorer"),  # behaviour cloning of the oracle on the training rooms
}
VERSIONED = ("lcd", "numpy", "torch", "gymnasium", "stable-baselines3", "sb3-contrib")


def versions() -> dict[str, str]:
    """Python and the versions of the libraries a model depends on."""
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def write_sidecar(out: Path, record: dict[str, Any]) -> Path:
    """Write ``out/model.json``: ``record`` (``agents.training.CommonArgs.record``) plus format, versions, time."""
    meta = {"format": SIDECAR_FORMAT, **record, "versions": versions(),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
    path = out / "model.json"
    path.write_text(json.dumps(meta, indent=1))
    return path


def read_sidecar(path: str | Path) -> tuple[dict[str, Any], Path]:
    """(sidecar, model file) from a run folder, its model file or its ``model.json``."""
    p = Path(path)
    side = p / "model.json" if p.is_dir() else p.with_suffix(".json")
    if not side.is_file():
        raise ValueError(f"{path}: no sidecar {side} (a learned agent is saved by `lcd train`)")
    meta = json.loads(side.read_text())
    if meta.get("format") != SIDECAR_FORMAT or meta.get("agent") not in LEARNED:
        raise ValueError(
            f"{side}: not an lcd agent sidecar (format {meta.get('format')!r}, agent {meta.get('agent')!r})"
        )
    model = side.parent / meta["model_file"]
    if not model.is_file():
        raise ValueError(f"{side}: its model file {model} is missing")
    return meta, model


def fold_models(path: str | Path) -> list[Path] | None:
    """The model folders of a cross-fitted set, or None when ``path`` is not one.

    A cross-fitted set is a folder without ``model.json`` whose sub-folders
    each hold a model saved by ``lcd train`` (one per fold: trained on some
    episode seeds, held out on the others).
    """
    p = Path(path)
    if not p.is_dir() or (p / "model.json").exists():
        return None
    folds = sorted(d for d in p.iterdir() if (d / "model.json").is_file())
    if not folds:
        raise ValueError(
            f"{p}: neither a saved model (no model.json) nor a set of folds (no */model.json); "
            "a learned agent is saved by `lcd train`"
        )
    return folds


def model_for_seed(path: str | Path, seed: int) -> Path:
    """The model to evaluate at episode seed ``seed``: ``path`` itself, or the one fold of a set that held it out.

    ``ValueError`` when ``path`` is a single model trained on ``seed``, or a set
    in which no fold, or more than one, was trained without it.
    """
    folds = fold_models(path)
    if folds is None:
        check_held_out(read_sidecar(path)[0], seed)
        return Path(path)
    free = [f for f in folds if seed not in (read_sidecar(f)[0].get("train_seeds") or [])]
    if len(free) != 1:
        trained = {f.name: read_sidecar(f)[0].get("train_seeds") for f in folds}
        what = "no fold" if not free else f"{len(free)} folds ({', '.join(f.name for f in free)})"
        raise ValueError(
            f"{path}: {what} held out episode seed {seed}; a set needs exactly one (train seeds: {trained})"
        )
    return free[0]


def check_held_out(meta: dict[str, Any], seed: int) -> None:
    """``ValueError`` when ``seed`` is one of the episode seeds the model trained on (any workspace)."""
    seeds = meta.get("train_seeds")
    if seeds is not None and seed in seeds:
        raise ValueError(
            f"agent {meta['agent']} trained on episode seeds {seeds}; evaluate it on other seeds, not {seed}"
        )


class LearnedAgent:
    """A saved model as an :class:`~agents.baselines.Agent` (deterministic actions)."""

    def __init__(self, meta: dict[str, Any], model: Any, env: gym.Env[Any, Any] | None) -> None:
        self.meta, self.model, self.env = meta, model, env
        self.name = str(meta["agent"])
        self.train_seeds: list[int] | None = meta.get("train_seeds")
        self.algo, self.policy = LEARNED[self.name]

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.policy == "scorer":  # REINFORCE's or imitation's CandidateScorer
            return self.model.act(observation, deterministic=True)
        if self.algo == "MaskablePPO":
            if self.env is None:
                raise ValueError("a MaskablePPO agent needs the env (it reads env.unwrapped.action_masks())")
            masks = self.env.unwrapped.action_masks()  # type: ignore[attr-defined]
            action, _ = self.model.predict(observation, action_masks=masks, deterministic=True)
        else:
            action, _ = self.model.predict(observation, deterministic=True)
        action = np.asarray(action, np.int8).copy()
        action[:-1][np.asarray(observation["valid"]) < 0.5] = 0
        return action


def _check_spaces(meta: dict[str, Any], env: gym.Env[Any, Any] | None) -> None:
    if env is None:
        return
    want = meta.get("max_candidates")
    have = env.observation_space["candidates"].shape[0]  # type: ignore[index]
    if want is not None and want != have:
        raise ValueError(f"agent {meta['agent']} has {want} candidate slots; this env has {have}")


def load_learned(path: str | Path, env: gym.Env[Any, Any] | None = None) -> LearnedAgent:
    """The agent saved at ``path`` (its folder, model file or sidecar)."""
    meta, model_file = read_sidecar(path)
    _check_spaces(meta, env)
    algo, policy = LEARNED[meta["agent"]]
    if policy == "scorer":
        from agents.train_reinforce import ScorerAgent

        model: Any = ScorerAgent.load(model_file, meta)
    elif algo == "MaskablePPO":
        from sb3_contrib import MaskablePPO

        model = MaskablePPO.load(model_file, device="cpu")
    else:
        from stable_baselines3 import PPO

        model = PPO.load(model_file, device="cpu")
    return LearnedAgent(meta, model, env)


def load_agent(path_or_name: str, env: gym.Env[Any, Any] | None = None, seed: int | None = None) -> Agent:
    """A saved learned agent when ``path_or_name`` is an existing path, else a baseline by name.

    With ``seed`` (the episode seed it will act on), a model trained on that
    seed is refused and a cross-fitted set resolves to its fold that held the
    seed out (:func:`model_for_seed`); the agent keeps the path's name.
    """
    if not Path(path_or_name).exists():
        return make_baseline(path_or_name, env)
    folds = fold_models(path_or_name)
    if seed is None:
        if folds is not None:
            raise ValueError(f"{path_or_name} is a set of folds: pass the episode seed to pick its fold")
        return load_learned(path_or_name, env)
    agent = load_learned(model_for_seed(path_or_name, seed), env)
    if folds is not None:
        agent.name = str(path_or_name)
    return agent
