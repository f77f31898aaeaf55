"""A saved learned agent, loaded from its folder, model file or sidecar, as an :class:`~agents.common.agent.Agent`.

The sidecar's agent name decides how the model file is read (a sidecar names
no Python module): a scorer's ``state_dict`` (``reinforce``, ``dvrl``, ``imitation``:
torch only), a PPO model (stable-baselines3) or a MaskablePPO model, the one
case that imports sb3-contrib. A core install (no ``rl`` extra) therefore
loads and runs every scorer agent. Actions are deterministic; MaskablePPO
reads ``env.unwrapped.action_masks()``; padded slots are forced to 0.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.common.scorer import ScorerAgent
from agents.common.sidecar import LEARNED, TOY_ID, check_trained_for, read_sidecar


def env_id_of(env: gym.Env[Any, Any] | None) -> str | None:
    """:data:`~agents.common.sidecar.TOY_ID` for the toy env, the registered id of an env made by ``gym.make``, else None."""
    if env is None:
        return None
    from agents.common.toy import ToyAdmissionEnv

    if isinstance(env.unwrapped, ToyAdmissionEnv):
        return TOY_ID
    spec = env.spec or env.unwrapped.spec
    return spec.id if spec is not None else None


class LearnedAgent:
    """A saved model as an :class:`~agents.common.agent.Agent` (deterministic actions)."""

    def __init__(self, meta: dict[str, Any], model: Any, env: gym.Env[Any, Any] | None) -> None:
        self.meta, self.model, self.env = meta, model, env
        self.name = str(meta["agent"])
        self.train_seeds: list[int] | None = meta.get("train_seeds")
        self.algo, self.policy = LEARNED[self.name]

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.policy == "scorer":  # REINFORCE's, DVRL's or imitation's CandidateScorer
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


def _load_model(meta: dict[str, Any], model_file: Path) -> Any:
    """The model of the sidecar ``meta``: a :class:`ScorerAgent`, or a PPO / MaskablePPO model.

    A set policy's class is given to SB3 (``custom_objects``) rather than read
    from the pickle in the zip, so a model loads whatever module its class
    lived in when it was saved.
    """
    algo, policy = LEARNED[meta["agent"]]
    if policy == "scorer":
        return ScorerAgent.load(model_file, meta)
    if algo == "MaskablePPO":
        try:
            from sb3_contrib import MaskablePPO

            from agents.common.maskable import MaskableSetPolicy
        except ImportError as exc:
            raise ImportError(
                f"{model_file}: a MaskablePPO model needs sb3-contrib ({exc}): pip install 'lcd[rl]'"
            ) from None
        custom: dict[str, Any] = {} if policy == "mlp" else {"policy_class": MaskableSetPolicy}
        return MaskablePPO.load(model_file, device="cpu", custom_objects=custom)
    from stable_baselines3 import PPO

    from agents.common.policies import SetPolicy

    custom = {} if policy == "mlp" else {"policy_class": SetPolicy}
    return PPO.load(model_file, device="cpu", custom_objects=custom)


def load_learned(path: str | Path, env: gym.Env[Any, Any] | None = None) -> LearnedAgent:
    """The agent saved at ``path`` (its folder, model file or sidecar).

    With an LCD ``env``, a sidecar that does not name the LCD id and episode
    seeds it trained on is refused (:func:`~agents.common.sidecar.check_trained_for`).
    """
    meta, model_file = read_sidecar(path)
    if env is not None:
        check_trained_for(meta, env_id_of(env), Path(path))
    _check_spaces(meta, env)
    return LearnedAgent(meta, _load_model(meta, model_file), env)
