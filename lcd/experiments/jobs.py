"""The work of one method on one dataset and seed, persisted so that a second invocation reads it.

- ``generic_row``, ``supervised_row``: a ``result.json`` (scores, seconds and an
  identity: preset, detector config hash, lifelong config, synthesis, seed,
  recipe) in ``OUT/runs/<dataset>/seed<k>/<method>/``; a folder holding another
  configuration is refused.
- ``lifelong_rows``: a ``LifelongRun`` run directory there (resumed, extended
  with more generations, or read), plus ``paper_timing.json``; a directory
  under the method's old name (``proposed``, ``proposed_no_filter``) is used
  when only that one exists (:func:`method_dir`).
- ``Gen1``: the generation-1 detector of one (workspace, seed), trained into
  the shared cache once, when first needed.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from lcd.align import AlignedRound, align_round
from lcd.data.types import Dataset
from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import DetectorConfig, config_hash
from lcd.detect.cscd import CSCDNet
from lcd.detect.generic import GENERIC_SYNTH, generic_detector
from lcd.detect.train import predict
from lcd.evaluate import score_probabilities
from lcd.experiments.harness import RecordStore, write_record
from lcd.experiments.plots import Figure4Column
from lcd.experiments.supervised import SupervisedConfig, labelled_pairs, train_supervised
from lcd.lifelong import (
    AdmissionPolicy,
    GenerationResult,
    LifelongConfig,
    LifelongRun,
)
from lcd.lifelong.policy import FIXED_POLICIES, RENAMED
from lcd.metrics import Scores
from lcd.priors.types import ObjectPrior

POLICIES: dict[str, AdmissionPolicy] = {m: FIXED_POLICIES[m] for m in ("paper", "paper-no-filter")}
RESULT_FORMAT = "lcd-paper-result"
TIMING_FILE = "paper_timing.json"  # inside a LifelongRun directory: seconds per generation


# -- persistence ----------------------------------------------------------------------------------
def stored_result(
    folder: Path, identity: dict[str, Any], compute: Callable[[Path], dict[str, Any]]
) -> tuple[dict[str, Any], bool]:
    """(``compute(folder)``, False) stored as ``folder/result.json``, or (the stored one, True).

    A stored result of another identity is refused naming the keys that differ
    (:class:`lcd.experiments.harness.RecordStore`).
    """
    store: RecordStore[Path] = RecordStore(lambda f: f / "result.json", lambda _: identity, noun="result",
                                           hint="the folder holds another result: use a new --out")  # fmt: skip
    stored = store.read(folder)
    if stored is not None:
        return stored["result"], True
    folder.mkdir(parents=True, exist_ok=True)
    result = compute(folder)
    store.write(folder, {"identity": json.loads(json.dumps(identity)), "result": result})
    return result, False


def scores_points(s: Scores) -> dict[str, float]:
    return {"precision": round(100 * s.precision, 2), "recall": round(100 * s.recall, 2),
            "f_score": round(100 * s.f_score, 2)}  # fmt: skip


def method_dir(root: Path, method: str) -> Path:
    """``root/<method>``, or the folder under the method's old name when only that one exists."""
    for old in (o for o, new in RENAMED.items() if new == method):
        if (root / old).is_dir() and not (root / method).exists():
            return root / old
    return root / method


# -- one (workspace, seed) and one dataset ------------------------------------------------------
class Gen1:
    """The generation-1 detector of one (workspace, seed), trained or loaded once, when first needed."""

    def __init__(self, references: np.ndarray, bank: list[ObjectPrior], det: DetectorConfig, seed: int,
                 cache_dir: Path, progress: bool) -> None:  # fmt: skip
        self.args = (references, bank, det, seed, GENERIC_SYNTH, cache_dir, progress)
        self.seconds = 0.0
        self._model: tuple[CSCDNet, bool] | None = None

    def get(self) -> tuple[CSCDNet, bool, float]:
        """(model, came from the cache, seconds it cost the first time in this process)."""
        if self._model is None:
            t0 = time.perf_counter()
            self._model = generic_detector(*self.args)
            self.seconds = time.perf_counter() - t0
            return (*self._model, self.seconds)
        return (*self._model, 0.0)


@dataclass
class Job:
    """One dataset and seed: everything the methods share."""

    ds: Dataset
    seed: int
    preset: str
    cfg: LifelongConfig
    det: DetectorConfig
    bank: list[ObjectPrior]
    gen1: Gen1
    root: Path  # OUT/runs/<dataset>/seed<k>
    cache_dir: Path
    progress: bool

    @cached_property
    def test(self) -> AlignedRound:
        return align_round(self.ds.reference, self.ds.test, self.cfg.align)

    @cached_property
    def references(self) -> np.ndarray:
        return np.stack([f.rgb for f in self.ds.reference.frames])

    def identity(self, method: str, **extra: Any) -> dict[str, Any]:
        return {"format": RESULT_FORMAT, "method": method, "dataset": self.ds.name, "seed": self.seed,
                "preset": self.preset, "detector": config_hash(self.det), "lifelong": self.cfg.to_dict(),
                "synth": asdict(GENERIC_SYNTH), **extra}  # fmt: skip

    def row(self, method: str, generation: int | None, resumed: bool, **fields: Any) -> dict[str, Any]:
        kind = self.ds.workspace
        return {"dataset": self.ds.name, "workspace": kind, "test_group": int(self.ds.name.rsplit("-", 1)[1]),
                "seed": self.seed, "preset": self.preset, "method": method, "generation": generation,
                "round": None, "candidates": None, "admitted": None, "admitted_real": None, "filtered": None,
                "generic_kept": None, "gen1_cached": None, "resumed": resumed, **fields}  # fmt: skip

    def score(self, model: CSCDNet) -> Scores:
        a = self.test
        return score_probabilities(predict(model, a.pairs.ref, a.pairs.live), a, self.cfg.threshold)


