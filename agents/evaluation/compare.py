"""Compare admission agents on LCD episodes: agents x datasets x seeds -> test F-score table.

Agents are baseline names (``agents.baselines``) or saved models (a path,
:func:`agents.evaluation.load.load_agent`); a saved model is refused on the episode
seeds it trained on. Every (agent, dataset, seed) episode is persisted as JSON under
``OUT/episodes/<agent>/<dataset>/seed<k>.json`` as soon as it ends (the experiment
harness, :mod:`lcd.experiments.harness`), so an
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

from agents.evaluation.backends import Backend, Episodes, executor, warm_generation1
from agents.evaluation.load import check_learned
from agents.evaluation.stats import EXACT_MAX, cluster_of, compare_to_reference
from lcd.experiments.harness import RecordStore, write_record


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a comparison."""

    agent: str
    dataset: str  # e.g. "LR-1"
    seed: int

    @property
    def workspace(self) -> str | None:
        """The workspace kind of a simulated dataset (None for a folder dataset's name)."""
        from lcd.experiments.datasets import parse_datasets

        try:
            ((kind, _),) = parse_datasets([self.dataset])
        except ValueError:
            return None
        return kind

    def path(self, out: Path) -> Path:
        safe = self.agent.replace(":", "_").replace("/", "_")
        return out / "episodes" / safe / self.dataset / f"seed{self.seed}.json"


def provenance(spec: EpisodeSpec, env_kwargs: dict[str, Any], threads: int) -> dict[str, Any]:
    """What an episode record's numbers depend on beyond (agent, dataset, seed).

    The episode's env settings (the comparison's with the agent's own merged
    in, :func:`agents.baselines.episode_env_kwargs`; the cache folder aside:
    caches are keyed by content), the torch threads per episode, the machine
    (:func:`lcd.machine.machine`: another CPU or library release gives other bits), and for a learned agent the SHA-256 of the
    model file and sidecar that episode's seed uses. A record read back on
    resume must match it, so a retrained model or other settings never reuse
    stale episodes.
    """
    from agents.baselines import episode_env_kwargs
    from agents.common.sidecar import model_for_seed, read_sidecar
    from lcd.kb.blobs import sha256_file
    from lcd.machine import machine

    env_kwargs = episode_env_kwargs(spec.agent, env_kwargs)
    prov: dict[str, Any] = {
        "env": {k: v for k, v in sorted(env_kwargs.items()) if k != "cache_dir"},
        "threads": threads,
        "machine": machine(),
    }
    if Path(spec.agent).exists():
        _, model_file = read_sidecar(model_for_seed(spec.agent, spec.seed, workspace=spec.workspace))
        side = model_file.parent / "model.json"
        prov["model"] = {"model_file": sha256_file(model_file), "model.json": sha256_file(side)}
    return json.loads(json.dumps(prov))  # JSON-native, as a record read back holds it


def _room(dataset: str, seed: int) -> tuple[str, int] | None:
    """The cluster of a simulated dataset's episode; None for a folder dataset (its own name, no group)."""
    try:
        return cluster_of(dataset, seed)
    except ValueError:
        return None


def check_one_machine(out: Path, todo: Sequence[tuple[str, str, int]]) -> None:
    """``ValueError`` when an episode to run would join a cluster (room and seed) whose episodes under ``out``
    ran on another machine (``provenance["machine"]``; none in records older than the field): the report pairs
    a cluster's episodes on one machine (:func:`agents.evaluation.report.read_records` refuses two)."""
    from lcd.machine import machine

    here, rooms = machine(), {_room(d, s) for _, d, s in todo} - {None}
    for path in sorted((out / "episodes").glob("*/*/seed*.json")) if rooms else []:
        seed = path.stem.removeprefix("seed")
        room = _room(path.parent.name, int(seed)) if seed.isdigit() else None
        if room is not None and room in rooms:
            other = (json.loads(path.read_text()).get("provenance") or {}).get("machine")
            if other != here:
                what = "names no machine" if other is None else "ran on " + ", ".join(
                    f"{k} {other.get(k)!r}" for k in sorted(here) if other.get(k) != here[k])  # fmt: skip
                raise ValueError(
                    f"{path} (room {room[0]}, seed {room[1]}) {what}, not this machine's; a cluster's episodes "
                    "run whole on one machine: finish it there, or move its episodes away to rerun it here"
                )


