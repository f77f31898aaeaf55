"""The baseline admission agents of LCD-v0: the paper's policy and its alternatives.

Every agent follows the protocol of :class:`agents.common.agent.Agent`:
``reset(seed)`` at the start of an episode, ``act(observation) -> action`` at
every step, the action a ``MultiBinary(max_candidates + 1)`` array (admit
bits, then the filter bit). Bits of padded slots are left at 0.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from agents.common.agent import Agent
from lcd.lifelong.policy import FIXED_POLICIES, FixedPolicy
from lcd_env.encoding import confidence_column


def _valid(observation: dict[str, np.ndarray]) -> np.ndarray:
    return np.asarray(observation["valid"]) > 0.5


def _action(admit: np.ndarray, filter_generic: bool) -> np.ndarray:
    return np.concatenate([admit.astype(np.int8), np.array([int(filter_generic)], np.int8)])


class FixedAgent:
    """Admit every candidate or none, filter or not: the paper's policy and its ablations."""

    def __init__(self, name: str, admit_all: bool, filter_generic: bool) -> None:
        self.name, self.admit_all, self.filter_generic = name, admit_all, filter_generic

    @classmethod
    def of(cls, policy: FixedPolicy, name: str | None = None) -> FixedAgent:
        """The agent of one of :data:`lcd.lifelong.policy.FIXED_POLICIES` (named ``name`` if given)."""
        return cls(name or policy.name, policy.admit_all, policy.filter_generic)

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        valid = _valid(observation)
        return _action(valid if self.admit_all else np.zeros_like(valid), self.filter_generic)


class RandomAgent:
    """Admit each candidate with probability ``p`` (the filter on): a control for the admission rate."""

    def __init__(self, p: float = 0.5, filter_generic: bool = True) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"random admission probability must be in [0, 1], got {p}")
        self.name, self.p, self.filter_generic = f"random-{p:g}", p, filter_generic
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        valid = _valid(observation)
        return _action(valid & (self.rng.random(valid.shape) < self.p), self.filter_generic)


class ConfidenceAgent:
    """Self-training's confidence rule: admit the most confident ``portion`` of each drive's candidates.

    As in class-balanced self-training (CBST, Zou et al., ECCV 2018), the
    threshold is the confidence that keeps the top ``portion`` of the
    predictions, so it adapts to how sure the detector is; ``min_confidence``
    adds an absolute floor. Confidence is the candidate's mean change probability.
    """

    def __init__(
        self, portion: float = 0.5, min_confidence: float = 0.0, filter_generic: bool = True
    ) -> None:
        if not 0.0 < portion <= 1.0:
            raise ValueError(f"confidence portion must be in (0, 1], got {portion}")
        self.name = f"confidence-{portion:g}"
        self.portion, self.min_confidence, self.filter_generic = portion, min_confidence, filter_generic

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        valid = _valid(observation)
        conf = confidence_column(np.asarray(observation["candidates"]))
        admit = np.zeros_like(valid)
        idx = np.flatnonzero(valid)
        if len(idx):
            k = max(1, int(np.ceil(self.portion * len(idx))))
            order = idx[np.lexsort((idx, -conf[idx]))][:k]  # most confident first, ties by slot
            admit[order] = conf[order] >= self.min_confidence
        return _action(admit, self.filter_generic)


class OracleAgent:
    """Admit exactly the candidates that overlap real change: the upper bound of admission.

    It reads the ground truth through ``env.unwrapped.candidate_truth()``, an
    evaluation-only method; the observation never holds it.
    """

    def __init__(self, env: gym.Env[Any, Any], filter_generic: bool = True) -> None:
        self.env, self.filter_generic, self.name = env, filter_generic, "oracle"

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        truth = np.asarray(self.env.unwrapped.candidate_truth(), np.bool_)  # type: ignore[attr-defined]  # LCDEnv method; unwrapped is typed gym.Env
        return _action(truth & _valid(observation), self.filter_generic)


class AntiOracleAgent(OracleAgent):
    """Admit exactly the candidates the ground truth calls false alarms: the lower bound of admission.

    The complement of the oracle among the valid slots, with the oracle's filter bit.
    """

    def __init__(self, env: gym.Env[Any, Any], filter_generic: bool = True) -> None:
        super().__init__(env, filter_generic)
        self.name = "anti-oracle"

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        truth = np.asarray(self.env.unwrapped.candidate_truth(), np.bool_)  # type: ignore[attr-defined]  # LCDEnv method; unwrapped is typed gym.Env
        return _action(~truth & _valid(observation), self.filter_generic)


class TouchOracleAgent(OracleAgent):
    """Admit every candidate with a true pixel; reject only the pure false alarms.

    ``oracle`` calls a candidate real when most of its pixels are change, so
    it rejects a blob around an object with more background than object; under
    ``LCD-v1``'s rejection as not-change that teaches the object as background.
    This control reads ``env.unwrapped.candidate_overlap()`` (evaluation only).
    """

    def __init__(self, env: gym.Env[Any, Any], filter_generic: bool = True) -> None:
        super().__init__(env, filter_generic)
        self.name = "oracle-touch"

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        overlap = np.asarray(self.env.unwrapped.candidate_overlap(), np.float64)  # type: ignore[attr-defined]  # LCDEnv method; unwrapped is typed gym.Env
        return _action((overlap > 0.0) & _valid(observation), self.filter_generic)


