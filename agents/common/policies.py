"""stable-baselines3's actor-critic over a drive's candidates as a set: the set network as its extractor.

:class:`SetPolicy` is SB3's ``ActorCriticPolicy`` with
:class:`~agents.common.networks.SetNetwork` as the ``mlp_extractor`` (the
observation flattened by :class:`FlatObs`) and no action layer of its own:
the actor's latent already is the K + 1 Bernoulli logits. MaskablePPO's
version, whose MultiBinary distribution takes two logits per bit, is in
:mod:`agents.common.maskable` (the module that needs sb3-contrib).
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from agents.common.networks import SetNetwork

OBS_KEYS = ("candidates", "valid", "state")


def box_shape(space: gym.spaces.Dict, key: str) -> tuple[int, ...]:
    """The shape of ``space[key]``."""
    return cast(gym.spaces.Box, space[key]).shape  # the LCD observation's entries are Boxes (make_spaces)


class FlatObs(BaseFeaturesExtractor):
    """The Dict observation as one flat ``[candidates, valid, state]`` vector (no parameters)."""

    def __init__(self, observation_space: gym.spaces.Dict) -> None:
        k, f = box_shape(observation_space, "candidates")
        super().__init__(observation_space, k * f + k + box_shape(observation_space, "state")[0])

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        return torch.cat([observations[key].flatten(start_dim=1) for key in OBS_KEYS], dim=1)


class BitLogits(nn.Module):
    """(B, n) Bernoulli logits -> (B, 2n) two-way logits ``[0, l]`` per bit (sb3-contrib's MultiBinary layout)."""

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        return torch.stack([torch.zeros_like(logits), logits], dim=-1).flatten(start_dim=1)


class SetPolicyMixin:
    """Builds :class:`~agents.common.networks.SetNetwork` as the extractor; the action net only reshapes its logits.

    ``two_way_logits``: the distribution takes two logits per bit (sb3-contrib's
    MaskablePPO), so the action net writes ``[0, l]`` per bit, the same Bernoulli.
    """

    two_way_logits = False
    action_net: nn.Module

    def __init__(self, *args: Any, hidden: int = 64, attention: bool = False, **kwargs: Any) -> None:
        self.set_hidden, self.set_attention = hidden, attention
        kwargs.setdefault("features_extractor_class", FlatObs)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        space = self.observation_space  # type: ignore[attr-defined]
        k, f = box_shape(space, "candidates")
        self.mlp_extractor = SetNetwork(
            k,
            f,
            box_shape(space, "state")[0],
            self.set_hidden,
            self.set_attention,
            self.activation_fn,  # type: ignore[attr-defined]
        )

    def _build(self, lr_schedule: Schedule) -> None:
        super()._build(lr_schedule)  # type: ignore[misc]
        self.action_net = BitLogits() if self.two_way_logits else nn.Identity()
        for layer in self.mlp_extractor.output_layers():
            nn.init.orthogonal_(layer.weight, gain=0.01)
            nn.init.zeros_(layer.bias)
        self.optimizer = self.optimizer_class(  # type: ignore[attr-defined]
            self.parameters(),  # type: ignore[attr-defined]
            lr=lr_schedule(1),
            **self.optimizer_kwargs,  # type: ignore[attr-defined]
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()  # type: ignore[misc]
        data.update(hidden=self.set_hidden, attention=self.set_attention)
        return data


class SetPolicy(SetPolicyMixin, ActorCriticPolicy):  # type: ignore[misc]  # SB3 types mlp_extractor as its MlpExtractor
    """PPO's actor-critic over a candidate set (``policy_kwargs``: ``hidden``, ``attention``)."""