def run_specs(
    specs: Sequence[EpisodeSpec],
    out: Path,
    env_kwargs: dict[str, Any],
    progress: bool = True,
    backend: Backend | None = None,
) -> list[dict[str, Any]]:
    """Run (or read back) every episode in ``specs`` on ``backend`` (default in-process); their JSON records.

    Each record is written as soon as its episode ends (:mod:`lcd.experiments.harness`), so an
    interrupted call resumes where it stopped; a learned agent is refused on its own training
    seeds before any work starts.
    """
    backend = backend or Backend()
    for spec in specs:  # refuse a learned agent on its own training seeds, or the wrong env, before any work
        if Path(spec.agent).exists():
            check_learned(spec.agent, spec.seed, spec.workspace, env_kwargs)
    units = [(s.agent, s.dataset, s.seed) for s in specs]
    provs = {u: provenance(EpisodeSpec(*u), env_kwargs, backend.threads) for u in units}
    store: RecordStore[tuple[str, str, int]] = RecordStore(
        lambda u: EpisodeSpec(*u).path(out), provs.__getitem__, key="provenance", require=False,
        noun="episode", hint="delete it to rerun, or write the comparison to another --out",
    )  # fmt: skip
    records, todo = store.split(units)
    check_one_machine(out, todo)
    unproven = [EpisodeSpec(*u).path(out) for u, rec in records.items() if rec.get("provenance") is None]
    if unproven:
        warnings.warn(
            f"{len(unproven)} episode records under {out} carry no provenance (written by an older lcd, "
            f"e.g. {unproven[0]}): read as they are, not checked against the current settings",
            stacklevel=2,
        )
    if todo and backend.name != "inprocess" and backend.workers > 1 and env_kwargs.get("cache_dir"):
        warm_generation1(todo, env_kwargs, progress)  # rooms trained one at a time, here
    runs = store.run(todo, Episodes(env_kwargs, backend.threads), executor(backend),
                     progress=f"episodes ({backend.name})" if progress else None,
                     label=lambda u: f"{u[0]} {u[1]} seed {u[2]}")  # fmt: skip
    for unit, rec in runs:
        records[unit] = rec
    return [records[u] for u in units]


def _sample_std(values: Sequence[float]) -> float:
    """Sample standard deviation (n - 1), as ``lcd paper``'s tables; 0 for one value, NaN for none."""
    if not values:
        return math.nan
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def episode_scores(
    records: Sequence[dict[str, Any]], score: str = "f_score"
) -> dict[str, dict[tuple[str, int], float]]:
    """``{agent: {(dataset, seed): record["test"][score]}}``, agents in their first record's order."""
    out: dict[str, dict[tuple[str, int], float]] = {}
    for r in records:
        if score not in r["test"]:
            have = ", ".join(sorted(r["test"])) or "none"
            raise ValueError(
                f"episode {r['agent']} {r['dataset']} seed {r['seed']} has no test score {score!r} (it has: {have})"
            )
        out.setdefault(r["agent"], {})[(r["dataset"], int(r["seed"]))] = float(r["test"][score])
    return out


def _agent_row(
    values: dict[tuple[str, int], float], datasets: Sequence[str]
) -> tuple[dict[str, tuple[float, float, int]], dict[str, Any]]:
    """One agent's cells (mean, sample std, n over seeds per dataset) and its overall mean and spread."""
    cells = {}
    for d in datasets:
        vals = [v for (dd, _), v in values.items() if dd == d]
        if vals:
            cells[d] = (float(np.mean(vals)), _sample_std(vals), len(vals))
    per_seed: dict[int, list[float]] = {}
    for (_, s), v in values.items():
        per_seed.setdefault(s, []).append(v)
    seed_means = [float(np.mean(v)) for v in per_seed.values()]
    mean = float(np.mean([c[0] for c in cells.values()]))
    return cells, {"mean": mean, "std_over_seeds": _sample_std(seed_means)}


def summarise(
    records: Sequence[dict[str, Any]],
    reference: str = "paper",
    score: str | None = None,
    control: str | None = None,
) -> dict[str, Any]:
    """Per (agent, dataset): the test score's mean and sample std over seeds; per agent: its mean and the tests.

    ``score`` is a key of the records' ``test``; by default the protocol's
    (:func:`agents.evaluation.learned.default_score`: ``f_score`` at v0,
    ``average_precision`` at v1, read from the records). Against ``reference``
    (when it ran), per agent: over (dataset, seed) pairs the mean difference
    and the wins; over clusters (room x seed, :mod:`agents.evaluation.stats`)
    the mean difference, its paired bootstrap 95 % interval (BCa), the
    sign-flip p and the Holm-adjusted p (over the learned agents, the controls
    apart, when a learned agent ran; else over every agent compared). Then
    :func:`agents.evaluation.learned.extend` adds the other score, the
    per-kind gains, the admissions and, with ``control``, the gap share.
    Reads any episode record that has agent, dataset, seed and
    ``test[score]``, whatever lcd wrote it.
    """
    from agents.evaluation import learned

    score = score or learned.default_score(learned.protocol_of(records))
    scores = episode_scores(records, score)
    agents, datasets = list(scores), list(dict.fromkeys(r["dataset"] for r in records))
    cells: dict[str, dict[str, tuple[float, float, int]]] = {}
    overall: dict[str, dict[str, Any]] = {}
    for a in agents:
        cells[a], overall[a] = _agent_row(scores[a], datasets)
    if reference in scores:
        families = learned.families(records, reference) or None
        for a, res in compare_to_reference(scores, reference, families=families).items():
            keys = [k for k in scores[a] if k in scores[reference]]
            diff = np.array([scores[a][k] - scores[reference][k] for k in keys])
            overall[a].update(diff_vs_reference=float(diff.mean()) if len(diff) else math.nan,
                              wins=int((diff > 0).sum()), pairs=len(diff), clusters=res.clusters,
                              cluster_diff=res.mean, ci95_low=res.ci_low, ci95_high=res.ci_high,
                              p_cluster=res.p, p_holm=res.p_holm)  # fmt: skip
    summary = {"agents": agents, "datasets": datasets, "cells": cells, "overall": overall, "reference": reference,
               "score": score}  # fmt: skip
    learned.extend(summary, records, scores, control)
    return summary


