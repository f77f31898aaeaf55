"""The generic detector (generation 1 only) against the classical baseline on the simulated datasets.

For each seed and workspace: drive the reference round and both group rounds
(the workspace is ``Workspace(kind, seed)``), train the generic detector on
synthetic pairs of the reference frames and the embedded generic bank (or
load it from the cache), align each test round to the reference frames, and
score both methods by the pooled pixel F-score over the valid pixels.
"""

from __future__ import annotations

import csv
import json
import os
import statistics
import time
from collections import defaultdict
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from lcd.align import align_round
from lcd.detect.config import detector_config
from lcd.detect.generic import generic_detector
from lcd.detect.train import predict
from lcd.evaluate import classical_scores, detector_scores
from lcd.experiments.datasets import dataset_name
from lcd.lifelong.config import lifelong_config
from lcd.priors import generic_bank
from lcd.sim.simulator import Workspace


def run(
    preset: str,
    seeds: list[int],
    datasets: list[tuple[str, int]],
    cache_dir: str | os.PathLike[str] | None,
    out_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """One row per (dataset, seed): precision, recall, F (points) of both methods."""
    det_cfg = detector_config(preset)
    # the lifelong runs' generic bank, so both experiments share their generation-1 detectors
    life = lifelong_config(preset)
    rows: list[dict[str, Any]] = []
    kinds: dict[str, list[int]] = defaultdict(list)
    for kind, group in datasets:
        kinds[kind].append(group)
    jobs = [(seed, kind) for seed in seeds for kind in kinds]
    for seed, kind in tqdm(jobs, desc="workspaces", disable=not progress):
        t0 = time.perf_counter()
        bank = generic_bank(life.bank_per_category, seed, size=life.bank_size)
        with Workspace(kind, seed=seed, preset=preset) as ws:
            reference = ws.drive("reference")
            tests = {g: ws.drive(f"group{g}") for g in kinds[kind]}
        refs = np.stack([f.rgb for f in reference.frames])
        model, cached = generic_detector(refs, bank, det_cfg, seed, cache_dir=cache_dir, progress=progress)
        for g, test in tests.items():
            aligned = align_round(reference, test)
            classical = classical_scores(aligned)
            generic, _ = detector_scores(partial(predict, model), aligned)
            rows.append(
                {
                    "dataset": dataset_name(kind, g),
                    "seed": seed,
                    "preset": preset,
                    "frames": len(test),
                    "gen1_cached": cached,
                    "seconds": round(time.perf_counter() - t0, 1),
                    **{f"classical_{k}": round(100 * v, 2) for k, v in vars(classical).items()},
                    **{f"generic_{k}": round(100 * v, 2) for k, v in vars(generic).items()},
                }
            )
        if out_dir is not None:  # after every workspace: partial results survive an interruption
            write_results(rows, Path(out_dir))
    return rows


def write_results(rows: list[dict[str, Any]], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(rows, indent=1))
    with open(out / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "table.md").write_text(table(rows))


def _mean_std(values: list[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.1f}"
    return f"{statistics.mean(values):.1f} ± {statistics.stdev(values):.1f}"


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: per dataset, F of both methods (mean ± std over seeds) and the gap."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[r["dataset"]].append(r)
    n_seeds = len({r["seed"] for r in rows})
    lines = [
        f"| dataset | classical F | generic F | generic - classical | ({n_seeds} seed(s), pooled pixel F, points) |",
        "|---|---|---|---|---|",
    ]
    gaps_all, cl_all, ge_all = [], [], []
    for name, rs in by.items():
        cl = [r["classical_f_score"] for r in rs]
        ge = [r["generic_f_score"] for r in rs]
        gaps = [g - c for g, c in zip(ge, cl)]
        cl_all += cl
        ge_all += ge
        gaps_all += gaps
        lines.append(f"| {name} | {_mean_std(cl)} | {_mean_std(ge)} | {_mean_std(gaps)} | |")
    lines.append(
        f"| **mean** | {statistics.mean(cl_all):.1f} | {statistics.mean(ge_all):.1f} | "
        f"{statistics.mean(gaps_all):.1f} | |"
    )
    return "\n".join(lines) + "\n"


_ORDER = ("CS-1", "CS-2", "CR-1", "CR-2", "LR-1", "LR-2", "COR-1", "COR-2")


def merge_results(paths: list[Path]) -> list[dict[str, Any]]:
    """The rows of several ``results.json`` files, in dataset then seed order; a duplicate is an error."""
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    for path in paths:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a readable results.json ({exc})") from None
        if not isinstance(data, list):
            raise ValueError(f"{path}: expected a list of rows, got {type(data).__name__}")
        for r in data:
            key = (r["dataset"], int(r["seed"]))
            if key in rows:
                raise ValueError(f"{path}: {key[0]} seed {key[1]} is already in an earlier file")
            rows[key] = r
    rank = {name: i for i, name in enumerate(_ORDER)}
    return [rows[k] for k in sorted(rows, key=lambda k: (rank.get(k[0], len(rank)), k[0], k[1]))]


def main(argv: list[str] | None = None) -> int:
    """``python -m lcd.experiments.generic_vs_classical OUT IN.json [IN.json ...]``: merge, write, print."""
    import argparse

    ap = argparse.ArgumentParser(description="Merge `lcd generic` results.json files into one table.")
    ap.add_argument("out", help="folder for the merged results.json, results.csv and table.md")
    ap.add_argument("results", nargs="+", help="results.json files written by `lcd generic`")
    args = ap.parse_args(argv)
    rows = merge_results([Path(p) for p in args.results])
    if not rows:
        ap.error("the results files hold no rows")
    write_results(rows, Path(args.out))
    print(table(rows), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
