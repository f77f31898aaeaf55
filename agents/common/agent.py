"""The agent protocol: what the episode runner, ``lcd run`` and the comparison need of an agent.

An agent is ``reset(seed)`` at the start of an episode and asked
``act(observation) -> action`` at every step; the action is a
``MultiBinary(max_candidates + 1)`` array (admit bits, then the filter bit),
with the bits of padded slots at 0.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Agent(Protocol):
    """What the runner needs of an agent."""

    name: str

    def reset(self, seed: int | None = None) -> None:
        """Start an episode (``seed`` decides any randomness of the agent)."""

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """The action for one drive's observation."""
