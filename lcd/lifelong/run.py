"""A lifelong run: generation 1, then one generation per drive, persistent and resumable.

The run directory (:mod:`lcd.lifelong.store`) holds ``run.json``, the
knowledge base, the checkpoints, the filters and ``metrics.jsonl``.

Order inside a generation: observe the drive, ask the policy, fit the filter
(if asked), stage detections and the bank's verdict as one knowledge-base
generation, retrain the decoder from the staged knowledge base alone and only
then commit it (so a diverged training, FloatingPointError, commits nothing), save the
checkpoint, evaluate, append the metrics line. ``lcd.faults`` points mark
these steps for crash tests. A run killed anywhere resumes
from its last committed generation; what a crash lost is recomputed from the
knowledge base with the same seeds, so the results equal an uninterrupted run.
"""

from __future__ import annotations

import os
from dataclasses import replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from lcd.align import AlignedRound
from lcd.candidates import CandidateTruth
from lcd.data.types import Dataset
from lcd.detect.checkpoint import load_checkpoint, save_checkpoint, state_digest
from lcd.detect.config import config_hash, detector_config
from lcd.detect.cscd import CSCDNet
from lcd.detect.generic import GENERIC_SYNTH, generic_detector
from lcd.faults import fault_point
from lcd.kb import DetectedEntry, KnowledgeBase, PriorEntry, ReferenceEntry
from lcd.lifelong.config import LifelongConfig
from lcd.lifelong.evaluation import RoundScorer
from lcd.lifelong.generation import admission_entries, bank_verdict, retrain_detector
from lcd.lifelong.observe import Observation, observe, truth
from lcd.lifelong.policy import Admission, AdmissionPolicy, PolicyContext
from lcd.lifelong.results import GenerationResult
from lcd.lifelong.store import RUN_FORMAT, RunStore, run_identity
from lcd.lifelong.training import detected_entries, detections_since, generic_priors, kb_counts
from lcd.metrics import Scores
from lcd.priors import PriorFilter, filter_config, generic_bank
from lcd.priors.defects import BankDefects
from lcd.seeding import child_rng

__all__ = ["RUN_FORMAT", "GenerationResult", "LifelongRun"]


