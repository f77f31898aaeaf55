"""The paper's experiments: supervised, generic and the paper's policy (with and without the filter).

For every seed, workspace and test group ``g`` (dataset ``XX-g``) in the
selection, the workspace ``Workspace(kind, seed)`` is driven and each method
scored by the pooled pixel F-score on the test round ``group{g}``:

- ``supervised``: trained with the ground truth of round ``group{3-g}`` (lcd.experiments.supervised);
- ``generic``: the generation-1 detector (``lcd.detect.generic.generic_detector``, cached per (workspace, seed));
- ``paper``: a ``LifelongRun`` with ``paper_policy`` (admit every detection, filter the bank);
- ``paper-no-filter``: the same with ``paper_policy_without_filter``.

(``paper`` and ``paper-no-filter`` were called ``proposed`` and
``proposed_no_filter``; the old names are read as the new ones, and a run
directory written under an old name is read and resumed where it is.)

The lifelong methods learn from ``generations`` drives: the retrain round
``group{3-g}`` (the paper: one generation), then ``generations - 1`` extra
drives. Everything persists under ``OUT/runs/<dataset>/seed<k>/<method>/``
(LifelongRun run directories, or a ``result.json`` plus checkpoint), so a
second invocation reads finished work instead of recomputing it.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from lcd.detect.config import detector_config
from lcd.experiments.datasets import dataset_name
from lcd.experiments.jobs import Gen1, Job, figure_columns, generic_row, lifelong_rows, supervised_row
from lcd.experiments.plots import Figure4Column, figure3, figure4, pick_columns
from lcd.experiments.report import generations_table, methods_table, table1, write_rows
from lcd.experiments.supervised import SupervisedConfig
from lcd.lifelong import LifelongConfig, current_name, lifelong_config
from lcd.priors import generic_bank
from lcd.sim.simulator import Workspace

METHODS = ("supervised", "generic", "paper", "paper-no-filter")  # the last two: lcd.lifelong.FIXED_POLICIES
COMPUTE_ORDER = ("generic", "supervised", "paper", "paper-no-filter")  # generic pays generation 1
EXTRA_GROUPS = ("retrain", "mixed", "alternate")


def parse_methods(spec: str | Sequence[str]) -> list[str]:
    """``"all"``, ``"generic,paper"`` or a list -> methods in ``METHODS`` order (old names read as new)."""
    names = list(METHODS) if spec == "all" else (spec.split(",") if isinstance(spec, str) else list(spec))
    names = [current_name(n.strip()) for n in names if n.strip()]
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


def _extra_groups(spec: str, test_group: int) -> str:
    return str(3 - test_group) if spec == "retrain" else spec


# -- the experiment ---------------------------------------------------------------------------------
def _check_run_args(preset: str, datasets: Sequence[tuple[str, int]], generations: int, extra_groups: str,
                    figure_frames: int, lifelong: LifelongConfig | None) -> LifelongConfig:  # fmt: skip
    """``run_paper``'s arguments checked (each bad one named); the lifelong config to run."""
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
    return cfg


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
    cfg = _check_run_args(preset, datasets, generations, extra_groups, figure_frames, lifelong)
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
        gen1 = Gen1(refs, bank, det, seed, cache, progress)
        for g, ds in tqdm(dsets.items(), desc=f"{kind} seed {seed}", disable=not progress, leave=False):
            root = out / "runs" / ds.name / f"seed{seed}"
            job = Job(ds, seed, preset, cfg, det, bank, gen1, root, cache, progress)
            rounds = [ds.retrain.name, *(r.name for r in ds.extra)]
            todo = [m for m in COMPUTE_ORDER if m in methods]
            for m in tqdm(todo, desc=dataset_name(kind, g), disable=not progress, leave=False):
                if m == "generic":
                    rows.append(generic_row(job))
                elif m == "supervised":
                    rows.append(supervised_row(job, sup))
                else:
                    rows += lifelong_rows(job, m, rounds)
            if figure_frames and seed == seeds[0]:
                columns[ds.name] = figure_columns(job, methods, generations + 1, figure_frames)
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
        for m in ("paper", "paper-no-filter"):
            if m in meta["methods"]:
                text += "\n" + generations_table(rows, m)
    files["methods.md"].write_text(text)
    files["figure3.png"] = figure3(rows, out / "figure3.png")
    picked = pick_columns(columns, figure_frames) if figure_frames else []
    if picked:
        files["figure4.png"] = figure4(picked, out / "figure4.png")
    return PaperOutputs(rows, t1, files)
