"""The supervised upper reference: a detector trained with ground truth of the other object group.

For dataset ``XX-g`` the labelled round is ``group{3-g}`` of the same
workspace (the dataset's ``retrain`` round), aligned to the reference frames
with :func:`lcd.align.align_round`, which carries the ground truth and the
valid pixels along. The robot could not do this (it has no labels); the
method bounds what the adaptation could reach with perfect labels.

Two recipes (:class:`SupervisedConfig`):

- ``"decoder"`` (default): start from the generic detector of the same
  (workspace, seed) and retrain its decoder, encoder frozen, exactly as a
  lifelong generation does (``retrain_iterations`` steps), on every labelled
  pair plus ``synthetic_pairs`` synthetic pairs of the generic bank. The only
  difference from the paper's policy's generation 2 is the labels: ground
  truth on every frame instead of the detector's own detections. Costs one
  retraining.
- ``"scratch"``: train the whole network from scratch (``train_generation1``,
  ``gen1_iterations`` steps) on batches mixing labelled pairs (share
  ``real_share``) with freshly synthesised pairs. Closer to the paper's fully
  supervised network, at the cost of one more generation-1 training per
  dataset.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lcd.align import AlignedRound
from lcd.data.pairs import PairBatch
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import Sampler, retrain_decoder, train_generation1
from lcd.priors.types import ObjectPrior
from lcd.seeding import child_rng, child_seed
from lcd.synth import SynthConfig, make_sampler

MODES = ("decoder", "scratch")


@dataclass(frozen=True)
class SupervisedConfig:
    """How the supervised reference is trained (see the module docstring)."""

    mode: str = "decoder"  # "decoder" (generic detector, decoder retrained) or "scratch" (whole network)
    synthetic_pairs: int = 192  # decoder mode: synthetic pairs added to the labelled pairs
    real_share: float = 0.5  # scratch mode: share of each batch drawn from the labelled pairs

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown supervised mode {self.mode!r}; valid: {', '.join(MODES)}")
        if self.synthetic_pairs < 0:
            raise ValueError(f"synthetic_pairs must be >= 0, got {self.synthetic_pairs}")
        if not 0.0 < self.real_share <= 1.0:
            raise ValueError(f"real_share must be in (0, 1], got {self.real_share}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def labelled_pairs(aligned: AlignedRound) -> PairBatch:
    """The aligned pairs of a labelled round (warped ground truth, valid pixels)."""
    if not aligned.labelled:
        raise ValueError(f"round {aligned.name!r} has no ground truth: the supervised reference needs labels")
    return aligned.pairs


def mixed_sampler(labelled: PairBatch, synthetic: Sampler, real_share: float) -> Sampler:
    """A sampler whose batches hold ``round(real_share * n)`` labelled pairs, the rest synthetic."""
    if len(labelled) == 0:
        raise ValueError("mixed_sampler needs at least one labelled pair")

    def sample(rng: np.random.Generator, n: int) -> PairBatch:
        n_real = min(n, max(1, int(round(real_share * n))))
        real = labelled.subset(rng.integers(len(labelled), size=n_real))
        return real if n_real == n else PairBatch.concat([real, synthetic(rng, n - n_real)])

    return sample


def train_supervised(
    labelled: PairBatch,
    references: np.ndarray,
    bank: Sequence[ObjectPrior],
    detector: DetectorConfig,
    synth: SynthConfig,
    seed: int,
    config: SupervisedConfig = SupervisedConfig(),  # noqa: B008 (frozen)
    generic: CSCDNet | None = None,
    progress: bool = False,
) -> CSCDNet:
    """The supervised detector.

    Args:
        labelled: aligned labelled pairs of the other group's round (:func:`labelled_pairs`).
        references: (N, H, W, 3) uint8 reference frames (backgrounds of the synthetic pairs).
        bank: the generic object bank pasted onto them.
        detector: detector config (its budgets: ``retrain_iterations`` or ``gen1_iterations``).
        synth: synthesis parameters (the generic detector's).
        seed: run seed; every stream is named under ``child_seed(seed, "supervised", ...)``.
        config: the recipe.
        generic: the generic detector to start from (required in decoder mode, left unchanged).
        progress: progress bars.
    """
    synthetic = make_sampler(references, bank, synth)
    if config.mode == "scratch":
        sampler = mixed_sampler(labelled, synthetic, config.real_share)
        return train_generation1(detector, sampler, child_seed(seed, "supervised", "scratch"), progress)
    if generic is None:
        raise ValueError("the decoder recipe starts from the generic detector: pass generic=")
    parts = [labelled]
    if config.synthetic_pairs:
        parts.append(synthetic(child_rng(seed, "supervised", "synthetic"), config.synthetic_pairs))
    pairs = PairBatch.concat(parts)
    return retrain_decoder(
        generic, detector, pairs, child_seed(seed, "supervised", "retrain"), progress=progress
    )
