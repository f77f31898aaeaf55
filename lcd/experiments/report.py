"""Result rows of the paper's experiments and their tables (Table 1 and a table of all methods).

A row is one (dataset, seed, method, generation) with its test-round scores
in points; the tables aggregate rows as mean ± std over seeds.
"""

from __future__ import annotations

import csv
import json
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from lcd.lifelong.policy import current_name

FIELDS = (
    "dataset",  # e.g. "LR-1"
    "workspace",  # workspace kind
    "test_group",  # object group of the test round
    "seed",  # decides the room and the training
    "preset",  # tiny / quick / paper
    "method",  # supervised, generic, paper, paper-no-filter (lcd.experiments.paper.METHODS)
    "generation",  # detector generation (1 generic, 2.. paper's policy; empty for supervised)
    "round",  # the drive the generation learnt from (lifelong methods)
    "precision",  # points, pooled over the valid pixels of the test round
    "recall",  # points
    "f_score",  # points
    "candidates",  # candidates detected on the drive (lifelong methods)
    "admitted",  # of which admitted to the knowledge base
    "admitted_real",  # fraction of admitted candidates overlapping real change (analysis only)
    "filtered",  # whether the generic bank was filtered this generation
    "generic_kept",  # generic priors left after the filter
    "gen1_cached",  # the generation-1 detector came from the cache in the computing invocation
    "resumed",  # read from a finished run of an earlier invocation, not computed in this one
    "seconds",  # wall time of computing this row (when it was computed; resumed rows keep it)
)

METHOD_LABELS = {  # column order of the tables and figures
    "supervised": "supervised",
    "generic": "generic",
    "paper-no-filter": "paper-no-filter",
    "paper": "paper",
}


def _method(row: dict[str, Any]) -> str:
    """The row's method, under its current name (rows written before the rename say ``proposed``)."""
    return current_name(row["method"])


