"""The old home of :mod:`agents.evaluation.stats`, kept because ``agents/benchmark.py`` imports it from here."""

from agents.evaluation.stats import (
    EXACT_MAX,
    PairedResult,
    bootstrap_ci,
    cluster_differences,
    cluster_of,
    compare_to_reference,
    holm,
    sign_flip_p,
)

__all__ = [
    "EXACT_MAX",
    "PairedResult",
    "bootstrap_ci",
    "cluster_differences",
    "cluster_of",
    "compare_to_reference",
    "holm",
    "sign_flip_p",
]
