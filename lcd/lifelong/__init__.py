"""The lifelong loop: generation 1 from generic priors, then one generation per drive.

``LifelongRun`` owns a run directory (knowledge base, checkpoints, metrics);
an admission policy (``paper_policy`` is the paper's) decides which
candidates of each drive become training priors.
"""

from lcd.lifelong.config import LifelongConfig, lifelong_config
from lcd.lifelong.observe import Observation
from lcd.lifelong.policy import (
    FIXED_POLICIES,
    RENAMED,
    Admission,
    AdmissionPolicy,
    FixedPolicy,
    PolicyContext,
    admit_none,
    anti_oracle_policy,
    current_name,
    noisy_oracle_policy,
    oracle_policy,
    paper_policy,
    paper_policy_without_filter,
    renamed_note,
    touch_oracle_policy,
)
from lcd.lifelong.results import GenerationResult
from lcd.lifelong.run import LifelongRun

__all__ = [
    "FIXED_POLICIES",
    "RENAMED",
    "FixedPolicy",
    "current_name",
    "renamed_note",
    "anti_oracle_policy",
    "noisy_oracle_policy",
    "Admission",
    "AdmissionPolicy",
    "GenerationResult",
    "LifelongConfig",
    "LifelongRun",
    "Observation",
    "PolicyContext",
    "admit_none",
    "lifelong_config",
    "oracle_policy",
    "paper_policy",
    "paper_policy_without_filter",
    "touch_oracle_policy",
]
