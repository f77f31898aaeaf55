"""An agent from what a command names: a baseline's name, a saved model's path, or a set of folds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.baselines import make_baseline
from agents.common.agent import Agent
from agents.common.loading import env_id_of, load_learned
from agents.common.sidecar import fold_models, model_for_seed


def load_agent(path_or_name: str, env: gym.Env[Any, Any] | None = None, seed: int | None = None) -> Agent:
    """A saved learned agent when ``path_or_name`` is an existing path, else a baseline by name.

    With ``seed`` (the episode seed it will act on), a model trained on that
    seed is refused and a cross-fitted set resolves to its fold that held the
    seed (and, for leave-one-kind-out folds, the env's workspace kind) out
    (:func:`~agents.common.sidecar.model_for_seed`); the agent keeps the path's name.
    """
    if not Path(path_or_name).exists():
        return make_baseline(path_or_name, env)
    folds = fold_models(path_or_name)
    if seed is None:
        if folds is not None:
            raise ValueError(f"{path_or_name} is a set of folds: pass the episode seed to pick its fold")
        return load_learned(path_or_name, env)
    kind = getattr(env.unwrapped, "workspace", None) if env is not None else None
    kind = kind if isinstance(kind, str) and kind != "random" and "," not in kind else None
    model = model_for_seed(path_or_name, seed, env_id_of(env) if env is not None else None, kind)
    agent = load_learned(model, env)
    if folds is not None:
        agent.name = str(path_or_name)
    return agent
