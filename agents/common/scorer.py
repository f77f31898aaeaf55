"""The candidate scorer as an agent: sampled bits while training, ``p > 0.5`` when deterministic.

REINFORCE (:mod:`agents.reinforce`), DVRL (:mod:`agents.dvrl`, with the
marginal input) and imitation (:mod:`agents.imitation`) train the same
:class:`~agents.common.networks.CandidateScorer` and save it as
``model.pt``, its ``state_dict`` (read back with
``torch.load(weights_only=True)``), the network's sizes in the sidecar's
``scorer``. Torch only: loading a scorer needs neither stable-baselines3 nor
sb3-contrib.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from agents.common.networks import CandidateScorer


def obs_tensors(obs: dict[str, np.ndarray]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One observation as batch-of-one tensors: (1, K, F), bool (1, K), (1, S)."""
    cand = torch.as_tensor(np.asarray(obs["candidates"], np.float32)).unsqueeze(0)
    valid = torch.as_tensor(np.asarray(obs["valid"]) > 0.5).unsqueeze(0)
    return cand, valid, torch.as_tensor(np.asarray(obs["state"], np.float32)).unsqueeze(0)


class ScorerAgent:
    """A :class:`CandidateScorer` that acts: sampled bits while training, ``p > 0.5`` when deterministic."""

    def __init__(self, scorer: CandidateScorer, seed: int = 0) -> None:
        self.scorer = scorer
        self.generator = torch.Generator().manual_seed(seed)

    def logits(self, obs: dict[str, np.ndarray], learn: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """(K + 1,) logits (admit bits, then filter) and (K + 1,) bool of the bits that count.

        ``learn``: first fold the observation into the scorer's input statistics (training only).
        """
        cand, valid, state = obs_tensors(obs)
        if learn:
            self.scorer.update_norms(cand, valid, state)
        admit, filt = self.scorer(cand, valid, state)
        return torch.cat([admit[0], filt]), torch.cat([valid[0], torch.ones(1, dtype=torch.bool)])

    def act(self, obs: dict[str, np.ndarray], deterministic: bool = True) -> np.ndarray:
        with torch.no_grad():
            logits, live = self.logits(obs)
            if deterministic:
                bits = logits > 0
            else:
                bits = torch.rand(logits.shape, generator=self.generator) < torch.sigmoid(logits)
        return (bits & live).numpy().astype(np.int8)

    def save(self, path: Path) -> None:
        torch.save(self.scorer.state_dict(), path)

    @classmethod
    def load(cls, path: Path, meta: dict[str, Any]) -> ScorerAgent:
        scorer = CandidateScorer(**meta["scorer"])
        scorer.load_state_dict(torch.load(path, weights_only=True, map_location="cpu"))
        scorer.eval()
        return cls(scorer)
