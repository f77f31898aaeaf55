"""An agent from what a command names: a baseline's name, a saved model's path, or a set of folds; and the
comparison's up-front check that a saved model may play an episode (:func:`check_learned`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.baselines import make_baseline
from agents.common.agent import Agent
from agents.common.loading import env_id_of, load_learned
from agents.common.sidecar import fold_models, model_for_seed, read_sidecar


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


def env_slots(env_kwargs: dict[str, Any]) -> int:
    """The candidate slots of the comparison's env: its ``max_candidates``, or its preset's default."""
    import lcd_env  # noqa: F401  (registers the ids)
    from lcd_env.settings import DEFAULT_MAX_CANDIDATES

    merged = {**gym.spec(env_kwargs.get("id", "LCD-v0")).kwargs, **env_kwargs}
    if merged.get("max_candidates") is not None:
        return int(merged["max_candidates"])
    return DEFAULT_MAX_CANDIDATES[merged.get("preset", "quick")]


def check_learned(path: str, seed: int, workspace: str | None, env_kwargs: dict[str, Any]) -> None:
    """``ValueError`` unless the saved model ``path`` may play episode ``seed`` (of kind ``workspace``) in the
    env that ``env_kwargs`` make (``id`` and its settings, as a comparison's).

    The fold that plays it must not have trained on the episode's seed
    (:func:`agents.common.sidecar.model_for_seed`) and must have as many
    candidate slots as the env (a model of another preset cannot read its observations).
    """
    fold = model_for_seed(path, seed, workspace=workspace)
    meta, _ = read_sidecar(fold)
    want, have = meta.get("max_candidates"), env_slots(env_kwargs)
    if want is not None and int(want) != have:
        raise ValueError(
            f"{fold}: agent {meta.get('agent')} has {want} candidate slots (trained on {meta.get('env_id')}); "
            f"this comparison's env ({env_kwargs.get('id', 'LCD-v0')}) has {have}: compare it at its own preset"
        )