class NoisyOracleAgent(OracleAgent):
    """The oracle's admission with a share ``p`` of the valid slots flipped: admission precision as a dose.

    Of a drive's ``n`` valid slots, ``p * n`` chosen at random are flipped
    (stochastic rounding: ``floor(p * n)`` or one more, so the share is ``p``
    on average); ``p = 0`` is the oracle, ``p = 1`` the anti-oracle. The
    draws come from the seed of :meth:`reset`, so an episode repeats. The
    filter bit is the oracle's.
    """

    def __init__(self, env: gym.Env[Any, Any], p: float, filter_generic: bool = True) -> None:
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise ValueError(f"noisy-oracle flip share must be in [0, 1], got {p!r}")
        super().__init__(env, filter_generic)
        self.p, self.name = float(p), f"noisy-oracle-{p:g}"
        self.rng = np.random.default_rng()

    def reset(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        valid = _valid(observation)
        truth = np.asarray(self.env.unwrapped.candidate_truth(), np.bool_)  # type: ignore[attr-defined]  # LCDEnv method; unwrapped is typed gym.Env
        admit = truth & valid
        idx = np.flatnonzero(valid)
        exact = self.p * len(idx)
        k = int(np.floor(exact)) + int(self.rng.random() < exact - np.floor(exact))
        flip = self.rng.choice(idx, size=k, replace=False)
        admit[flip] = ~admit[flip]
        return _action(admit, self.filter_generic)


# How far `noise-floor` moves LifelongConfig.retrain_seed (0 there: the usual retraining streams).
NOISE_FLOOR_SALT = 1

# The fixed ones (paper, paper-no-filter, generic-only) are lcd.lifelong.policy.FIXED_POLICIES.
BASELINES = (*FIXED_POLICIES, "random", "confidence", "oracle", "oracle-touch", "anti-oracle", "noisy-oracle",
             "noise-floor")  # fmt: skip
_NO_PARAMETER = (*FIXED_POLICIES, "oracle", "oracle-touch", "anti-oracle", "noise-floor")


def episode_env_kwargs(spec: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The env settings an episode of agent ``spec`` runs under: ``env_kwargs``, plus the agent's own.

    Only ``noise-floor`` has its own: the paper's policy retrained with other
    random streams, ``lifelong.retrain_seed`` raised by :data:`NOISE_FLOOR_SALT`
    over the comparison's (0 unless ``--lifelong`` sets it), so the spread
    between it and ``paper`` is the retraining noise of identical admissions.
    Every other agent gets ``env_kwargs`` unchanged.
    """
    if spec != "noise-floor":
        return env_kwargs
    lifelong = dict(env_kwargs.get("lifelong") or {})
    base = lifelong.get("retrain_seed", 0)
    if not isinstance(base, int) or isinstance(base, bool):
        raise ValueError(f"lifelong retrain_seed must be an int, got {base!r}")
    return {**env_kwargs, "lifelong": {**lifelong, "retrain_seed": base + NOISE_FLOOR_SALT}}


def _needs_env(name: str, env: gym.Env[Any, Any] | None) -> gym.Env[Any, Any]:
    if env is None:
        raise ValueError(f"the {name} agent needs the env (it reads env.unwrapped.candidate_truth())")
    return env


def make_baseline(spec: str, env: gym.Env[Any, Any] | None = None) -> Agent:
    """An agent from its name, with an optional parameter: ``"random:0.3"``, ``"noisy-oracle:0.2"``.

    Names: the fixed policies of :data:`lcd.lifelong.policy.FIXED_POLICIES`
    (paper: admit all, filter; paper-no-filter; generic-only: admit nothing),
    random[:p], confidence[:portion], oracle, oracle-touch, anti-oracle,
    noisy-oracle:p (the oracles need ``env``), noise-floor (the paper's
    policy; its episodes run under :func:`episode_env_kwargs`).
    """
    name, _, arg = spec.partition(":")
    try:
        value = float(arg) if arg else None
    except ValueError:
        raise ValueError(f"agent parameter of {spec!r} must be a number") from None
    if name in _NO_PARAMETER and value is not None:
        raise ValueError(f"agent {name!r} takes no parameter, got {spec!r}")
    if name in FIXED_POLICIES:
        return FixedAgent.of(FIXED_POLICIES[name])
    if name == "noise-floor":
        return FixedAgent.of(FIXED_POLICIES["paper"], name)
    if name == "random":
        return RandomAgent(0.5 if value is None else value)
    if name == "confidence":
        return ConfidenceAgent(0.5 if value is None else value)
    if name == "oracle":
        return OracleAgent(_needs_env(name, env))
    if name == "anti-oracle":
        return AntiOracleAgent(_needs_env(name, env))
    if name == "oracle-touch":
        return TouchOracleAgent(_needs_env(name, env))
    if name == "noisy-oracle":
        if value is None:
            raise ValueError(
                f"agent 'noisy-oracle' needs its flip share, e.g. 'noisy-oracle:0.2', got {spec!r}"
            )
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"noisy-oracle flip share must be in [0, 1], got {arg!r} in {spec!r}")
        return NoisyOracleAgent(_needs_env(name, env), value)
    raise ValueError(
        f"unknown agent {spec!r}; valid: {', '.join(BASELINES)} (random:p, confidence:portion, noisy-oracle:p)"
    )
