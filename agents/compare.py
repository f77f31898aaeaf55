"""Compare admission agents on LCD episodes: agents x datasets x seeds -> test F-score table.

Agents are baseline names (``agents.baselines``) or saved models (a path,
``agents.learned.load_agent``); a saved model is refused on the episode
seeds it trained on. Every (agent, dataset, seed) episode is persisted as JSON under
``OUT/episodes/<agent>/<dataset>/seed<k>.json`` as soon as it ends, so an
interrupted comparison resumes where it stopped and a second invocation only
reads. Each record carries its provenance (env settings, threads, the learned
model's file hashes); a record whose provenance differs from the current run's
is refused, naming what changed. Episodes of one (dataset, seed) share one env (the drives are
simulated once); every agent starts from the same generation-1 detector.
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from agents.backends import Backend, run_backend, warm_generation1
from lcd.atomic import write_text_atomic


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a comparison."""

    agent: str
    dataset: str  # e.g. "LR-1"
    seed: int

    def path(self, out: Path) -> Path:
        safe = self.agent.replace(":", "_").replace("/", "_")
        return out / "episodes" / safe / self.dataset / f"seed{self.seed}.json"


def provenance(spec: EpisodeSpec, env_kwargs: dict[str, Any], threads: int) -> dict[str, Any]:
    """What an episode record's numbers depend on beyond (agent, dataset, seed).

    The env settings (the cache folder aside: caches are keyed by content),
    the torch threads per episode, and for a learned agent the SHA-256 of the
    model file and sidecar that episode's seed uses. A record read back on
    resume must match it, so a retrained model or other settings never reuse
    stale episodes.
    """
    from agents.learned import model_for_seed, read_sidecar
    from lcd.kb.blobs import sha256_file

    prov: dict[str, Any] = {
        "env": {k: v for k, v in sorted(env_kwargs.items()) if k != "cache_dir"},
        "threads": threads,
    }
    if Path(spec.agent).exists():
        _, model_file = read_sidecar(model_for_seed(spec.agent, spec.seed))
        side = model_file.parent / "model.json"
        prov["model"] = {"model_file": sha256_file(model_file), "model.json": sha256_file(side)}
    return json.loads(json.dumps(prov))  # JSON-native, as a record read back holds it


def _check_provenance(path: Path, rec: dict[str, Any], want: dict[str, Any]) -> bool:
    """True when ``rec`` carries ``want``; False when it carries none (an older record); ValueError else."""
    got = rec.get("provenance")
    if got is None:
        return False
    if got != want:
        keys = sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k))
        diff = "; ".join(f"{k}: recorded {got.get(k)!r}, now {want.get(k)!r}" for k in keys)
        raise ValueError(
            f"{path}: this episode was recorded under other settings ({diff}); "
            f"delete it to rerun, or write the comparison to another --out"
        )
    return True


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(data, indent=1))