def final_rows(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (dataset, seed, method) the row of the latest generation (supervised and generic have one)."""
    best: dict[tuple[str, int, str], dict[str, Any]] = {}
    for r in rows:
        key = (r["dataset"], r["seed"], _method(r))
        if key not in best or (r["generation"] or 0) > (best[key]["generation"] or 0):
            best[key] = r
    return list(best.values())


def f_by(rows: Iterable[dict[str, Any]]) -> dict[str, dict[str, dict[int, float]]]:
    """{method: {dataset: {seed: F}}} of the final rows."""
    out: dict[str, dict[str, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in final_rows(rows):
        out[_method(r)][r["dataset"]][r["seed"]] = float(r["f_score"])
    return out


def mean_std(values: Sequence[float]) -> tuple[float, float | None]:
    """(mean, sample std or None for one value)."""
    if not values:
        raise ValueError("mean_std of no values")
    return statistics.mean(values), (statistics.stdev(values) if len(values) > 1 else None)


def fmt(values: Sequence[float], sign: bool = False) -> str:
    """``"12.3 ± 1.2"`` (``"12.3"`` for one value, ``"—"`` for none); ``sign`` prints ``+``."""
    if not values:
        return "—"
    m, s = mean_std(values)
    text = f"{m:+.1f}" if sign else f"{m:.1f}"
    return text if s is None else f"{text} ± {s:.1f}"


def dataset_order(rows: Iterable[dict[str, Any]]) -> list[str]:
    from lcd.experiments.datasets import ALL_DATASETS

    names = {r["dataset"] for r in rows}
    return [d for d in ALL_DATASETS if d in names] + sorted(names - set(ALL_DATASETS))


def seed_means(per_ds: dict[str, dict[int, float]], datasets: list[str]) -> list[float]:
    """Per seed, the mean over ``datasets`` (only seeds present in every dataset)."""
    seeds = set.intersection(*(set(per_ds.get(d, {})) for d in datasets)) if datasets else set()
    return [statistics.mean(per_ds[d][s] for d in datasets) for s in sorted(seeds)]


def table1(rows: Sequence[dict[str, Any]]) -> str:
    """The paper's Table 1: F without / with the object filter and the difference, per dataset.

    Cells are mean ± std over seeds of the final generation's pooled test F
    (points); the difference is taken per seed. The average row averages
    over datasets per seed, then gives mean ± std over seeds.
    """
    f = f_by(rows)
    without, with_ = f.get("paper-no-filter", {}), f.get("paper", {})
    datasets = [d for d in dataset_order(rows) if d in without or d in with_]
    if not datasets:
        return "Table 1 needs the methods paper and paper-no-filter.\n"
    seeds = sorted({r["seed"] for r in rows})
    gens = sorted({r["generation"] for r in rows if _method(r) in ("paper", "paper-no-filter")})
    lines = [
        f"F-score (points) on the test round, mean ± std over {len(seeds)} seed(s) "
        f"({', '.join(map(str, seeds))}), generation {gens[-1] if gens else '?'}.",
        "",
        "| dataset | without filter | with filter | difference |",
        "|---|---|---|---|",
    ]
    diffs: dict[str, dict[int, float]] = {}
    for d in datasets:
        wo, wi = without.get(d, {}), with_.get(d, {})
        diffs[d] = {s: wi[s] - wo[s] for s in wo if s in wi}
        lines.append(
            f"| {d} | {fmt(list(wo.values()))} | {fmt(list(wi.values()))} | "
            f"{fmt(list(diffs[d].values()), sign=True)} |"
        )
    complete = [d for d in datasets if d in without and d in with_]
    lines.append(
        f"| **average** | {fmt(seed_means(without, complete))} | {fmt(seed_means(with_, complete))} | "
        f"{fmt(seed_means(diffs, complete), sign=True)} |"
    )
    wins = sum(1 for d in complete if diffs[d] and statistics.mean(diffs[d].values()) > 0)
    lines += ["", f"The filter helps (mean difference > 0) on {wins} of {len(complete)} datasets."]
    return "\n".join(lines) + "\n"


def methods_table(rows: Sequence[dict[str, Any]]) -> str:
    """F (points, mean ± std over seeds) of every method per dataset, final generations."""
    f = f_by(rows)
    methods = [m for m in METHOD_LABELS if m in f]
    datasets = dataset_order(rows)
    lines = [
        "| dataset | " + " | ".join(METHOD_LABELS[m] for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    for d in datasets:
        lines.append(f"| {d} | " + " | ".join(fmt(list(f[m].get(d, {}).values())) for m in methods) + " |")
    lines.append("| **average** | " + " | ".join(fmt(seed_means(f[m], datasets)) for m in methods) + " |")
    return "\n".join(lines) + "\n"


def generations_table(rows: Sequence[dict[str, Any]], method: str = "paper") -> str:
    """F (points, mean ± std over seeds) of ``method`` per dataset and generation (generic = 1)."""
    method = current_name(method)
    by: dict[str, dict[int, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        if _method(r) in (method, "generic"):
            by[r["dataset"]][int(r["generation"])][r["seed"]] = float(r["f_score"])
    gens = sorted({g for d in by.values() for g in d})
    lines = [
        f"| dataset ({METHOD_LABELS.get(method, method)}) | " + " | ".join(f"gen {g}" for g in gens) + " |",
        "|---|" + "---|" * len(gens),
    ]
    for d in dataset_order(rows):
        if d in by:
            lines.append(f"| {d} | " + " | ".join(fmt(list(by[d].get(g, {}).values())) for g in gens) + " |")
    return "\n".join(lines) + "\n"


def write_rows(rows: Sequence[dict[str, Any]], out: Path, meta: dict[str, Any]) -> tuple[Path, Path]:
    """``results.json`` (meta and rows) and ``results.csv`` (rows, FIELDS order) under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    js, cs = out / "results.json", out / "results.csv"
    js.write_text(json.dumps({"meta": meta, "rows": list(rows)}, indent=1))
    with open(cs, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(FIELDS), extrasaction="ignore")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in FIELDS})
    return js, cs