class LifelongRun:
    """The paper's loop over one dataset, with a pluggable admission policy.

    Args:
        run_dir: the run directory (created, or resumed when it holds this run).
        dataset: reference, validation and test rounds plus the live rounds to learn from.
        cfg: the lifelong config (its preset picks the detector and filter configs).
        seed: decides everything random (training, filter, synthesis).
        cache_dir: generation-1 detector cache (None: train every time).
        evaluate_test: also score the test round every generation (for experiments;
            an environment must not use it for rewards).
        progress: progress bars.
    """

    def __init__(
        self,
        run_dir: str | os.PathLike[str],
        dataset: Dataset,
        cfg: LifelongConfig,
        seed: int,
        cache_dir: str | os.PathLike[str] | None = None,
        evaluate_test: bool = True,
        progress: bool = False,
    ) -> None:
        self.store = RunStore(run_dir)
        self.root = self.store.root
        self.dataset, self.cfg, self.seed = dataset, cfg, seed
        self.cache_dir, self.evaluate_test, self.progress = cache_dir, evaluate_test, progress
        self.det_cfg = detector_config(cfg.preset)
        if cfg.retrain_iterations is not None:
            self.det_cfg = replace(self.det_cfg, retrain_iterations=cfg.retrain_iterations)
        self.filter_cfg = filter_config(cfg.preset)
        if cfg.filter_epochs is not None:
            self.filter_cfg = replace(self.filter_cfg, epochs=cfg.filter_epochs)
        self.synth = GENERIC_SYNTH
        self.store.claim(run_identity(dataset, cfg, seed, config_hash(self.det_cfg)))
        self.kb = KnowledgeBase(self.store.kb_dir, create=True)
        self.scorer = RoundScorer(dataset, cfg.align, cfg.threshold)
        self._references = np.stack([f.rgb for f in dataset.reference.frames])
        defects = BankDefects(share=cfg.bank_defects) if cfg.bank_defects > 0 else None
        self.bank = generic_bank(cfg.bank_per_category, seed, size=cfg.bank_size, defects=defects)
        self.results: list[GenerationResult] = []
        self.model: CSCDNet
        self._model_generation: int | None = None  # the generation ``self.model`` is
        self.filter: PriorFilter | None = None
        self.gen1_cached: bool | None = (
            None  # whether generation 1 came from the cache (None: not trained now)
        )
        try:
            self._resume()
        except BaseException:  # e.g. a diverged training: release the knowledge base's write lock
            self.kb.close()
            raise

    # -- run identity, resume -------------------------------------------------------------
    def checkpoint_path(self, g: int) -> Path:
        """Where detector ``g`` of this run is saved."""
        return self.store.checkpoint_path(g)

    def _resume(self) -> None:
        latest = self.kb.latest
        if latest is None:
            self._generation1()
            return
        self.results = [r for r in self.store.read_metrics() if r.generation <= latest]
        path = self.checkpoint_path(latest)
        if path.exists():
            self.model, _, _ = load_checkpoint(path, expected_config=self.det_cfg)
        else:  # the crash came between the commit and the checkpoint: recompute from the knowledge base
            self.model = self._train(latest)
            save_checkpoint(path, self.model, self.det_cfg, {"generation": latest})
        self._model_generation = latest
        self.filter = self._load_or_fit_filter(latest)
        if not self.results or self.results[-1].generation < latest:
            info = self.kb.generations()[-1]
            self._finish(latest, info.note.get("round"), info.policy, info.note)

    # -- generations ----------------------------------------------------------------------
    @property
    def generation(self) -> int:
        """The latest committed generation (1 after generation 1)."""
        return int(self.kb.latest or 0)

    @property
    def rounds_done(self) -> list[str]:
        """The drives learnt from so far, in order."""
        return [g.note["round"] for g in self.kb.generations() if g.note.get("round")]

    @cached_property
    def gen1_sha256(self) -> str:
        """The generation-1 detector's identity: ``state_digest`` of its weights, as the lifelong protocol's
        records have it (``lcd.experiments.protocol``, ``gen1_sha256``). Computed once per run, when first
        asked: from the model in memory while it is generation 1, else from checkpoint 1."""
        return state_digest(_generation1_model(self).state_dict())

    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the detector's input frames."""
        return self.det_cfg.height, self.det_cfg.width

    def _generation1(self) -> None:
        entries: list[Any] = [
            ReferenceEntry.from_frame(f, self.dataset.reference.name) for f in self.dataset.reference.frames
        ]
        entries += [PriorEntry.from_prior(p) for p in self.bank]
        model = self._train(1)  # before the commit: a diverged training commits nothing
        fault_point("run.trained")
        self.kb.commit(1, entries, policy="init", note={"round": None})
        self.model, self._model_generation = model, 1
        save_checkpoint(self.checkpoint_path(1), self.model, self.det_cfg, {"generation": 1})
        fault_point("run.checkpoint_saved")
        self._finish(1, None, "init", {})

    def _train(self, g: int) -> CSCDNet:
        """Detector ``g`` from the knowledge base at ``g`` (and detector ``g - 1``)."""
        if g == 1:
            model, self.gen1_cached = generic_detector(self._references, self.bank, self.det_cfg, self.seed, self.synth,
                                        self.cache_dir, self.progress or None)  # fmt: skip
            return model
        if self._model_generation == g - 1:  # in memory: equal to its checkpoint, 0.2 s less than reading it
            previous = self.model
        else:
            previous, _, _ = load_checkpoint(self.checkpoint_path(g - 1), expected_config=self.det_cfg)
        return retrain_detector(
            self.kb, g, self.cfg, self.det_cfg, self.synth, self.seed, previous, self.progress
        )

    def aligned(self, round_name: str) -> AlignedRound:
        """A dataset round aligned to the reference frames (computed once)."""
        return self.scorer.aligned(round_name)

    def observe(self, round_name: str) -> Observation:
        """The current detector's candidates on drive ``round_name``."""
        scorer = None if self.filter is None else self.filter.score
        return observe(self.model, self.aligned(round_name), self.cfg, scorer, self.scorer.ref_maps)

    def truth(self, obs: Observation) -> list[CandidateTruth]:
        """Ground-truth overlap of an observation's candidates (analysis and oracles only)."""
        return truth(obs, self.aligned(obs.round_name))

    def kb_counts(self, generation: int | None = None) -> dict[str, int]:
        """Entries by kind up to ``generation`` (default: all): see :func:`lcd.lifelong.training.kb_counts`."""
        return kb_counts(self.kb, self.cfg, generation)

    def context(self, round_name: str) -> PolicyContext:
        """What a policy knows besides the drive's candidates: the generation, counts, last score, bank scores."""
        _, scores = generic_priors(self.kb, self.generation)
        counts = self.results[-1].kb_counts if self.results else self.kb_counts()
        last = self.results[-1].validation.f_score if self.results else 0.0
        return PolicyContext(self.generation + 1, round_name, counts, last, scores)

    def step(self, round_name: str, policy: AdmissionPolicy) -> GenerationResult:
        """Observe drive ``round_name``, let ``policy`` admit, and run the next generation."""
        obs = self.observe(round_name)
        return self.apply(obs, policy(obs, self.context(round_name)))

    def run(self, policy: AdmissionPolicy, rounds: list[str] | None = None) -> list[GenerationResult]:
        """Learn from ``rounds`` (default: the retrain round, then the extra rounds), skipping those done."""
        rounds = (
            rounds
            if rounds is not None
            else [self.dataset.retrain.name, *(r.name for r in self.dataset.extra)]
        )
        done = self.rounds_done
        if rounds[: len(done)] != done:
            raise ValueError(
                f"{self.root} learnt from {done}, which does not start the requested rounds {rounds}"
            )
        for name in rounds[len(done) :]:
            self.step(name, policy)
        return self.results

    def apply(self, obs: Observation, admission: Admission) -> GenerationResult:
        """Commit ``admission`` of ``obs`` as the next generation, retrain, evaluate."""
        if admission.admit.shape != (len(obs),):
            raise ValueError(f"admission has {admission.admit.shape[0]} bits for {len(obs)} candidates")
        g = self.generation + 1
        fault_point("run.admitted")
        detected = admission_entries(obs, admission, self.dataset.rounds()[obs.round_name], self.cfg.rejected)
        previous_filter = self.filter
        priors = self._filter_bank(g, detected) if admission.filter_generic else []
        real = None
        if admission.admit.any() and self.aligned(obs.round_name).labelled:
            t = self.truth(obs)
            real = float(np.mean([t[j].is_real for j in np.flatnonzero(admission.admit)]))
        note = {
            "round": obs.round_name,
            "candidates": len(obs),
            "dropped": obs.dropped,
            "admitted_real": real,
        }
        try:
            with self.kb.stage(g, [*detected, *priors], policy=admission.policy, note=note) as staged:
                model = self._train(g)  # from the staged generation: a diverged training commits nothing
                fault_point("run.trained")
                staged.commit()
        except BaseException:
            self.filter = previous_filter  # the generation did not happen
            raise
        self.model, self._model_generation = model, g
        self.scorer.forget(obs.round_name)
        save_checkpoint(self.checkpoint_path(g), self.model, self.det_cfg, {"generation": g})
        fault_point("run.checkpoint_saved")
        return self._finish(g, obs.round_name, admission.policy, note)

    # -- the object prior filter -------------------------------------------------------------
    def _filter_bank(self, g: int, detected: list[DetectedEntry]) -> list[PriorEntry]:
        """Fit the filter on the detections so far (and these), then the bank's verdict (none without a filter)."""
        since = detections_since(self.cfg, g)
        positives = [e.to_prior() for e in self.kb.entries(kind="detected", source="detected", since=since)
                     if isinstance(e, DetectedEntry)]  # fmt: skip
        positives += [e.to_prior() for e in detected]
        self.filter = self._fit_filter(g, positives)
        priors = (
            [] if self.filter is None else bank_verdict(self.filter, self.bank, self.cfg.filter_threshold)
        )
        fault_point("run.filter_fitted")
        return priors

    def _fit_filter(self, g: int, positives: list[Any]) -> PriorFilter | None:
        if len(positives) < self.cfg.filter_min_positives:
            return self.filter  # too few detections to learn from: keep the previous filter (if any)
        flt = PriorFilter(self.filter_cfg)
        flt.fit(positives, backgrounds=list(self._references), rng=child_rng(self.seed, "filter", g))
        flt.save(self.store.filter_dir(g))
        return flt

    def _load_or_fit_filter(self, latest: int) -> PriorFilter | None:
        for g in range(latest, 1, -1):
            if PriorFilter.is_saved(self.store.filter_dir(g)):
                return PriorFilter.load(self.store.filter_dir(g))
            gen = next(x for x in self.kb.generations() if x.generation == g)
            if gen.counts.get("prior", 0):  # it filtered, but the crash lost the saved filter: refit
                positives = [e.to_prior() for e in detected_entries(self.kb, g, self.cfg)]
                return self._fit_filter(g, positives)
        return None

    # -- evaluation and metrics ----------------------------------------------------------------
    def evaluate(self, round_name: str) -> Scores:
        """The current detector on drive ``round_name``."""
        return self.scorer.evaluate(self.model, round_name)

    def evaluate_validation(self) -> Scores:
        """The current detector on every validation drive, pooled over their pixels."""
        return self.scorer.validations(self.model)[0]

    def _finish(self, g: int, round_name: str | None, policy: str, note: dict[str, Any]) -> GenerationResult:
        """Evaluate detector ``g`` and append its metrics line (everything from the knowledge base and ``note``)."""
        kept, _ = generic_priors(self.kb, g)
        now, before = self.kb_counts(g), (self.kb_counts(g - 1) if g > 1 else {})
        added = {k: now[k] - before.get(k, 0) for k in ("prior", "detected")}
        validation, validation_each = self.scorer.validations(self.model)
        seen = self.dataset.test_seen
        result = GenerationResult(
            generation=g,
            round_name=round_name,
            policy=policy,
            validation=validation,
            test=self.evaluate(self.dataset.test.name) if self.evaluate_test else None,
            candidates=int(note.get("candidates", 0)),
            admitted=added["detected"] if g > 1 else 0,
            admitted_real=note.get("admitted_real"),
            dropped=int(note.get("dropped", 0)),
            filtered=g > 1 and added["prior"] > 0,
            generic_kept=len(kept),
            kb_counts=now,
            test_seen=self.evaluate(seen.name) if self.evaluate_test and seen is not None else None,
            validation_each=validation_each,
        )
        self.results.append(result)
        self.store.write_metrics(self.results)
        return result

    def close(self) -> None:
        self.scorer.close()
        self.kb.close()

    def __enter__(self) -> LifelongRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _generation1_model(run: LifelongRun) -> CSCDNet:
    """``run``'s detector 1: the model in memory while the run is at generation 1, else checkpoint 1."""
    if run.generation == 1:
        return run.model
    model, _, _ = load_checkpoint(run.checkpoint_path(1), expected_config=run.det_cfg)
    return model
