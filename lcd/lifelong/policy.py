"""Admission policies: which candidate priors of a drive join the knowledge base.

A policy is a plain callable ``policy(observation, context) -> Admission``. It
sees the candidates and their features, never the ground truth; an oracle is
built explicitly from the truth (:func:`oracle_policy`) for analysis.

The fixed policies (:data:`FIXED_POLICIES`: ``paper``, ``paper-no-filter``,
``generic-only``) carry the names that `lcd paper`'s methods, `lcd compare`'s
baseline agents and the protocol's policies share; :data:`RENAMED` maps the
names used before.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from lcd.candidates import CandidateTruth
from lcd.lifelong.observe import Observation


@dataclass(frozen=True)
class PolicyContext:
    """What a policy may know about the run besides the candidates."""

    generation: int  # the generation this admission will create
    round_name: str  # the drive the candidates come from
    kb_counts: dict[str, int]  # entries by kind in the knowledge base so far
    last_validation_f: float  # validation F-score (fraction) of the current detector
    generic_filter_scores: (
        np.ndarray
    )  # (N,) latest filter scores of the generic bank (empty if never filtered)


@dataclass(frozen=True)
class Admission:
    """A policy's decision: one bit per candidate (in ``Observation.candidates`` order) and the filter bit."""

    admit: np.ndarray  # (N,) bool
    filter_generic: bool
    policy: str  # name recorded with every admitted entry

    def __post_init__(self) -> None:
        if self.admit.ndim != 1 or self.admit.dtype != np.bool_:
            raise ValueError(
                f"Admission.admit must be a 1-D bool array, got {self.admit.shape} {self.admit.dtype}"
            )


AdmissionPolicy = Callable[[Observation, PolicyContext], Admission]


@dataclass(frozen=True)
class FixedPolicy:
    """A policy blind to the candidates' features: admit every candidate or none, filter or not.

    Called as an :data:`AdmissionPolicy`; ``name`` is recorded with every
    admitted entry and in the metrics line of every generation it makes.
    """

    name: str
    admit_all: bool  # admit every candidate (else none)
    filter_generic: bool  # filter the generic bank
    summary: str  # one line: what it is

    def __call__(self, obs: Observation, ctx: PolicyContext) -> Admission:
        return Admission(np.full(len(obs.candidates), self.admit_all, bool), self.filter_generic, self.name)


# The fixed policies, by name: the one vocabulary of `lcd paper`'s methods, `lcd compare`'s
# baseline agents and the protocol's policies.
FIXED_POLICIES: dict[str, FixedPolicy] = {p.name: p for p in (
    #           name               admit all  filter  what it is
    FixedPolicy("paper",           True,      True,   "the paper's policy: admit every detection, filter the bank"),
    FixedPolicy("paper-no-filter", True,      False,  "the paper's ablation: admit every detection, keep the bank"),
    FixedPolicy("generic-only",    False,     False,  "admit nothing: retrain on the generic bank only"),
)}  # fmt: skip
# Names used before the vocabulary was one: old name -> name (`lcd paper`'s methods, the protocol's "none").
RENAMED: dict[str, str] = {
    "proposed": "paper",
    "proposed_no_filter": "paper-no-filter",
    "none": "generic-only",
}

paper_policy = FIXED_POLICIES["paper"]
paper_policy_without_filter = FIXED_POLICIES["paper-no-filter"]
admit_none = FIXED_POLICIES["generic-only"]


def current_name(name: str) -> str:
    """``name``, or what it is called now if it is an old name (:data:`RENAMED`)."""
    return RENAMED.get(name, name)


def renamed_note(names: Iterable[str]) -> str | None:
    """One line naming the old names among ``names`` and what they are called now; None if none is old."""
    old = list(dict.fromkeys(n for n in names if n in RENAMED))
    if not old:
        return None
    renames = ", ".join(f"{o!r} is now {RENAMED[o]!r}" for o in old)
    return f"deprecated name{'s' if len(old) > 1 else ''}: {renames} (still accepted for now)"


def oracle_policy(
    truth_of: Callable[[Observation], list[CandidateTruth]], filter_generic: bool = True
) -> AdmissionPolicy:
    """A policy that admits exactly the candidates the ground truth calls real (analysis only)."""

    def policy(obs: Observation, ctx: PolicyContext) -> Admission:
        truths = truth_of(obs)
        return Admission(np.array([t.is_real for t in truths], bool), filter_generic, "oracle")

    return policy


def anti_oracle_policy(
    truth_of: Callable[[Observation], list[CandidateTruth]], filter_generic: bool = True
) -> AdmissionPolicy:
    """A policy that admits exactly the false alarms (analysis only: the benchmark's lower control)."""

    def policy(obs: Observation, ctx: PolicyContext) -> Admission:
        truths = truth_of(obs)
        return Admission(np.array([not t.is_real for t in truths], bool), filter_generic, "anti-oracle")

    return policy


def noisy_oracle_policy(
    truth_of: Callable[[Observation], list[CandidateTruth]], p: float, seed: int, filter_generic: bool = True
) -> AdmissionPolicy:
    """The oracle's bits with a share ``p`` of the candidates flipped (analysis only: dose-response).

    ``round(p * n)`` candidates of each drive are flipped, chosen by a stream of
    ``seed`` and the generation, so a policy's episodes repeat bit for bit.
    """
    if isinstance(p, bool) or not 0.0 <= p <= 1.0:
        raise ValueError(f"noisy oracle: p must be a share in [0, 1], got {p!r}")
    from lcd.seeding import child_rng

    def policy(obs: Observation, ctx: PolicyContext) -> Admission:
        bits = np.array([t.is_real for t in truth_of(obs)], bool)
        flip = child_rng(seed, "noisy-oracle", ctx.generation).permutation(len(bits))[: round(p * len(bits))]
        bits[flip] = ~bits[flip]
        return Admission(bits, filter_generic, f"noisy-oracle:{p:g}")

    return policy


def touch_oracle_policy(
    truth_of: Callable[[Observation], list[CandidateTruth]], filter_generic: bool = True
) -> AdmissionPolicy:
    """Admit every candidate that touches real change, reject only pure false alarms (analysis only).

    :func:`oracle_policy` calls a candidate real when most of its pixels are
    change; a blob around an object with more background than object is then
    rejected, which under ``rejected="negative"`` teaches the object as not
    change. This control keeps every candidate with any true pixel.
    """

    def policy(obs: Observation, ctx: PolicyContext) -> Admission:
        truths = truth_of(obs)
        return Admission(np.array([t.precision > 0.0 for t in truths], bool), filter_generic, "oracle-touch")

    return policy
