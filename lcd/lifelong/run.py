"""A lifelong run: generation 1, then one generation per drive, persistent and resumable.

Run directory::

    RUN/run.json            what the run is (dataset, seed, configs); checked on resume
    RUN/kb/                 the knowledge base (lcd.kb): generation g = what detector g trained on
    RUN/checkpoints/gen_NNN.pt   detector of generation NNN
    RUN/filters/gen_NNN/    object prior filter fitted at generation NNN (when the policy filtered)
    RUN/metrics.jsonl       one line per generation

Order inside a generation: observe the drive, ask the policy, fit the filter
(if asked), commit detections and the bank's verdict as one knowledge-base
generation, retraining the decoder from the knowledge base alone inside that
commit (so a diverged training, FloatingPointError, commits nothing), save the
checkpoint, evaluate, append the metrics line. ``lcd.faults`` points mark
these steps for crash tests. A run killed anywhere resumes
from its last committed generation; what a crash lost is recomputed from the
knowledge base with the same seeds, so the results equal an uninterrupted run.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from lcd.atomic import write_text_atomic
from lcd.candidates import CandidateTruth, to_prior
from lcd.data.pairs import PairBatch
from lcd.data.types import Dataset
from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import config_hash, detector_config
from lcd.detect.cscd import CSCDNet
from lcd.detect.ref_cache import RefFeatureCache
from lcd.detect.train import predict, retrain_decoder
from lcd.evaluate import AlignedRound, align_round, score_probabilities
from lcd.faults import fault_point
from lcd.generic import GENERIC_SYNTH, generic_detector
from lcd.kb import DetectedEntry, KnowledgeBase, PriorEntry, ReferenceEntry, RejectedEntry
from lcd.lifelong.config import LifelongConfig
from lcd.lifelong.observe import Observation, observe, truth
from lcd.lifelong.policy import Admission, AdmissionPolicy, PolicyContext
from lcd.lifelong.training import (
    balanced_set,
    detected_entries,
    detections_since,
    generic_priors,
    retraining_set,
)
from lcd.metrics import Scores
from lcd.priors import PriorFilter, filter_config, generic_bank
from lcd.priors.defects import BankDefects
from lcd.seeding import child_rng, child_seed

RUN_FORMAT = "lcd-lifelong-run"


@dataclass(frozen=True)
class GenerationResult:
    """What one generation did and how well its detector scores (fractions in [0, 1])."""

    generation: int
    round_name: str | None  # the drive it learnt from (None for generation 1)
    policy: str
    validation: Scores
    test: Scores | None
    candidates: int
    admitted: int
    admitted_real: float | None  # fraction of admitted candidates that overlap real change (analysis only)
    dropped: int  # components cut by max_candidates_per_frame
    filtered: bool
    generic_kept: int
    kb_counts: dict[str, int]
    test_seen: Scores | None = None  # the held-out placement of the learnt group (when the dataset has one)
    validation_each: tuple[Scores, ...] | None = None  # each validation drive alone (when there are several)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready; ``test_seen`` and ``validation_each`` only when scored, and no score's AP when
        None (so records of datasets without a seen-group test or extra validation drives read as before)."""
        d = asdict(self)
        for key in ("validation", "test", "test_seen"):
            value = getattr(self, key)
            d[key] = None if value is None else _scores_json(value)
        if d["test_seen"] is None:
            del d["test_seen"]
        if self.validation_each is None:
            del d["validation_each"]
        else:
            d["validation_each"] = [_scores_json(s) for s in self.validation_each]
        return d