def generic_row(job: Job) -> dict[str, Any]:
    def compute(_: Path) -> dict[str, Any]:
        model, cached, seconds = job.gen1.get()
        t0 = time.perf_counter()
        scores = job.score(model)
        return {**scores_points(scores), "gen1_cached": cached,
                "seconds": round(seconds + time.perf_counter() - t0, 2)}  # fmt: skip

    result, resumed = stored_result(job.root / "generic", job.identity("generic"), compute)
    return job.row("generic", 1, resumed, **result)


def supervised_row(job: Job, sup: SupervisedConfig) -> dict[str, Any]:
    def compute(folder: Path) -> dict[str, Any]:
        generic = job.gen1.get()[0] if sup.mode == "decoder" else None
        t0 = time.perf_counter()  # the generic detector's own cost belongs to the generic row
        labelled = labelled_pairs(align_round(job.ds.reference, job.ds.retrain, job.cfg.align))
        model = train_supervised(labelled, job.references, job.bank, job.det, GENERIC_SYNTH, job.seed,
                                 sup, generic, job.progress)  # fmt: skip
        save_checkpoint(folder / "detector.pt", model, job.det, {"labelled_round": job.ds.retrain.name})
        scores = job.score(model)
        return {**scores_points(scores), "round": job.ds.retrain.name, "labelled_pairs": len(labelled),
                "seconds": round(time.perf_counter() - t0, 2)}  # fmt: skip

    ident = job.identity("supervised", supervised=sup.to_dict(), labelled_round=job.ds.retrain.name)
    result, resumed = stored_result(job.root / "supervised", ident, compute)
    result = {k: v for k, v in result.items() if k != "labelled_pairs"}
    return job.row("supervised", None, resumed, **result)


def lifelong_rows(job: Job, method: str, rounds: list[str]) -> list[dict[str, Any]]:
    """Rows of generations 2 .. len(rounds) + 1 of ``method``'s LifelongRun (resumed where done)."""
    root = method_dir(job.root, method)
    if not (root / "run.json").exists():
        job.gen1.get()  # train generation 1 into the shared cache once per (workspace, seed)
    timing_path = root / TIMING_FILE
    with LifelongRun(root, job.ds, job.cfg, job.seed, job.cache_dir, evaluate_test=True,
                     progress=job.progress) as run:  # fmt: skip
        timing = json.loads(timing_path.read_text()) if timing_path.exists() else {"seconds": {}}
        done = run.rounds_done
        if done[: len(rounds)] != rounds[: len(done)]:
            raise ValueError(f"{root} learnt from {done}, which does not start the requested rounds {rounds}")
        fresh: set[int] = set()
        for k in range(len(done) + 1, len(rounds) + 1):
            t0 = time.perf_counter()
            run.run(POLICIES[method], rounds[:k])
            timing["seconds"][str(k + 1)] = round(time.perf_counter() - t0, 2)
            fresh.add(k + 1)
            write_record(timing_path, timing)
        results: list[GenerationResult] = run.results[1 : len(rounds) + 1]
    return [
        job.row(
            method,
            r.generation,
            r.generation not in fresh,
            round=r.round_name,
            **scores_points(r.test),
            candidates=r.candidates,
            admitted=r.admitted,
            admitted_real=r.admitted_real,
            filtered=r.filtered,
            generic_kept=r.generic_kept,
            seconds=timing["seconds"].get(str(r.generation)),
        )  # fmt: skip
        for r in results
        if r.test is not None
    ]


def figure_columns(job: Job, methods: list[str], final: int, n: int) -> list[Figure4Column]:
    """Up to ``n`` test frames with the most changed pixels, with every method's mask."""
    a = job.test
    area = (a.pairs.change & a.pairs.valid).reshape(len(a.pairs), -1).sum(1)
    frames = [int(i) for i in np.argsort(-area, kind="stable")[:n] if area[i] > 0]
    if not frames:
        return []
    models: dict[str, CSCDNet] = {}
    for m in methods:
        if m == "generic":
            models[m] = job.gen1.get()[0]
        elif m == "supervised":
            models[m] = load_checkpoint(job.root / m / "detector.pt", expected_config=job.det)[0]
        else:
            path = method_dir(job.root, m) / "checkpoints" / f"gen_{final:03d}.pt"
            models[m] = load_checkpoint(path, expected_config=job.det)[0]
    idx = np.array(frames)
    preds = {m: predict(model, a.pairs.ref[idx], a.pairs.live[idx]) > job.cfg.threshold
             for m, model in models.items()}  # fmt: skip
    return [
        Figure4Column(
            job.ds.name,
            job.seed,
            f,
            a.pairs.ref[f],
            a.pairs.live[f],
            a.pairs.change[f],
            a.pairs.valid[f],
            {m: p[k] for m, p in preds.items()},
        )  # fmt: skip
        for k, f in enumerate(frames)
    ]
