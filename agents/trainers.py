"""``lcd train``: which trainer trains an agent, and its flags, the union of every trainer's ``Args``.

Each algorithm is one module with its dataclass of arguments and its
``train`` (:mod:`agents.ppo`, :mod:`agents.reinforce`, :mod:`agents.dvrl`, :mod:`agents.imitation`);
this module only dispatches to them. ``lcd train --agent NAME ...`` takes a
flag per field of any trainer's ``Args`` (:mod:`agents.common.flags`) and
refuses a flag the agent's trainer does not have.
"""

from __future__ import annotations

import argparse
from types import ModuleType
from typing import Any

from agents import dvrl, imitation, ppo, reinforce
from agents.common import flags
from agents.common.args import TrainResult
from agents.common.sidecar import LEARNED

TRAINERS: dict[str, ModuleType] = {
    "PPO": ppo,
    "MaskablePPO": ppo,
    "REINFORCE": reinforce,
    "DVRL": dvrl,
    "BC": imitation,
}
"""algorithm (``LEARNED[agent][0]``) -> the module that trains it"""

ARGS: tuple[type, ...] = (ppo.Args, reinforce.Args, dvrl.Args, imitation.Args)
"""every trainer's ``Args``, in the order their flags are listed"""


def trainer(agent: str) -> ModuleType:
    """The module that trains ``agent`` (PPO's for a name that is not a learned agent: its ``Args`` refuses it)."""
    algo = LEARNED.get(agent, ("PPO",))[0]
    return TRAINERS[algo]


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """One flag per field of the trainers' ``Args`` (``--n-steps``, ``--no-tensorboard``); ``--agent`` required."""
    flags.add_arguments(parser, ARGS, required=("agent",))


def args_from_namespace(ns: argparse.Namespace) -> Any:
    """The agent's ``Args`` from the flags that were given; ``ValueError`` naming a flag its trainer lacks."""
    return flags.build(trainer(ns.agent).Args, flags.given(ns, ARGS), default_out=f"runs/agents/{ns.agent}")


def train(args: Any) -> TrainResult:
    """Train with ``args`` (an ``Args`` of the agent's trainer); returns its ``TrainResult``."""
    return trainer(args.agent).train(args)