def run_specs(
    specs: Sequence[EpisodeSpec],
    out: Path,
    env_kwargs: dict[str, Any],
    progress: bool = True,
    backend: Backend | None = None,
) -> list[dict[str, Any]]:
    """Run (or read back) every episode in ``specs`` on ``backend`` (default in-process); their JSON records.

    Each record is written as soon as its episode ends, so an interrupted call
    resumes where it stopped; a learned agent is refused on its own training
    seeds before any work starts.
    """
    from agents.learned import model_for_seed

    backend = backend or Backend()
    for spec in specs:  # refuse a learned agent on its own training seeds before any work
        if Path(spec.agent).exists():
            model_for_seed(spec.agent, spec.seed)
    records: dict[EpisodeSpec, dict[str, Any]] = {}
    provs = {spec: provenance(spec, env_kwargs, backend.threads) for spec in specs}
    todo, unproven = [], []
    for spec in specs:
        path = spec.path(out)
        if path.exists():
            try:
                rec = json.loads(path.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(
                    f"{path}: not a readable episode record ({exc}); delete it to rerun"
                ) from None
            if not _check_provenance(path, rec, provs[spec]):
                unproven.append(path)
            records[spec] = rec
        else:
            todo.append(spec)
    if unproven:
        warnings.warn(
            f"{len(unproven)} episode records under {out} carry no provenance (written by an older lcd, "
            f"e.g. {unproven[0]}): read as they are, not checked against the current settings",
            stacklevel=2,
        )
    plain = [(s.agent, s.dataset, s.seed) for s in todo]
    if plain and backend.name != "inprocess" and backend.workers > 1 and env_kwargs.get("cache_dir"):
        warm_generation1(plain, env_kwargs, progress)  # rooms trained one at a time, here
    bar = tqdm(total=len(todo), desc=f"episodes ({backend.name})", disable=not progress)
    for (agent, dataset, seed), rec in run_backend(plain, env_kwargs, backend):
        spec = EpisodeSpec(agent, dataset, seed)
        rec = {**rec, "provenance": provs[spec]}
        _write_json(spec.path(out), rec)
        records[spec] = rec
        bar.set_postfix_str(f"{agent} {dataset} seed {seed}")
        bar.update()
    bar.close()
    return [records[s] for s in specs]


def paired_sign_flip_p(diff: np.ndarray, n_draws: int = 20000, seed: int = 0) -> float:
    """Two-sided p-value of a paired sign-flip permutation test on the mean of ``diff``.

    Exact (all 2^n sign patterns) for n <= 16, Monte Carlo with ``n_draws`` otherwise.
    """
    d = np.asarray(diff, np.float64)
    n = len(d)
    if n == 0 or np.allclose(d, 0.0):
        return 1.0
    observed = abs(d.mean())
    if n <= 16:
        signs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1) * 2 - 1
    else:
        signs = np.random.default_rng(seed).choice([-1, 1], size=(n_draws, n))
    means = np.abs((signs * d).mean(axis=1))
    return float(np.mean(means >= observed - 1e-12))


def _sample_std(values: Sequence[float]) -> float:
    """Sample standard deviation (n - 1), as ``lcd paper``'s tables; 0 for one value, NaN for none."""
    if not values:
        return math.nan
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def summarise(records: Sequence[dict[str, Any]], reference: str = "paper") -> dict[str, Any]:
    """Per (agent, dataset): test F mean and sample std over seeds; per agent: overall mean and the paired test."""
    agents = list(dict.fromkeys(r["agent"] for r in records))
    datasets = list(dict.fromkeys(r["dataset"] for r in records))
    f = {(r["agent"], r["dataset"], r["seed"]): r["test"]["f_score"] for r in records}
    cells: dict[str, dict[str, tuple[float, float, int]]] = {}
    overall: dict[str, dict[str, float]] = {}
    for a in agents:
        cells[a] = {}
        for d in datasets:
            vals = [v for (aa, dd, _), v in f.items() if aa == a and dd == d]
            if vals:
                cells[a][d] = (float(np.mean(vals)), _sample_std(vals), len(vals))
        per_seed = {}
        for (aa, _, s), v in f.items():
            if aa == a:
                per_seed.setdefault(s, []).append(v)
        seed_means = [float(np.mean(v)) for v in per_seed.values()]
        row: dict[str, float] = {"mean": float(np.mean([c[0] for c in cells[a].values()])),
                                 "std_over_seeds": _sample_std(seed_means)}  # fmt: skip
        if a != reference and reference in agents:
            keys = [(d, s) for (aa, d, s) in f if aa == a and (reference, d, s) in f]
            diff = np.array([f[(a, d, s)] - f[(reference, d, s)] for d, s in keys])
            row.update(diff_vs_reference=float(diff.mean()) if len(diff) else math.nan,
                       wins=int((diff > 0).sum()), pairs=len(diff), p_value=paired_sign_flip_p(diff))  # fmt: skip
        overall[a] = row
    return {
        "agents": agents,
        "datasets": datasets,
        "cells": cells,
        "overall": overall,
        "reference": reference,
    }


def table_markdown(summary: dict[str, Any]) -> str:
    """Test F-score (points) mean ± sample std over seeds, per dataset and agent, plus the average row.

    The average row's ± is over the seeds' means across the datasets.
    """
    agents, datasets, cells = summary["agents"], summary["datasets"], summary["cells"]
    lines = ["| dataset | " + " | ".join(agents) + " |", "|---|" + "---|" * len(agents)]
    for d in datasets:
        row = [f"{cells[a][d][0]:.1f} ± {cells[a][d][1]:.1f}" if d in cells[a] else "-" for a in agents]
        lines.append(f"| {d} | " + " | ".join(row) + " |")
    overall = summary["overall"]
    lines.append(
        "| **average** | "
        + " | ".join(f"**{overall[a]['mean']:.1f} ± {overall[a]['std_over_seeds']:.1f}**" for a in agents)
        + " |"
    )
    ref = summary["reference"]
    tests = [(a, summary["overall"][a]) for a in agents if "p_value" in summary["overall"][a]]
    if tests:
        lines += ["", f"Paired against `{ref}` over (dataset, seed) pairs (sign-flip permutation test):", "",
                  "| agent | mean difference | wins | p |", "|---|---|---|---|"]  # fmt: skip
        for a, o in tests:
            lines.append(
                f"| {a} | {o['diff_vs_reference']:+.2f} | {o['wins']}/{o['pairs']} | {o['p_value']:.3f} |"
            )
    return "\n".join(lines)


