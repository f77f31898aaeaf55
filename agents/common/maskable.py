"""MaskablePPO's actor-critic over a candidate set: the one module of ``agents/common`` that imports sb3-contrib.

Imported only where a MaskablePPO agent is trained (:mod:`agents.ppo`) or a
MaskablePPO model is loaded (:mod:`agents.common.loading`), so a core install
(no ``rl`` extra) runs everything else.
"""

from __future__ import annotations

from sb3_contrib.common.maskable.distributions import MaskableBernoulliDistribution
from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy

from agents.common.policies import SetPolicyMixin


class MaskableSetPolicy(SetPolicyMixin, MaskableActorCriticPolicy):  # type: ignore[misc]  # see SetPolicy
    """MaskablePPO's actor-critic over a candidate set; the env's ``action_masks()`` masks on top."""

    @property
    def two_way_logits(self) -> bool:  # type: ignore[override]
        """sb3-contrib's MultiBinary distribution takes two logits per bit."""
        return isinstance(self.action_dist, MaskableBernoulliDistribution)
