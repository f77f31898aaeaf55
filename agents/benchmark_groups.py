"""The paper's policy against generation 1, per object group (XX-1, XX-2), from the benchmark's records."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.benchmark_records import admission_precision, record_score
from lcd_env.benchmark import PRIMARY_SCORE, SECONDARY_SCORE

__all__ = ["group_lines", "paper_by_group"]

Index = dict[tuple[str, str], dict[tuple[str, int], dict[str, Any]]]


def _gain(rec: dict[str, Any], score: str) -> float:
    return record_score(rec, score) - record_score(rec, score, 0)


def paper_by_group(idx: Index, variant: str) -> list[dict[str, Any]]:
    """Per object group: the paper's policy's final minus generation 1's test AP and F (mean over its episodes),
    how many episodes end below generation 1 on AP, and its admission precision (%, mean over episodes)."""
    rows = []
    paper = idx.get((variant, "paper"), {})
    for group in sorted({d.rsplit("-", 1)[1] for d, _ in paper}):
        recs = [r for (d, _), r in sorted(paper.items()) if d.endswith(f"-{group}")]
        ap = [_gain(r, PRIMARY_SCORE) for r in recs]
        rows.append({"group": group, "episodes": len(recs), "ap_gain": float(np.mean(ap)),
                     "f_gain": float(np.mean([_gain(r, SECONDARY_SCORE) for r in recs])),
                     "below_gen1": int(sum(x < 0 for x in ap)),
                     "admission_precision": float(np.nanmean([admission_precision(r) for r in recs]))})  # fmt: skip
    return rows


def group_lines(summary: dict[str, Any]) -> list[str]:
    """``paper_by_group`` as markdown lines (none without rows)."""
    rows = summary.get("paper_by_group") or []
    if not rows:
        return []
    lines = ["", "The paper's policy against generation 1 per object group (final minus generation 1):", "",
             "| datasets | episodes | test AP | test F | episodes below generation 1 (AP) | admission precision % |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for g in rows:
        p = "-" if math.isnan(g["admission_precision"]) else f"{g['admission_precision']:.0f}"
        lines.append(f"| XX-{g['group']} | {g['episodes']} | {g['ap_gain']:+.1f} | {g['f_gain']:+.1f} | "
                     f"{g['below_gen1']} | {p} |")  # fmt: skip
    return lines
