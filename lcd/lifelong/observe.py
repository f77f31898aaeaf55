"""One drive seen by the current detector: aligned pairs, change probabilities, candidates."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from lcd.align import AlignedRound
from lcd.candidates import Candidate, CandidateTruth, candidate_truth, extract_candidates
from lcd.detect.cscd import CSCDNet
from lcd.detect.ref_cache import RefFeatureCache
from lcd.detect.train import predict
from lcd.lifelong.config import LifelongConfig
from lcd.priors.types import ObjectPrior

FilterScorer = Callable[[Sequence[ObjectPrior]], np.ndarray]


@dataclass(frozen=True)
class Observation:
    """What a policy sees of one drive. Ground truth is not in it (see ``truth``).

    ``candidates`` are flattened over frames in frame order; ``frame_of[i]`` is
    the frame of candidate i; ``ref``, ``live`` (aligned), ``valid`` and
    ``prob`` are (N, H, W[, 3]) per frame.
    """

    round_name: str
    ref: np.ndarray
    live: np.ndarray
    valid: np.ndarray
    prob: np.ndarray
    candidates: tuple[Candidate, ...]
    frame_of: np.ndarray
    homographies: tuple[np.ndarray | None, ...]
    dropped: int  # components cut by max_candidates_per_frame, counted, never silent
    small: int  # components below min_area

    def __len__(self) -> int:
        return len(self.candidates)


def observe(
    model: CSCDNet,
    aligned: AlignedRound,
    cfg: LifelongConfig,
    filter_scorer: FilterScorer | None = None,
    ref_cache: RefFeatureCache | None = None,
) -> Observation:
    """Detect on an aligned round and split every frame's change map into candidates."""
    p = aligned.pairs
    prob = predict(model, p.ref, p.live, ref_cache=ref_cache)
    cands: list[Candidate] = []
    frame_of: list[int] = []
    dropped = small = 0
    for i, a in enumerate(aligned.alignments):
        res = extract_candidates(
            prob[i],
            p.live[i],
            p.ref[i],
            p.valid[i],
            threshold=cfg.threshold,
            min_area=cfg.min_area,
            residual=a.residual_map,
            frame_id=i,
            round_name=aligned.name,
            filter_scorer=filter_scorer,
            max_candidates=cfg.max_candidates_per_frame,
        )
        cands += list(res)
        frame_of += [i] * len(res)
        dropped += res.n_dropped
        small += res.n_small
    return Observation(
        round_name=aligned.name,
        ref=p.ref,
        live=p.live,
        valid=p.valid,
        prob=prob,
        candidates=tuple(cands),
        frame_of=np.asarray(frame_of, dtype=np.int64),
        homographies=tuple(a.homography for a in aligned.alignments),
        dropped=dropped,
        small=small,
    )


def truth(obs: Observation, aligned: AlignedRound) -> list[CandidateTruth]:
    """Ground-truth overlap of every candidate (for analysis and oracle policies only)."""
    if not aligned.labelled:
        raise ValueError(f"round {aligned.name!r} has no ground truth")
    out: list[CandidateTruth] = []
    for i in range(len(aligned.alignments)):
        idx = np.flatnonzero(obs.frame_of == i)
        if len(idx):
            out += candidate_truth(
                [obs.candidates[j] for j in idx], aligned.pairs.change[i], aligned.pairs.valid[i]
            )
    return out
