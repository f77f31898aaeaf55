"""What each agent admitted, per generation, against ground truth: admission precision and recall.

Every step record of a comparison holds, beside the env's info, the counts of
:func:`agents.evaluation.episode.admission_truth` over the drive's valid
candidate slots (evaluation only; no agent sees them):

- ``real_candidates``: the slots whose candidate touches real change (any of
  its pixels, ``candidate_overlap() > 0``): what ``oracle-touch`` admits;
- ``admitted_slots``: the slots the agent admitted;
- ``admitted_touching``: the admitted slots that touch real change.

Per agent and generation (the generation the step's admission made: 2 for the
first drive), pooled over the agent's episodes (sums of counts, then the
ratio, so a drive with more candidates weighs more):

- **precision** = ``sum(admitted_touching) / sum(admitted_slots)``: the share of
  admitted candidates that overlap real change;
- **recall** = ``sum(admitted_touching) / sum(real_candidates)``: the share of
  the real candidates that it admitted.

"Real" is thus ``oracle-touch``'s definition (any overlap), not ``oracle``'s
(``candidate_truth()``: at least half the candidate's pixels on change, a
subset), so ``oracle-touch`` has precision and recall 100 % and ``oracle``'s
recall is below it. The step's ``admitted_real`` (the env's share of admitted
candidates that are real by ``oracle``'s definition) is not used here. Steps
without the counts (an unlabelled drive, an older record) are left out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["admissions", "admissions_markdown", "admissions_plot"]

COUNTS = ("admitted_slots", "admitted_touching", "real_candidates")


def _ratio(num: int, den: int) -> float:
    return 100.0 * num / den if den else math.nan


def admissions(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per agent (in record order) and generation: episodes, pooled counts, precision and recall (points)."""
    sums: dict[tuple[str, int], list[int]] = {}
    for r in records:
        for step in r.get("steps", ()):
            if any(step.get(k) is None for k in (*COUNTS, "generation")):
                continue
            row = sums.setdefault((r["agent"], int(step["generation"])), [0, 0, 0, 0])
            row[0] += 1
            for i, k in enumerate(COUNTS, 1):
                row[i] += int(step[k])
    out = []
    for (agent, gen), (n, admitted, touching, real) in sums.items():
        out.append({"agent": agent, "generation": gen, "episodes": n, "admitted": admitted, "touching": touching,
                    "real": real, "precision": _ratio(touching, admitted), "recall": _ratio(touching, real)})  # fmt: skip
    agents = list(dict.fromkeys(r["agent"] for r in out))
    return sorted(out, key=lambda r: (r["generation"], agents.index(r["agent"])))


def _num(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.1f}"


def admissions_markdown(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The admissions table (one row per generation and agent) with its caption, as markdown lines."""
    lines = ["", "Admissions per generation (the generation a drive's admission made; counts pooled over the "
             "agent's episodes): precision = admitted candidates touching real change / admitted candidates, "
             "recall = admitted candidates touching real change / candidates touching real change (those "
             "`oracle-touch` admits); in %. Plot: admissions.png.", "",
             "| generation | agent | episodes | admitted | touching real | real | precision | recall |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['generation']} | {r['agent']} | {r['episodes']} | {r['admitted']} | {r['touching']} | "
                     f"{r['real']} | {_num(r['precision'])} | {_num(r['recall'])} |")  # fmt: skip
    return lines


def admissions_plot(rows: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Admission precision and recall against generation, one line per agent (nudged apart), two panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = list(dict.fromkeys(r["agent"] for r in rows))
    gens = sorted({r["generation"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), dpi=120, sharex=True)
    for ax, key in zip(axes, ("precision", "recall"), strict=True):
        for i, agent in enumerate(agents):
            mine = [r for r in rows if r["agent"] == agent]
            shift = 0.03 * (i - (len(agents) - 1) / 2)  # side by side: equal values stay visible
            ax.plot([r["generation"] + shift for r in mine], [r[key] for r in mine], marker="o", label=agent)
        ax.set_title(f"admission {key}")
        ax.set_xlabel("generation (the one the admission made)")
        ax.set_ylabel(f"{key} (%)")
        ax.set_xticks(gens)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