def write_outputs(records: Sequence[dict[str, Any]], summary: dict[str, Any], out: Path) -> dict[str, Path]:
    """episodes.json, episodes.csv, summary.json, table.md, the bar plot and the F-over-generations plot."""
    out.mkdir(parents=True, exist_ok=True)
    files = {"episodes_json": out / "episodes.json", "episodes_csv": out / "episodes.csv",
             "summary": out / "summary.json", "table": out / "table.md", "bars": out / "bars.png",
             "generations": out / "generations.png"}  # fmt: skip
    _write_json(files["episodes_json"], list(records))
    with open(files["episodes_csv"], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["agent", "dataset", "seed", "initial_val_f", "final_val_f", "return", "test_precision",
                    "test_recall", "test_f", "admitted", "admitted_real_mean"])  # fmt: skip
        for r in records:
            reals = [s["admitted_real"] for s in r["steps"] if s["admitted_real"] is not None]
            w.writerow([r["agent"], r["dataset"], r["seed"], r["initial"]["f_score"], r["steps"][-1]["f_score"],
                        r["return"], r["test"]["precision"], r["test"]["recall"], r["test"]["f_score"],
                        sum(s["admitted"] for s in r["steps"]), np.mean(reals) if reals else ""])  # fmt: skip
    _write_json(files["summary"], summary)
    files["table"].write_text(table_markdown(summary) + "\n")
    bar_plot(summary, files["bars"])
    generations_plot(records, files["generations"])
    return files


def generations_plot(records: Sequence[dict[str, Any]], path: Path) -> Path:
    """Validation F (mean ± std over the episodes) after each generation, one line per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict[str, list[list[float]]] = {}
    for r in records:
        curves.setdefault(r["agent"], []).append(
            [r["initial"]["f_score"]] + [s["f_score"] for s in r["steps"]]
        )
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=120)
    for i, (agent, runs) in enumerate(curves.items()):
        n = min(len(c) for c in runs)  # episodes of one comparison have one length
        f = np.array([c[:n] for c in runs])
        gens = np.arange(1, n + 1) + 0.04 * (i - (len(curves) - 1) / 2)  # side by side, bars apart
        ax.errorbar(gens, f.mean(0), yerr=f.std(0), marker="o", capsize=3, label=f"{agent} ({len(runs)})")
    ax.set_xlabel("generation (1: before any drive is learnt from)")
    ax.set_ylabel("validation F-score (points)")
    ax.set_xticks(np.arange(1, max(len(c) for runs in curves.values() for c in runs) + 1))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def bar_plot(summary: dict[str, Any], path: Path) -> Path:
    """Bars of test F (mean ± std over seeds) per dataset, one colour per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents, datasets, cells = summary["agents"], [*summary["datasets"], "average"], summary["cells"]
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(datasets) * max(1, len(agents)) / 3), 3.6), dpi=120)
    width = 0.8 / len(agents)
    for i, a in enumerate(agents):
        means = [cells[a][d][0] if d in cells[a] else 0 for d in summary["datasets"]] + [
            summary["overall"][a]["mean"]
        ]
        stds = [cells[a][d][1] if d in cells[a] else 0 for d in summary["datasets"]] + [
            summary["overall"][a]["std_over_seeds"]
        ]
        ax.bar(
            np.arange(len(datasets)) + i * width - 0.4 + width / 2,
            means,
            width,
            yerr=stds,
            label=a,
            capsize=2,
        )
    ax.set_xticks(np.arange(len(datasets)), datasets)
    ax.set_ylabel("test F-score (points)")
    ax.legend(fontsize=7, ncol=min(len(agents), 6))
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
