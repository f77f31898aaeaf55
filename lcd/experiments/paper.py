"""The paper's experiments: supervised, generic and proposed (with and without the filter).

For every seed, workspace and test group ``g`` (dataset ``XX-g``) in the
selection, the workspace ``Workspace(kind, seed)`` is driven and each method
scored by the pooled pixel F-score on the test round ``group{g}``:

- ``supervised``: trained with the ground truth of round ``group{3-g}`` (lcd.experiments.supervised);
- ``generic``: the generation-1 detector (``lcd.generic.generic_detector``, cached per (workspace, seed));
- ``proposed``: a ``LifelongRun`` with ``paper_policy`` (admit every detection, filter the bank);
- ``proposed_no_filter``: the same with ``paper_policy_without_filter``.

The lifelong methods learn from ``generations`` drives: the retrain round
``group{3-g}`` (the paper: one generation), then ``generations - 1`` extra
drives. Everything persists under ``OUT/runs/<dataset>/seed<k>/<method>/``
(LifelongRun run directories, or a ``result.json`` plus checkpoint), so a
second invocation reads finished work instead of recomputing it.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from lcd.data.types import Dataset
from lcd.detect.checkpoint import load_checkpoint, save_checkpoint
from lcd.detect.config import DetectorConfig, config_hash, detector_config
from lcd.detect.cscd import CSCDNet
from lcd.detect.train import predict
from lcd.evaluate import AlignedRound, align_round, score_probabilities
from lcd.experiments.datasets import dataset_name
from lcd.experiments.plots import Figure4Column, figure3, figure4, pick_columns
from lcd.experiments.report import generations_table, methods_table, table1, write_rows
from lcd.experiments.supervised import SupervisedConfig, labelled_pairs, train_supervised
from lcd.generic import GENERIC_SYNTH, generic_detector
from lcd.lifelong import (
    AdmissionPolicy,
    GenerationResult,
    LifelongConfig,
    LifelongRun,
    lifelong_config,
    paper_policy,
    paper_policy_without_filter,
)
from lcd.metrics import Scores
from lcd.priors import generic_bank
from lcd.priors.types import ObjectPrior
from lcd.sim.simulator import Workspace

METHODS = ("supervised", "generic", "proposed", "proposed_no_filter")
COMPUTE_ORDER = ("generic", "supervised", "proposed", "proposed_no_filter")  # generic pays generation 1
POLICIES: dict[str, AdmissionPolicy] = {
    "proposed": paper_policy,
    "proposed_no_filter": paper_policy_without_filter,
}
EXTRA_GROUPS = ("retrain", "mixed", "alternate")
RESULT_FORMAT = "lcd-paper-result"
TIMING_FILE = "paper_timing.json"  # inside a LifelongRun directory: seconds per generation


def parse_methods(spec: str | Sequence[str]) -> list[str]:
    """``"all"``, ``"generic,proposed"`` or a list -> methods in ``METHODS`` order."""
    names = list(METHODS) if spec == "all" else (spec.split(",") if isinstance(spec, str) else list(spec))
    names = [n.strip() for n in names if n.strip()]
    bad = [n for n in names if n not in METHODS]
    if bad or not names:
        raise ValueError(f"unknown method(s) {bad or names!r}; valid: {', '.join(METHODS)} or 'all'")
    return [m for m in METHODS if m in names]


def parse_seeds(spec: str | Sequence[int]) -> list[int]:
    """``"0,1,2"`` or a list -> distinct non-negative seeds, in the order given."""
    parts = spec.split(",") if isinstance(spec, str) else list(spec)
    seeds = []
    for p in parts:
        try:
            s = int(str(p).strip())
        except ValueError:
            raise ValueError(f"seeds must be comma-separated integers, got {spec!r}") from None
        if s < 0:
            raise ValueError(f"seeds must be >= 0, got {s}")
        if s in seeds:
            raise ValueError(f"seed {s} given twice in {spec!r}")
        seeds.append(s)
    if not seeds:
        raise ValueError("at least one seed is needed")
    return seeds


@dataclass(frozen=True)
class PaperOutputs:
    """What :func:`run_paper` measured and wrote."""

    rows: list[dict[str, Any]]  # one per (dataset, seed, method, generation): report.FIELDS
    table1: str  # the Table 1 markdown
    files: dict[str, Path]  # name -> written file


# -- persistence ----------------------------------------------------------------------------------
def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def _stored_result(
    folder: Path, identity: dict[str, Any], compute: Callable[[Path], dict[str, Any]]
) -> tuple[dict[str, Any], bool]:
    """(``compute(folder)``, False) stored as ``folder/result.json``, or (the stored one, True)."""
    path = folder / "result.json"
    identity = json.loads(json.dumps(identity))  # tuples as JSON lists, as stored
    if path.exists():
        stored = json.loads(path.read_text())
        if stored.get("identity") != identity:
            diff = sorted(k for k in identity if stored.get("identity", {}).get(k) != identity[k])
            raise ValueError(f"{folder} holds another result (differs in {diff}); use a new --out")
        return stored["result"], True
    folder.mkdir(parents=True, exist_ok=True)
    result = compute(folder)
    _write_json(path, {"identity": identity, "result": result})
    return result, False


def _scores_points(s: Scores) -> dict[str, float]:
    return {"precision": round(100 * s.precision, 2), "recall": round(100 * s.recall, 2),
            "f_score": round(100 * s.f_score, 2)}  # fmt: skip


# -- one (workspace, seed) and one dataset ------------------------------------------------------
class _Gen1:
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
class _Job:
    """One dataset and seed: everything the methods share."""

    ds: Dataset
    seed: int
    preset: str
    cfg: LifelongConfig
    det: DetectorConfig
    bank: list[ObjectPrior]
    gen1: _Gen1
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


def _generic(job: _Job) -> dict[str, Any]:
    def compute(_: Path) -> dict[str, Any]:
        model, cached, seconds = job.gen1.get()
        t0 = time.perf_counter()
        scores = job.score(model)
        return {**_scores_points(scores), "gen1_cached": cached,
                "seconds": round(seconds + time.perf_counter() - t0, 2)}  # fmt: skip

    result, resumed = _stored_result(job.root / "generic", job.identity("generic"), compute)
    return job.row("generic", 1, resumed, **result)


def _supervised(job: _Job, sup: SupervisedConfig) -> dict[str, Any]:
    def compute(folder: Path) -> dict[str, Any]:
        generic = job.gen1.get()[0] if sup.mode == "decoder" else None
        t0 = time.perf_counter()  # the generic detector's own cost belongs to the generic row
        labelled = labelled_pairs(align_round(job.ds.reference, job.ds.retrain, job.cfg.align))
        model = train_supervised(labelled, job.references, job.bank, job.det, GENERIC_SYNTH, job.seed,
                                 sup, generic, job.progress)  # fmt: skip
        save_checkpoint(folder / "detector.pt", model, job.det, {"labelled_round": job.ds.retrain.name})
        scores = job.score(model)
        return {**_scores_points(scores), "round": job.ds.retrain.name, "labelled_pairs": len(labelled),
                "seconds": round(time.perf_counter() - t0, 2)}  # fmt: skip

    ident = job.identity("supervised", supervised=sup.to_dict(), labelled_round=job.ds.retrain.name)
    result, resumed = _stored_result(job.root / "supervised", ident, compute)
    result = {k: v for k, v in result.items() if k != "labelled_pairs"}
    return job.row("supervised", None, resumed, **result)


def _lifelong_rows(job: _Job, method: str, rounds: list[str]) -> list[dict[str, Any]]:
    """Rows of generations 2 .. len(rounds) + 1 of ``method``'s LifelongRun (resumed where done)."""
    root = job.root / method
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
            _write_json(timing_path, timing)
        results: list[GenerationResult] = run.results[1 : len(rounds) + 1]
    return [
        job.row(
            method,
            r.generation,
            r.generation not in fresh,
            round=r.round_name,
            **_scores_points(r.test),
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


def _figure_columns(job: _Job, methods: list[str], final: int, n: int) -> list[Figure4Column]:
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
            path = job.root / m / "checkpoints" / f"gen_{final:03d}.pt"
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


def _extra_groups(spec: str, test_group: int) -> str:
    return str(3 - test_group) if spec == "retrain" else spec


# -- the experiment ---------------------------------------------------------------------------------
def run_paper(
    preset: str,
    datasets: Sequence[tuple[str, int]],
    seeds: Sequence[int],
    out_dir: str | os.PathLike[str],
    cache_dir: str | os.PathLike[str] | None = None,
    methods: Sequence[str] = METHODS,
    generations: int = 1,
    extra_groups: str = "retrain",
    lifelong: LifelongConfig | None = None,
    supervised: SupervisedConfig | None = None,
    figure_frames: int = 4,
    progress: bool = True,
) -> PaperOutputs:
    """Run (or resume) the paper's experiments and write results, Table 1 and Figures 3 and 4.

    Args:
        preset: "tiny", "quick" or "paper" (simulator, detector and lifelong configs).
        datasets: [(workspace kind, test group)] (``lcd.experiments.datasets.parse_datasets``).
        seeds: each decides the workspace room ``Workspace(kind, seed)`` and all training.
        out_dir: where ``runs/``, ``results.json``, ``results.csv``, ``table1.md``,
            ``methods.md``, ``figure3.png`` and ``figure4.png`` go.
        cache_dir: generation-1 detector cache (default ``OUT/gen1-cache``).
        methods: a subset of ``METHODS``.
        generations: adaptation generations of the lifelong methods (the paper: 1);
            generation ``k + 1`` learns from the k-th drive: the retrain round, then extra rounds.
        extra_groups: object groups of the extra drives: "retrain" (the retrain round's group,
            so the test group stays unseen), or ``Workspace.dataset``'s "mixed" / "alternate".
        lifelong: the lifelong config (default ``lifelong_config(preset)``); its preset must match.
        supervised: the supervised recipe (default ``SupervisedConfig(synthetic_pairs=cfg.synthetic_pairs)``).
        figure_frames: test frames in Figure 4 (0: no Figure 4), from the first seed.
        progress: progress bars.
    """
    methods = parse_methods(list(methods))
    seeds = parse_seeds(list(seeds))
    if not datasets:
        raise ValueError("no dataset selected")
    if generations < 1:
        raise ValueError(f"generations must be >= 1, got {generations}")
    if extra_groups not in EXTRA_GROUPS:
        raise ValueError(f"unknown extra_groups {extra_groups!r}; valid: {', '.join(EXTRA_GROUPS)}")
    if figure_frames < 0:
        raise ValueError(f"figure_frames must be >= 0, got {figure_frames}")
    cfg = lifelong if lifelong is not None else lifelong_config(preset)
    if cfg.preset != preset:
        raise ValueError(f"lifelong config preset {cfg.preset!r} differs from preset {preset!r}")
    sup = supervised if supervised is not None else SupervisedConfig(synthetic_pairs=cfg.synthetic_pairs)
    det = detector_config(preset)
    out = Path(out_dir)
    cache = Path(cache_dir) if cache_dir is not None else out / "gen1-cache"
    groups: dict[str, list[int]] = {}
    for kind, g in datasets:
        groups.setdefault(kind, []).append(g)

    rows: list[dict[str, Any]] = []
    columns: dict[str, list[Figure4Column]] = {}
    jobs = [(seed, kind) for seed in seeds for kind in groups]
    for seed, kind in tqdm(jobs, desc="workspaces x seeds", disable=not progress):
        bank = generic_bank(cfg.bank_per_category, seed, size=cfg.bank_size)
        with Workspace(kind, seed=seed, preset=preset) as ws:
            dsets = {g: ws.dataset(g, generations - 1, _extra_groups(extra_groups, g)) for g in groups[kind]}
        refs = np.stack([f.rgb for f in next(iter(dsets.values())).reference.frames])
        gen1 = _Gen1(refs, bank, det, seed, cache, progress)
        for g, ds in tqdm(dsets.items(), desc=f"{kind} seed {seed}", disable=not progress, leave=False):
            job = _Job(ds, seed, preset, cfg, det, bank, gen1, out / "runs" / ds.name / f"seed{seed}",
                       cache, progress)  # fmt: skip
            rounds = [ds.retrain.name, *(r.name for r in ds.extra)]
            todo = [m for m in COMPUTE_ORDER if m in methods]
            for m in tqdm(todo, desc=dataset_name(kind, g), disable=not progress, leave=False):
                if m == "generic":
                    rows.append(_generic(job))
                elif m == "supervised":
                    rows.append(_supervised(job, sup))
                else:
                    rows += _lifelong_rows(job, m, rounds)
            if figure_frames and seed == seeds[0]:
                columns[ds.name] = _figure_columns(job, methods, generations + 1, figure_frames)
    return _write_outputs(rows, out, columns, figure_frames, {
        "preset": preset, "seeds": seeds, "datasets": [dataset_name(k, g) for k, g in datasets],
        "methods": methods, "generations": generations, "extra_groups": extra_groups,
        "lifelong": cfg.to_dict(), "supervised": sup.to_dict(), "cache_dir": str(cache)})  # fmt: skip


def _write_outputs(
    rows: list[dict[str, Any]],
    out: Path,
    columns: dict[str, list[Figure4Column]],
    figure_frames: int,
    meta: dict[str, Any],
) -> PaperOutputs:
    js, cs = write_rows(rows, out, meta)
    t1 = table1(rows)
    files = {
        "results.json": js,
        "results.csv": cs,
        "table1.md": out / "table1.md",
        "methods.md": out / "methods.md",
    }
    files["table1.md"].write_text(t1)
    text = methods_table(rows)
    if meta["generations"] > 1:
        for m in ("proposed", "proposed_no_filter"):
            if m in meta["methods"]:
                text += "\n" + generations_table(rows, m)
    files["methods.md"].write_text(text)
    files["figure3.png"] = figure3(rows, out / "figure3.png")
    picked = pick_columns(columns, figure_frames) if figure_frames else []
    if picked:
        files["figure4.png"] = figure4(picked, out / "figure4.png")
    return PaperOutputs(rows, t1, files)
