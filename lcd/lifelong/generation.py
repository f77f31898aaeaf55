"""The parts of one generation that need no run state: its knowledge-base entries and its retraining.

A generation (``LifelongRun.apply``) turns the policy's admission of one
drive into entries (:func:`admission_entries`), adds the generic bank's
verdict when the filter ran (:func:`bank_verdict`), stages both in the
knowledge base, retrains detector ``g`` from the staged knowledge base
(:func:`retrain_detector`) and only then commits.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from lcd.candidates import to_prior
from lcd.data.types import Round
from lcd.detect.config import DetectorConfig
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import retrain_decoder
from lcd.kb import DetectedEntry, KnowledgeBase, PriorEntry, RejectedEntry
from lcd.lifelong.config import RETRAIN_SCHEDULES, LifelongConfig
from lcd.lifelong.observe import Observation
from lcd.lifelong.policy import Admission
from lcd.lifelong.training import balanced_set, retraining_set
from lcd.priors import ObjectPrior, PriorFilter
from lcd.seeding import child_rng, child_seed

__all__ = ["admission_entries", "bank_verdict", "retrain_detector", "retrain_rate"]


def admission_entries(
    obs: Observation, admission: Admission, live_round: Round, rejected: str
) -> list[DetectedEntry]:
    """The admitted candidates as entries, then (``rejected="negative"``) the rejected ones.

    Every entry keeps its whole frame; the frame's change label is the union of
    its admitted candidates' masks (a rejected candidate is not-change there).
    """
    out = []
    labels: dict[int, np.ndarray] = {}
    for j in np.flatnonzero(admission.admit):
        i = int(obs.frame_of[j])
        labels.setdefault(i, np.zeros(obs.valid.shape[1:], bool))
        labels[i] |= obs.candidates[j].full_mask()
    chosen = list(np.flatnonzero(admission.admit))
    if rejected == "negative":
        chosen += list(np.flatnonzero(~admission.admit))
    for j in chosen:
        c = obs.candidates[j]
        i = int(obs.frame_of[j])
        h = obs.homographies[i]
        ref_index = live_round.frames[i].reference_index
        meta = {"reference_frame": int(ref_index if ref_index is not None else i),
                "homography": None if h is None else h.tolist()}  # fmt: skip
        prior = to_prior(c, obs.live[i])
        prior = replace(prior, meta={**prior.meta, **meta})
        entry_type = DetectedEntry if admission.admit[j] else RejectedEntry
        out.append(
            entry_type.from_prior(
                prior,
                frame_rgb=obs.live[i],
                frame_mask=labels[i] if i in labels else np.zeros(obs.valid.shape[1:], bool),
                round=obs.round_name,
                frame_id=i,
                confidence=c.confidence,
                policy=admission.policy,
                bbox=c.bbox,
                features={k: float(v) for k, v in c.feature_dict().items()},
            )
        )
    return out


def bank_verdict(flt: PriorFilter, bank: list[ObjectPrior], threshold: float) -> list[PriorEntry]:
    """Every generic prior with its filter score, kept when the score reaches ``threshold``."""
    scores = flt.score(bank)
    return [PriorEntry.from_prior(replace(p, filter_score=float(sc)), kept=bool(sc >= threshold))
            for p, sc in zip(bank, scores)]  # fmt: skip


def retrain_rate(schedule: str, peak: float, iterations: int) -> Callable[[int], float] | None:
    """The decoder's learning rate per retraining step: None for ``"constant"`` (``peak`` throughout),
    else half a cosine from ``peak`` at step 0 to 0 after the last step."""
    if schedule == "constant":
        return None
    if schedule not in RETRAIN_SCHEDULES:
        raise ValueError(f"unknown retrain schedule {schedule!r}; valid: {', '.join(RETRAIN_SCHEDULES)}")
    return lambda it: peak * 0.5 * (1.0 + math.cos(math.pi * it / max(iterations, 1)))


def retrain_detector(kb: KnowledgeBase, g: int, cfg: LifelongConfig, det_cfg: DetectorConfig, synth: Any,
                     seed: int, previous: CSCDNet, progress: bool = False) -> CSCDNet:  # fmt: skip
    """Detector ``g`` (g > 1): ``previous``'s decoder retrained on the knowledge base at ``g``.

    The retraining set and its batch order are seeded by (``seed``, ``g``) and
    the config's ``retrain_seed`` only, never by the set's size, so two runs of
    one seed draw the same noise whatever their policies admitted. The decoder's
    rate follows ``cfg.retrain_schedule`` (:func:`retrain_rate`).
    """
    salt: tuple[int | str, ...] = () if cfg.retrain_seed == 0 else ("salt", cfg.retrain_seed)
    index = None
    if cfg.sampling == "balanced":
        pairs, index = balanced_set(kb, g, cfg, synth, child_seed(seed, "retrain-set", g, *salt),
                                    det_cfg.retrain_iterations, det_cfg.batch_size)  # fmt: skip
    else:
        pairs = retraining_set(kb, g, cfg, synth, child_rng(seed, "retrain-set", g, *salt))
    rate = retrain_rate(cfg.retrain_schedule, det_cfg.lr, det_cfg.retrain_iterations)
    return retrain_decoder(previous, det_cfg, pairs, child_seed(seed, "retrain", g, *salt),
                           progress=progress, index=index, rate=rate)  # fmt: skip