def _scores_json(s: Scores) -> dict[str, Any]:
    d = asdict(s)
    if d["average_precision"] is None:
        del d["average_precision"]
    return d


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
        self.root = Path(run_dir)
        self.dataset, self.cfg, self.seed = dataset, cfg, seed
        self.cache_dir, self.evaluate_test, self.progress = cache_dir, evaluate_test, progress
        self.det_cfg = detector_config(cfg.preset)
        if cfg.retrain_iterations is not None:
            self.det_cfg = replace(self.det_cfg, retrain_iterations=cfg.retrain_iterations)
        self.filter_cfg = filter_config(cfg.preset)
        if cfg.filter_epochs is not None:
            self.filter_cfg = replace(self.filter_cfg, epochs=cfg.filter_epochs)
        self.synth = GENERIC_SYNTH
        (self.root / "checkpoints").mkdir(parents=True, exist_ok=True)
        self._check_run_file()
        self.kb = KnowledgeBase(self.root / "kb", create=True)
        self._aligned: dict[str, AlignedRound] = {}
        self._references = np.stack([f.rgb for f in dataset.reference.frames])
        defects = BankDefects(share=cfg.bank_defects) if cfg.bank_defects > 0 else None
        self.bank = generic_bank(cfg.bank_per_category, seed, size=cfg.bank_size, defects=defects)
        self.results: list[GenerationResult] = []
        self.model: CSCDNet
        self._model_generation: int | None = None  # the generation ``self.model`` is
        self._ref_maps = RefFeatureCache()  # reference-branch maps of the reference frames, reused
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
    def _identity(self) -> dict[str, Any]:
        return {
            "format": RUN_FORMAT,
            "dataset": self.dataset.name,
            "workspace": self.dataset.workspace,
            "seed": self.seed,
            "lifelong": self.cfg.to_dict(),
            "detector": config_hash(self.det_cfg),
            **(
                {"validation": [r.name for r in self.dataset.validations]}
                if self.dataset.validation_extra
                else {}
            ),
        }

    def _check_run_file(self) -> None:
        path = self.root / "run.json"
        ident = self._identity()
        if path.exists():
            try:
                stored = json.loads(path.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(f"{path}: not valid JSON ({exc}); is this a run directory?") from None
            if not isinstance(stored, dict):
                raise ValueError(f"{path}: a run file holds a JSON object, got {type(stored).__name__}")
            if stored != ident:
                diff = sorted(k for k in ident if stored.get(k) != ident[k])
                raise ValueError(f"{self.root} holds another run (differs in {diff}); use a new directory")
        else:
            write_text_atomic(path, json.dumps(ident, indent=1))

    def checkpoint_path(self, g: int) -> Path:
        """Where detector ``g`` of this run is saved."""
        return self.root / "checkpoints" / f"gen_{g:03d}.pt"

    def _filter_dir(self, g: int) -> Path:
        return self.root / "filters" / f"gen_{g:03d}"

    def _resume(self) -> None:
        latest = self.kb.latest
        if latest is None:
            self._generation1()
            return
        self.results = [r for r in self._read_metrics() if r.generation <= latest]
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

    def _read_metrics(self) -> list[GenerationResult]:
        path = self.root / "metrics.jsonl"
        if not path.exists():
            return []
        out = []
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if line.strip():
                try:
                    d = json.loads(line)
                    d["validation"] = Scores(**d["validation"])
                    d["test"] = None if d["test"] is None else Scores(**d["test"])
                    if d.get("test_seen") is not None:
                        d["test_seen"] = Scores(**d["test_seen"])
                    if d.get("validation_each") is not None:
                        d["validation_each"] = tuple(Scores(**v) for v in d["validation_each"])
                    out.append(GenerationResult(**d))
                except (json.JSONDecodeError, KeyError, TypeError) as exc:
                    raise ValueError(f"{path} line {number}: not a generation's metrics ({exc!r})") from None
        return out

    def _write_metrics(self) -> None:
        path = self.root / "metrics.jsonl"
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w") as fh:
            for r in self.results:
                fh.write(json.dumps(r.to_json()) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        fault_point("run.metrics_temp")
        os.replace(tmp, path)
        fault_point("run.metrics_written")

    # -- generations ----------------------------------------------------------------------
    @property
    def generation(self) -> int:
        """The latest committed generation (1 after generation 1)."""
        return int(self.kb.latest or 0)

    @property
    def rounds_done(self) -> list[str]:
        """The drives learnt from so far, in order."""
        return [g.note["round"] for g in self.kb.generations() if g.note.get("round")]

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
        salt: tuple[int | str, ...] = () if self.cfg.retrain_seed == 0 else ("salt", self.cfg.retrain_seed)
        index = None
        if self.cfg.sampling == "balanced":
            c = self.det_cfg
            pairs, index = balanced_set(self.kb, g, self.cfg, self.synth, child_seed(self.seed, "retrain-set", g, *salt),
                                        c.retrain_iterations, c.batch_size)  # fmt: skip
        else:
            pairs = retraining_set(
                self.kb, g, self.cfg, self.synth, child_rng(self.seed, "retrain-set", g, *salt)
            )
        return retrain_decoder(previous, self.det_cfg, pairs, child_seed(self.seed, "retrain", g, *salt),
                               progress=self.progress, index=index)  # fmt: skip

    def aligned(self, round_name: str) -> AlignedRound:
        """A dataset round aligned to the reference frames (computed once)."""
        if round_name not in self._aligned:
            rounds = self.dataset.rounds()
            if round_name not in rounds:
                raise ValueError(
                    f"dataset {self.dataset.name} has no round {round_name!r}; rounds: {', '.join(rounds)}"
                )
            self._aligned[round_name] = align_round(
                self.dataset.reference, rounds[round_name], self.cfg.align
            )
        return self._aligned[round_name]

    def observe(self, round_name: str) -> Observation:
        """The current detector's candidates on drive ``round_name``."""
        scorer = None if self.filter is None else self.filter.score
        return observe(self.model, self.aligned(round_name), self.cfg, scorer, self._ref_maps)

    def truth(self, obs: Observation) -> list[CandidateTruth]:
        """Ground-truth overlap of an observation's candidates (analysis and oracles only)."""
        return truth(obs, self.aligned(obs.round_name))

    def kb_counts(self, generation: int | None = None) -> dict[str, int]:
        """Entries by kind up to ``generation`` (default: all): reference, prior, detected (admitted), and
        rejected when the run keeps rejected candidates."""
        counts = {k: self.kb.count(generation, k) for k in ("reference", "prior")}
        counts["detected"] = self.kb.count(generation, "detected", source="detected")
        if self.cfg.rejected == "negative":
            counts["rejected"] = self.kb.count(generation, "detected", source="rejected")
        return counts

    def context(self, round_name: str) -> PolicyContext:
        _, scores = generic_priors(self.kb, self.generation)
        counts = self.kb_counts()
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
        detected = self._detected_entries(obs, admission)
        priors: list[PriorEntry] = []
        previous_filter = self.filter
        if admission.filter_generic:
            since = detections_since(self.cfg, g)
            positives = [e.to_prior() for e in self.kb.entries(kind="detected", source="detected", since=since)
                         if isinstance(e, DetectedEntry)]  # fmt: skip
            positives += [e.to_prior() for e in detected]
            self.filter = self._fit_filter(g, positives)
            if self.filter is not None:
                scores = self.filter.score(self.bank)
                thr = self.cfg.filter_threshold
                priors = [PriorEntry.from_prior(replace(p, filter_score=float(sc)), kept=bool(sc >= thr))
                          for p, sc in zip(self.bank, scores)]  # fmt: skip
            fault_point("run.filter_fitted")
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
        trained: list[CSCDNet] = []

        def train() -> None:  # inside the commit: a diverged training (FloatingPointError) commits nothing
            trained.append(self._train(g))
            fault_point("run.trained")

        try:
            self.kb.commit(g, [*detected, *priors], policy=admission.policy, note=note, before_commit=train)
        except BaseException:
            self.filter = previous_filter  # the generation did not happen
            raise
        self.model, self._model_generation = trained[0], g
        held = {self.dataset.test.name, *(r.name for r in self.dataset.validations)}
        if self.dataset.test_seen is not None:
            held.add(self.dataset.test_seen.name)
        if obs.round_name not in held:
            self._aligned.pop(obs.round_name, None)  # learnt from: its frames live on in the knowledge base
        save_checkpoint(self.checkpoint_path(g), self.model, self.det_cfg, {"generation": g})
        fault_point("run.checkpoint_saved")
        return self._finish(g, obs.round_name, admission.policy, note)

    def _detected_entries(self, obs: Observation, admission: Admission) -> list[DetectedEntry]:
        """The admitted candidates as entries, then (``rejected="negative"``) the rejected ones."""
        out = []
        live_round = self.dataset.rounds()[obs.round_name]
        labels: dict[int, np.ndarray] = {}
        for j in np.flatnonzero(admission.admit):
            c = obs.candidates[j]
            i = int(obs.frame_of[j])
            labels.setdefault(i, np.zeros(obs.valid.shape[1:], bool))
            labels[i] |= c.full_mask()
        chosen = list(np.flatnonzero(admission.admit))
        if self.cfg.rejected == "negative":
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

    # -- the object prior filter -------------------------------------------------------------
    def _fit_filter(self, g: int, positives: list[Any]) -> PriorFilter | None:
        if len(positives) < self.cfg.filter_min_positives:
            return self.filter  # too few detections to learn from: keep the previous filter (if any)
        flt = PriorFilter(self.filter_cfg)
        flt.fit(positives, backgrounds=list(self._references), rng=child_rng(self.seed, "filter", g))
        flt.save(self._filter_dir(g))
        return flt

    def _load_or_fit_filter(self, latest: int) -> PriorFilter | None:
        for g in range(latest, 1, -1):
            if PriorFilter.is_saved(self._filter_dir(g)):
                return PriorFilter.load(self._filter_dir(g))
            gen = next(x for x in self.kb.generations() if x.generation == g)
            if gen.counts.get("prior", 0):  # it filtered, but the crash lost the saved filter: refit
                positives = [e.to_prior() for e in detected_entries(self.kb, g, self.cfg)]
                return self._fit_filter(g, positives)
        return None

    # -- evaluation and metrics ----------------------------------------------------------------
    def evaluate(self, round_name: str) -> Scores:
        a = self.aligned(round_name)
        prob = predict(self.model, a.pairs.ref, a.pairs.live, ref_cache=self._ref_maps)
        return score_probabilities(prob, a, self.cfg.threshold)

    def evaluate_validation(self) -> Scores:
        """The current detector on every validation drive, pooled over their pixels."""
        return self._evaluate_validations()[0]

    def _evaluate_validations(self) -> tuple[Scores, tuple[Scores, ...] | None]:
        """The validation drives pooled over their pixels, and (when there are several) each alone."""
        rounds = self.dataset.validations
        if len(rounds) == 1:
            return self.evaluate(rounds[0].name), None
        aligned = [self.aligned(r.name) for r in rounds]
        probs = [predict(self.model, a.pairs.ref, a.pairs.live, ref_cache=self._ref_maps) for a in aligned]
        pooled = AlignedRound(
            "+".join(a.name for a in aligned),
            PairBatch.concat([a.pairs for a in aligned]),
            tuple(x for a in aligned for x in a.alignments),
            all(a.labelled for a in aligned),
        )
        each = tuple(score_probabilities(p, a, self.cfg.threshold) for p, a in zip(probs, aligned))
        return score_probabilities(np.concatenate(probs), pooled, self.cfg.threshold), each

    def _score_seen(self) -> Scores | None:
        seen = self.dataset.test_seen
        return self.evaluate(seen.name) if self.evaluate_test and seen is not None else None

    def _finish(self, g: int, round_name: str | None, policy: str, note: dict[str, Any]) -> GenerationResult:
        """Evaluate detector ``g`` and append its metrics line (everything from the knowledge base and ``note``)."""
        kept, _ = generic_priors(self.kb, g)
        now, before = self.kb_counts(g), (self.kb_counts(g - 1) if g > 1 else {})
        added = {k: now[k] - before.get(k, 0) for k in ("prior", "detected")}
        validation, validation_each = self._evaluate_validations()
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
            test_seen=self._score_seen(),
            validation_each=validation_each,
        )
        self.results.append(result)
        self._write_metrics()
        return result

    def close(self) -> None:
        self._ref_maps.clear()
        self.kb.close()

    def __enter__(self) -> LifelongRun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
