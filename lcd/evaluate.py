"""Score change masks on an aligned round the way the paper does: pooled pixel F-score over the valid pixels."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lcd.align.rounds import AlignedRound
from lcd.classical import BaselineConfig, classical_change_batch
from lcd.metrics import Scores, average_precision, pooled_scores, threshold


def score_masks(pred: np.ndarray, aligned: AlignedRound) -> Scores:
    """Pooled precision / recall / F of (N, H, W) bool predictions over the valid pixels."""
    if not aligned.labelled:
        raise ValueError(f"round {aligned.name!r} has no ground-truth masks to score against")
    return pooled_scores(pred, aligned.pairs.change, aligned.pairs.valid)


def score_probabilities(prob: np.ndarray, aligned: AlignedRound, t: float = 0.5) -> Scores:
    """``score_masks`` of ``prob > t``, with the pixel average precision of ``prob`` over the valid pixels."""
    s = score_masks(threshold(prob, t), aligned)
    ap = average_precision(prob, aligned.pairs.change, aligned.pairs.valid)
    return Scores(s.precision, s.recall, s.f_score, ap)


def classical_scores(aligned: AlignedRound, config: BaselineConfig = BaselineConfig()) -> Scores:  # noqa: B008
    """The classical baseline (difference + Otsu + morphology) on the aligned round."""
    p = aligned.pairs
    return score_masks(classical_change_batch(p.ref, p.live, p.valid, config), aligned)


def detector_scores(
    predict_fn: Callable[[np.ndarray, np.ndarray], np.ndarray], aligned: AlignedRound, t: float = 0.5
) -> tuple[Scores, np.ndarray]:
    """Scores and probabilities of a detector ``predict_fn(ref, live) -> (N, H, W) probabilities``."""
    prob = predict_fn(aligned.pairs.ref, aligned.pairs.live)
    return score_probabilities(prob, aligned, t), prob
