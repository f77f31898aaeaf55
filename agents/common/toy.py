"""A toy admission env with LCD-v0's spaces whose oracle is easy: for testing that learned agents learn.

Each step is one drive with ``1 .. max_candidates`` random candidates, about
``real_frac`` of them real. Every feature is uniform noise except
``signal_feature``: real candidates draw it from [0.6, 1], false ones from
[0, 0.4], so one threshold separates them (the detector's confidence,
``prob_mean``, carries no information). The reward is the F-score, in points,
of the admitted slots against the real ones; the filter bit is ignored. An
episode is ``rounds`` drives. The episode seed (``reset(seed=...)``) decides
everything; the env needs no simulator and steps in microseconds.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from lcd.candidates import FEATURES
from lcd_env.encoding import N_FEATURES, STATE_NAMES, decode_action, env_spaces


def admission_f_score(admit: np.ndarray, real: np.ndarray) -> tuple[float, float, float]:
    """(precision, recall, F) in points of boolean ``admit`` against ``real`` (100 when both are empty)."""
    tp = float(np.sum(admit & real))
    if not admit.any() and not real.any():
        return 100.0, 100.0, 100.0
    p = tp / max(float(admit.sum()), 1.0)
    r = tp / max(float(real.sum()), 1.0)
    f = 2 * p * r / (p + r) if p + r > 0 else 0.0
    return 100 * p, 100 * r, 100 * f


class ToyAdmissionEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """LCD-v0's observation and action spaces over synthetic candidates, one feature separating the real ones.

    Arguments: ``max_candidates`` (slots K, default 64 as LCD-Tiny-v0),
    ``rounds`` (drives per episode, 2), ``real_frac`` (expected share of real
    candidates, 0.5), ``signal_feature`` (the separating feature,
    ``"residual_component"``).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        max_candidates: int = 64,
        rounds: int = 2,
        real_frac: float = 0.5,
        signal_feature: str = "residual_component",
    ) -> None:
        names = [f.name for f in FEATURES]
        if signal_feature not in names:
            raise ValueError(f"unknown signal_feature {signal_feature!r}; valid: {', '.join(names)}")
        self.max_candidates, self.rounds, self.real_frac = max_candidates, rounds, real_frac
        self.signal = names.index(signal_feature)
        self.observation_space, self.action_space = env_spaces(max_candidates)
        self._n, self._real, self._step, self._last_f = 0, np.zeros(max_candidates, bool), 0, 0.0
        self._obs: dict[str, np.ndarray] | None = None
        self._episode_start: Mapping[str, Any] | None = None  # generator state at the last reset

    def _drive(self) -> None:
        rng, k = self.np_random, self.max_candidates
        n = int(rng.integers(1, k + 1))
        real = np.zeros(k, bool)
        real[:n] = rng.random(n) < self.real_frac
        cand = np.zeros((k, N_FEATURES), np.float32)
        cand[:n] = rng.random((n, N_FEATURES))
        cand[:n, self.signal] = np.where(real[:n], rng.uniform(0.6, 1.0, n), rng.uniform(0.0, 0.4, n))
        valid = np.zeros(k, np.float32)
        valid[:n] = 1.0
        state = np.zeros(len(STATE_NAMES), np.float32)
        state[STATE_NAMES.index("progress")] = self._step / self.rounds
        state[STATE_NAMES.index("last_val_f")] = self._last_f / 100.0
        state[STATE_NAMES.index("candidates_frac")] = n / k
        state[STATE_NAMES.index("confidence_mean")] = 0.5
        self._n, self._real = n, real
        self._obs = {"candidates": cand, "valid": valid, "state": state}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if (options or {}).get("repeat"):  # replay the last episode (as agents.common.envs.PoolSeeds does)
            if self._episode_start is None:
                raise RuntimeError("toy env: nothing to repeat before the first reset")
            self.np_random.bit_generator.state = self._episode_start
        self._episode_start = copy.deepcopy(self.np_random.bit_generator.state)
        self._step, self._last_f = 0, 0.0
        self._drive()
        assert self._obs is not None
        return self._obs, {"next_candidates": self._n}

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("toy env: call reset() before step()")
        bits = decode_action(action, self.max_candidates + 1, repr(self.action_space))
        admit = bits[:-1].copy()
        admit[self._n :] = False
        p, r, f = admission_f_score(admit, self._real)
        info = {
            "precision": p,
            "recall": r,
            "f_score": f,
            "admitted": int(admit.sum()),
            "filtered": bool(bits[-1]),
        }
        self._step += 1
        self._last_f = f
        terminated = self._step >= self.rounds
        last = self._obs
        self._obs = None
        if not terminated:
            self._drive()
        obs = self._obs if self._obs is not None else {k: v.copy() for k, v in last.items()}
        return obs, f, terminated, False, info

    def action_masks(self) -> np.ndarray:
        """(2 * (K + 1),) bool, as LCD-v0's: padded slots may only be 0."""
        one = np.zeros(self.max_candidates + 1, bool)
        one[: self._n] = True
        one[-1] = True
        return np.stack([np.ones_like(one), one], axis=1).reshape(-1)

    def candidate_truth(self) -> np.ndarray:
        """(K,) bool: which slots are real (for the oracle)."""
        return self._real.copy()
