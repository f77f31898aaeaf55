"""Scoring a run's detector on the dataset's held-out drives: aligned once, scored every generation."""

from __future__ import annotations

import numpy as np

from lcd.align import AlignedRound, align_round
from lcd.data.pairs import PairBatch
from lcd.data.types import Dataset
from lcd.detect.cscd import CSCDNet
from lcd.detect.ref_cache import RefFeatureCache
from lcd.detect.train import predict
from lcd.evaluate import score_probabilities
from lcd.metrics import Scores

__all__ = ["RoundScorer"]


class RoundScorer:
    """The dataset's drives aligned to its reference frames (each once), and a detector's scores on them.

    ``ref_maps`` caches the reference branch's feature maps of the reference
    frames (the encoder is frozen after generation 1, so they are reused).
    """

    def __init__(self, dataset: Dataset, align: str, threshold: float) -> None:
        self.dataset, self.align, self.threshold = dataset, align, threshold
        self._aligned: dict[str, AlignedRound] = {}
        self.ref_maps = RefFeatureCache()

    def aligned(self, round_name: str) -> AlignedRound:
        """A dataset round aligned to the reference frames (computed once)."""
        if round_name not in self._aligned:
            rounds = self.dataset.rounds()
            if round_name not in rounds:
                raise ValueError(
                    f"dataset {self.dataset.name} has no round {round_name!r}; rounds: {', '.join(rounds)}"
                )
            self._aligned[round_name] = align_round(self.dataset.reference, rounds[round_name], self.align)
        return self._aligned[round_name]

    def forget(self, round_name: str) -> None:
        """Drop a learnt drive's alignment unless it is held out (its frames live on in the knowledge base)."""
        held = {self.dataset.test.name, *(r.name for r in self.dataset.validations)}
        if self.dataset.test_seen is not None:
            held.add(self.dataset.test_seen.name)
        if round_name not in held:
            self._aligned.pop(round_name, None)

    def evaluate(self, model: CSCDNet, round_name: str) -> Scores:
        """``model`` on drive ``round_name`` at the fixed threshold, and its pixel AP."""
        a = self.aligned(round_name)
        prob = predict(model, a.pairs.ref, a.pairs.live, ref_cache=self.ref_maps)
        return score_probabilities(prob, a, self.threshold)

    def validations(self, model: CSCDNet) -> tuple[Scores, tuple[Scores, ...] | None]:
        """``model`` on the validation drives pooled over their pixels, and (when there are several) each alone."""
        rounds = self.dataset.validations
        if len(rounds) == 1:
            return self.evaluate(model, rounds[0].name), None
        aligned = [self.aligned(r.name) for r in rounds]
        probs = [predict(model, a.pairs.ref, a.pairs.live, ref_cache=self.ref_maps) for a in aligned]
        pooled = AlignedRound(
            "+".join(a.name for a in aligned),
            PairBatch.concat([a.pairs for a in aligned]),
            tuple(x for a in aligned for x in a.alignments),
            all(a.labelled for a in aligned),
        )
        each = tuple(score_probabilities(p, a, self.threshold) for p, a in zip(probs, aligned))
        return score_probabilities(np.concatenate(probs), pooled, self.threshold), each

    def close(self) -> None:
        self.ref_maps.clear()