def _num(value: float | None, fmt: str) -> str:
    return "-" if value is None or math.isnan(value) else format(value, fmt)


def _tests_markdown(summary: dict[str, Any]) -> list[str]:
    """The paired tests' table: one row per agent compared with the reference; the other score beside."""
    from agents.evaluation.learned import SCORES, holm_phrase

    ref, overall = summary["reference"], summary["overall"]
    tests = [(a, overall[a]) for a in summary["agents"] if "clusters" in overall[a]]
    if not tests:
        return []
    family = sum(not math.isnan(o["p_cluster"]) for _, o in tests)
    other = summary.get("other_score")
    short = SCORES.get(other or "", other)
    beside = f"; `{other}` beside (its mean difference and Holm p)" if other else ""
    lines = ["", f"Paired against `{ref}` over clusters (room x seed; the two datasets of a room and seed "
             "averaged first): mean difference, paired bootstrap 95 % interval (BCa), two-sided sign-flip p "
             f"(exact up to {EXACT_MAX} clusters) and {holm_phrase(summary, family)}; wins over "
             f"(dataset, seed) pairs{beside}:", "",
             "| agent | clusters | mean difference | 95 % interval | p | p (Holm) | wins |"
             + (f" {short} difference | {short} p (Holm) |" if other else ""),
             "|---|---|---|---|---|---|---|" + ("---|---|" if other else "")]  # fmt: skip
    for a, o in tests:
        ci = f"[{_num(o['ci95_low'], '+.2f')}, {_num(o['ci95_high'], '+.2f')}]"
        row = (f"| {a} | {o['clusters']} | {_num(o['cluster_diff'], '+.2f')} | {ci} | "
               f"{_num(o['p_cluster'], '.3f')} | {_num(o['p_holm'], '.3f')} | {o['wins']}/{o['pairs']} |")  # fmt: skip
        if other:
            row += f" {_num(o.get('other_diff'), '+.2f')} | {_num(o.get('other_p_holm'), '.3f')} |"
        lines.append(row)
    return lines


def table_markdown(summary: dict[str, Any]) -> str:
    """Test score (points) mean ± sample std over seeds, per dataset and agent, the average row, the tests.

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
    score = summary.get("score", "f_score")
    if score != "f_score":
        lines[0:0] = [f"Test score: `{score}`", ""]
    from agents.evaluation.learned import markdown

    return "\n".join(lines + _tests_markdown(summary) + markdown(summary))


def write_outputs(records: Sequence[dict[str, Any]], summary: dict[str, Any], out: Path) -> dict[str, Path]:
    """episodes.json, episodes.csv, summary.json, table.md, the bar and F-over-generations plots, admissions.png.

    ``admissions.png`` (admission precision and recall per generation) only when the summary holds them.

    ``test_ap`` in the CSV is the test drive's pixel average precision, empty in records without it.
    """
    out.mkdir(parents=True, exist_ok=True)
    files = {"episodes_json": out / "episodes.json", "episodes_csv": out / "episodes.csv",
             "summary": out / "summary.json", "table": out / "table.md", "bars": out / "bars.png",
             "generations": out / "generations.png"}  # fmt: skip
    write_record(files["episodes_json"], list(records))
    with open(files["episodes_csv"], "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["agent", "dataset", "seed", "initial_val_f", "final_val_f", "return", "test_precision",
                    "test_recall", "test_f", "admitted", "admitted_real_mean", "test_ap"])  # fmt: skip
        for r in records:
            reals = [s["admitted_real"] for s in r["steps"] if s["admitted_real"] is not None]
            w.writerow([r["agent"], r["dataset"], r["seed"], r["initial"]["f_score"], r["steps"][-1]["f_score"],
                        r["return"], r["test"]["precision"], r["test"]["recall"], r["test"]["f_score"],
                        sum(s["admitted"] for s in r["steps"]), np.mean(reals) if reals else "",
                        r["test"].get("average_precision", "")])  # fmt: skip
    write_record(files["summary"], summary)
    files["table"].write_text(table_markdown(summary) + "\n")
    bar_plot(summary, files["bars"])
    generations_plot(records, files["generations"])
    if summary.get("admissions"):
        from agents.evaluation.admissions import admissions_plot

        files["admissions"] = admissions_plot(summary["admissions"], out / "admissions.png")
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
    score = summary.get("score", "f_score")
    ax.set_ylabel("test F-score (points)" if score == "f_score" else f"test {score} (points)")
    ax.legend(fontsize=7, ncol=min(len(agents), 6))
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
