"""The workspace simulator: pybullet-rendered indoor drives with exact change masks.

Knows nothing of Gymnasium. Start with ``Workspace``.
"""

from lcd.sim.config import PRESETS, WORKSPACE_CODES, WORKSPACE_KINDS, SimConfig, sim_config
from lcd.sim.objects import GROUPS
from lcd.sim.simulator import Workspace, extra_round_names, round_groups

__all__ = [
    "GROUPS",
    "PRESETS",
    "WORKSPACE_CODES",
    "WORKSPACE_KINDS",
    "SimConfig",
    "Workspace",
    "extra_round_names",
    "round_groups",
    "sim_config",
]
